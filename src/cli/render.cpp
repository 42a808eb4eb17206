// sprune render: a .sprune file (camera by flags) or a JSON scene, ray traced;
// a JSON scene's frames (its camera keyframes) one image each, with --frames.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <utility>

#include "commands.h"
#include "sprune/file.h"
#include "sprune/render/render.h"
#include "sprune/render/sequence.h"
#include "sprune/render/tile.h"
#include "sprune/text_file.h"

namespace sprune::cli {

namespace {

// The choices of --prune, --area and --calibration (the modes' own are the
// library's tables: contrast_mode_names, ...).
constexpr enum_name<bool> on_off_names[] = {{true, "on"}, {false, "off"}};
enum class area_choice { on, visible, off };  // 1/u, coverage-calibrated, none
constexpr enum_name<area_choice> area_names[] = {
    {area_choice::on, "on"}, {area_choice::visible, "visible"}, {area_choice::off, "off"}};
constexpr enum_name<bool> calibration_names[] = {{true, "table"}, {false, "measured"}};  // use_table

struct render_flags {
    std::string input, output, stats, frames, tile;
    prune_params params;
    view_spec view;
    int width = 0, spp = 8;
    uint64_t seed = 1;
    std::string calibration = name_of(calibration_names, true);
    std::string prune = name_of(on_off_names, true), area = name_of(area_names, area_choice::visible);
    std::string contrast = to_string(render_object{}.contrast), compact = to_string(render_settings{}.compact);
    std::string packing = to_string(render_settings{}.packing);
    std::string instancing = to_string(render_settings{}.instancing), fade = to_string(render_object{}.fade);
    int u_levels = 4;
    int threads = 0, prepass_divisor = 4;
    bool count_elements = false, quiet = false, chunks = false;
    std::string memory_budget;
    std::vector<float> sun_dir, sun_color, sky, background;
    double lens_radius = 0, f_number = 0, focal_length = 0, focus_distance = 0;
    std::vector<double> shutter;
    std::string blur_prune = name_of(on_off_names, render_settings{}.blur_prune);
    std::string strand_shape = to_string(render_settings{}.strands);
};

bool ends_with(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// The default view of a lone .sprune file: from -y, level with the bounds
// centre, at the given distance, up +z (the built-in plant grows along +z).
render_scene scene_from_flags(const render_flags& f, const CLI::App& c) {
    render_scene scene;
    render_object obj;
    obj.file = f.input;
    obj.params = f.params;
    obj.kmax_given = c.count("--kmax") > 0;
    obj.view = f.view;  // a forced u or z; the distance places the camera below
    sprune_reader file(f.input);  // only the header: the bounds place the camera
    vec3f centre = file.info().bounds.center();
    double distance = f.view.distance;
    if (distance == 0) {
        // --u or --z prune by themselves; the camera still needs a place: far
        // enough to see the whole object in the field of view.
        vec3f e = file.info().bounds.extent();
        double radius = 0.5 * length(e);
        distance = radius / std::tan(f.view.fov_deg * 3.14159265358979 / 360) * 1.1 + radius;
    }
    if (!(distance > 0 && std::isfinite(distance))) throw error("distance must be a finite number > 0");
    scene.cam.look_at = centre;
    scene.cam.position = centre - vec3f{0, float(distance), 0};
    scene.objects.push_back(obj);
    return scene;
}

// The one-line summary of a render.
void print_summary(const render_stats& s, const std::string& output) {
    const object_render_stats first = s.objects.empty() ? object_render_stats{} : s.objects.front();
    std::printf("%dx%d, %dx%d spp: ", s.width, s.height, s.spp, s.spp);
    if (s.objects.size() == 1) {
        if (first.chunks > 0)
            std::printf("%llu chunks, u %.4g to %.4g (%.4g of the elements)", (unsigned long long)first.chunks,
                        first.chunk_u_min, first.chunk_u_max, first.u);
        else
            std::printf("z %.4g, u %.4g, alpha %.4f, k %.4g", first.z, first.u, first.alpha, first.k);
    } else {
        // A scene: the range of u over its objects (the per-object values are in --stats).
        double lo = 1, hi = 0;
        for (const object_render_stats& o : s.objects) lo = std::min(lo, o.u), hi = std::max(hi, o.u);
        std::printf("%zu objects, u %.4g to %.4g", s.objects.size(), lo, hi);
    }
    if (s.prototypes > 0)
        std::printf("; %llu instances of %llu prototypes, %llu elements stored", (unsigned long long)s.instances,
                    (unsigned long long)s.prototypes, (unsigned long long)s.elements_stored);
    std::printf("; %llu of %llu elements; build %.3f s, "
                "render %.3f s, %.3g Mrays/s; embree %.1f MiB, peak rss %.1f MiB",
                (unsigned long long)s.elements_loaded, (unsigned long long)s.elements_total,
                s.build_seconds + s.prepass_seconds, s.render_seconds, s.rays_per_second * 1e-6,
                double(s.embree_bytes) / (1 << 20), double(s.peak_rss_bytes) / (1 << 20));
    if (s.counted)
        std::printf("; counted k %.4g (effective %.4g) over %llu pixels", first.counted_k, first.effective_k,
                    (unsigned long long)first.counted_pixels);
    if (!s.tile.empty())
        std::printf("; tile %dx%d at %d,%d: %llu objects loaded, %llu skipped", s.tile.width, s.tile.height, s.tile.x,
                    s.tile.y, (unsigned long long)(s.objects.size() - s.objects_skipped),
                    (unsigned long long)s.objects_skipped);
    std::printf("; wrote %s\n", output.c_str());
}

}  // namespace

void add_render(CLI::App& command) {
    CLI::App* c = &command;
    auto f = std::make_shared<render_flags>();
    c->add_option("input", f->input, ".sprune file (camera by flags) or .json scene")->required();
    c->add_option("-o,--output", f->output,
                  "output image (.exr linear float, .png 8-bit sRGB); for frames a pattern such as "
                  "out/frame.%04d.exr")
        ->required();
    c->add_option("--frames", f->frames,
                  "render frames A-B (or A) of a JSON scene's camera path, one image each, named by -o's "
                  "%d or %0Nd (default: the scene's frames, when it has keyframes or frames)");
    add_view_flags(*c, f->view);
    add_prune_flags(*c, f->params);
    // Not prune_params' 64: render sets kmax to the samples per pixel unless --kmax is given.
    c->get_option("--kmax")
        ->description("most elements one pixel can see (default: the samples per pixel, M * M)")
        ->default_str("");
    c->add_option("--width", f->width, "image width in pixels (default: the height)");
    c->add_option("--spp", f->spp, "M: M x M samples per pixel (kmax defaults to M * M)")->capture_default_str();
    c->add_option("--seed", f->seed, "sample seed")->capture_default_str();
    c->add_option("--prune", f->prune, "on, or off: everything, uncorrected (u = 1)")->capture_default_str();
    c->add_option("--area", f->area, "area correction: on (1/u), visible (coverage-calibrated) or off")
        ->capture_default_str();
    c->add_option("--contrast", f->contrast, "contrast correction: " + name_list(contrast_mode_names))
        ->capture_default_str();
    c->add_option("--calibration", f->calibration,
                  "where visible area and shaded contrast come from: table (the file's calibration table, "
                  "measured once by sprune calibrate; the pre-passes for a file without one) or measured "
                  "(pre-passes over the unpruned object, every render)")
        ->capture_default_str();
    c->add_option("--compact", f->compact, "Embree's compact BVH: " + name_list(compact_mode_names))
        ->capture_default_str();
    c->add_option("--packing", f->packing,
                  "flattened objects' faces packed (clusters of nearby faces, corners quantised, an Embree "
                  "user geometry) instead of a position copy under Embree's quads: auto (from a million kept "
                  "quads), on, off")
        ->capture_default_str();
    c->add_option("--instancing", f->instancing,
                  "objects sharing a file drawn as Embree instances of one pruned prototype: auto (where two "
                  "or more share it), on, or off (every object its own copy, the paper's renderer)")
        ->capture_default_str();
    c->add_option("--u-levels", f->u_levels, "instancing: levels of u per halving (u rounded up to 2^(-i/L))")
        ->capture_default_str();
    c->add_option("--threads", f->threads, "threads (0: all)")->capture_default_str();
    c->add_option("--prepass-divisor", f->prepass_divisor,
                  "shaded contrast: the calibration pre-passes shoot every this-th pixel")
        ->capture_default_str();
    c->add_option("--fade", f->fade,
                  "how elements fade out across the transition region: area (they shrink) or opacity "
                  "(full size, blended by their opacity)")
        ->capture_default_str();
    c->add_flag("--chunks", f->chunks,
                "a z per chunk of elements, for an object that spans many distances (a field as one mesh)");
    c->add_flag("--count-elements", f->count_elements,
                "count the distinct elements each pixel sees (counted_k in the stats)");
    c->add_option("--stats", f->stats, "write the render's statistics as JSON");
    c->add_option("--memory-budget", f->memory_budget,
                  "bytes a pass may need, e.g. 8G, 512M (default: 80% of physical memory); a scene "
                  "estimated over it stops before building");
    c->add_option("--lens-radius", f->lens_radius,
                  "depth of field: a thin lens of this radius in world units (0: a pinhole)");
    c->add_option("--f-number", f->f_number, "depth of field: the lens's f-number, with --focal-length");
    c->add_option("--focal-length", f->focal_length,
                  "depth of field: the lens's focal length in world units, with --f-number (radius: focal / (2 N))");
    c->add_option("--focus-distance", f->focus_distance,
                  "depth of field: the distance in focus, along the view (default: to the camera's look-at point)");
    c->add_option("--shutter", f->shutter,
                  "motion blur: open,close in frames from the frame (a JSON scene's camera keyframes move over it)")
        ->delimiter(',')
        ->expected(2);
    c->add_option("--blur-prune", f->blur_prune,
                  "on: z from each object's effective footprint (pixel, circle of confusion, motion); off: "
                  "screen size alone")
        ->capture_default_str();
    c->add_option("--strand-shape", f->strand_shape, "strands drawn as Embree's " + name_list(strand_shape_names) + " curves")
        ->capture_default_str();
    c->add_option("--tile", f->tile,
                  "render only tile I of N (1-based; a near-square grid in reading order), the same pixels as the "
                  "whole frame's; writes a sidecar IMAGE.json beside the image for sprune assemble");
    c->add_flag("--quiet", f->quiet, "no progress bars (they are drawn only on a terminal anyway)");
    c->add_option("--sun-dir", f->sun_dir, "direction toward the sun, x,y,z")->delimiter(',')->expected(3);
    c->add_option("--sun-color", f->sun_color, "sun colour, r,g,b")->delimiter(',')->expected(3);
    c->add_option("--sky", f->sky, "constant sky (ambient) colour, r,g,b")->delimiter(',')->expected(3);
    c->add_option("--background", f->background, "background colour, r,g,b (an opaque image; default: the scene's, else none, a transparent image)")->delimiter(',')->expected(3);
    c->callback([f, c] {
        render_scene scene;
        render_sequence sequence;
        bool json_scene = ends_with(f->input, ".json");
        if (c->count("--frames") && !json_scene)
            throw error("--frames needs a JSON scene (a camera path); " + f->input + " is not one");
        if (json_scene) {
            // The scene decides; flags given explicitly override it.
            // Pruning and view flags belong to the scene's objects and camera there.
            for (const char* flag : {"--u", "--z", "--distance", "--h", "--transition", "--kmax", "--k1",
                                     "--exact-area"})
                if (c->count(flag))
                    throw error(std::string(flag) + " applies to a .sprune input; set it in the scene " +
                                f->input + " instead");
            // A value a flag replaces is not the scene's to break.
            std::set<std::string> overridden;
            for (auto [flag, key] : {std::pair{"--spp", "image.spp"}, {"--height", "image.height"},
                                     {"--width", "image.width"}, {"--fov", "camera.fov"},
                                     {"--u-levels", "image.u_levels"}, {"--prepass-divisor", "image.prepass_divisor"},
                                     {"--sun-dir", "sun.direction"}, {"--memory-budget", "image.memory_budget"},
                                     {"--frames", "frames"}})
                if (c->count(flag)) overridden.insert(key);
            sequence = read_sequence_json(f->input, overridden);
            scene = sequence.scene;
            if (c->count("--spp")) scene.settings.spp = f->spp;
            if (c->count("--seed")) scene.settings.seed = f->seed;
            if (c->count("--height")) scene.cam.height = f->view.height_px;
            if (c->count("--width")) scene.cam.width = f->width;
            if (c->count("--fov") && !sequence.keys.empty())
                throw error("--fov: the camera of " + f->input + " has keyframes; their fov decides");
            if (c->count("--fov")) scene.cam.fov_deg = f->view.fov_deg;
        } else {
            if (!std::filesystem::exists(f->input)) throw error(f->input + ": no such file");
            scene = scene_from_flags(*f, *c);
            scene.settings.spp = f->spp;
            scene.settings.seed = f->seed;
            scene.cam.fov_deg = f->view.fov_deg;
            scene.cam.height = f->view.height_px;
            scene.cam.width = c->count("--width") ? f->width : f->view.height_px;
        }
        // The lens: a radius, or an f-number with a focal length.
        if (c->count("--lens-radius") && (c->count("--f-number") || c->count("--focal-length")))
            throw error("--lens-radius: give either it, or --f-number with --focal-length");
        if (c->count("--f-number") != c->count("--focal-length"))
            throw error("--f-number and --focal-length go together (the lens radius is focal / (2 f-number))");
        if (c->count("--lens-radius")) scene.cam.lens_radius = f->lens_radius;
        if (c->count("--f-number")) scene.cam.lens_radius = lens_radius_from_f_number(f->focal_length, f->f_number);
        if (c->count("--focus-distance")) {
            if (!(f->focus_distance > 0 && std::isfinite(f->focus_distance)))
                throw error("--focus-distance must be a finite number > 0");
            scene.cam.focus_distance = f->focus_distance;
        }
        if (const std::string problem = lens_problem(scene.cam); !problem.empty()) throw error(problem);
        if (c->count("--shutter")) {
            if (!json_scene) throw error("--shutter needs a JSON scene (camera or object keyframes move over it); " + f->input + " is not one");
            const double open = f->shutter[0], close = f->shutter[1];
            if (!(open >= -1 && open <= close && close <= 1))
                throw error("--shutter: expected open,close in frames with -1 <= open <= close <= 1");
            sequence.shutter_open = open, sequence.shutter_close = close;
        }
        scene.settings.blur_prune = parse_name(on_off_names, f->blur_prune, "--blur-prune");
        if (c->count("--compact")) scene.settings.compact = parse_compact_mode(f->compact);
        if (c->count("--packing")) scene.settings.packing = parse_packing_mode(f->packing);
        if (c->count("--instancing")) scene.settings.instancing = parse_instancing_mode(f->instancing);
        if (c->count("--u-levels")) scene.settings.u_levels = f->u_levels;
        scene.settings.threads = f->threads;
        if (!json_scene || c->count("--prepass-divisor")) scene.settings.prepass_divisor = f->prepass_divisor;
        scene.settings.count_elements = f->count_elements;
        if (c->count("--memory-budget")) scene.settings.memory_budget = parse_byte_size(f->memory_budget);
        if (f->quiet) scene.settings.progress = false;
        scene.sun.direction = triple(f->sun_dir, scene.sun.direction);
        scene.sun.color = triple(f->sun_color, scene.sun.color);
        scene.sky = triple(f->sky, scene.sky);
        if (c->count("--strand-shape")) scene.settings.strands = parse_strand_shape(f->strand_shape);
        if (f->background.size() == 3) scene.settings.background = triple(f->background, {});
        // The Figure 2 switches (and --no-area / --no-contrast) apply to every object.
        bool prune = parse_name(on_off_names, f->prune, "--prune");
        area_choice area_flag = parse_name(area_names, f->area, "--area");
        bool visible = area_flag == area_choice::visible;
        bool area = area_flag != area_choice::off;
        contrast_mode contrast = parse_contrast_mode(f->contrast);
        bool use_table = parse_name(calibration_names, f->calibration, "--calibration");
        fade_mode fade = parse_fade_mode(f->fade);
        for (render_object& o : scene.objects) {
            if (!json_scene || c->count("--calibration")) o.use_table = use_table;
            if (!json_scene || c->count("--prune")) o.prune = o.prune && prune;
            if (c->count("--area") || !f->params.area) o.params.area = area && f->params.area;
            if (!json_scene || c->count("--area")) o.visible_area = visible;
            if (!json_scene || c->count("--contrast")) o.contrast = contrast;
            if (!f->params.contrast) o.contrast = contrast_mode::off;
            if (f->chunks) o.chunks = true;
            if (!json_scene || c->count("--fade")) o.fade = fade;
        }
        sequence.scene = scene;

        // Frames: --frames, else an animated scene's own. Several frames, or
        // --frames at all, need names made by a pattern; a scene whose range
        // is one frame may also render it to a plain -o.
        frame_range range = c->count("--frames") ? parse_frame_range(f->frames) : sequence.frames;
        bool named_frames = c->count("--frames") > 0 || (sequence.animated() && is_frame_pattern(f->output));
        if (c->count("--frames") && !is_frame_pattern(f->output))
            throw error("--frames: -o needs a frame number pattern such as out/frame.%04d.exr (got '" + f->output +
                        "')");
        if (!named_frames && sequence.animated() && range.count() > 1)
            throw error(f->input + " is a sequence of frames " + std::to_string(range.first) + "-" +
                        std::to_string(range.last) + ": -o needs a frame number pattern such as out/frame.%04d.exr");
        if (named_frames && !f->stats.empty() && !is_frame_pattern(f->stats))
            throw error("--stats: rendering frames writes one stats file each: it needs a frame number pattern "
                        "such as stats.%04d.json (got '" + f->stats + "')");
        // Every frame's camera is checked before the first is rendered.
        if (json_scene)
            if (const std::string problem = camera_path_problem(sequence, range); !problem.empty())
                throw error(f->input + ": " + (sequence.keys.empty() ? "camera" : "camera.keyframes") + ": " + problem);
        auto name = [named_frames](const std::string& pattern, int64_t frame) {
            return named_frames && !pattern.empty() ? frame_file_name(pattern, frame) : pattern;
        };
        // Both outputs' folders are checked before the (possibly long) render.
        for (const std::string& out : {name(f->output, range.first), name(f->stats, range.first)}) {
            std::string parent = std::filesystem::path(out).parent_path().string();
            if (!out.empty() && !parent.empty() && !std::filesystem::is_directory(parent))
                throw error(out + ": folder '" + parent + "' does not exist");
        }

        // A tile: the same tile of every frame, each with its sidecar.
        std::optional<tile_spec> tile;
        std::string scene_hash;
        if (c->count("--tile")) {
            tile = parse_tile(f->tile);
            tile_rect(scene.cam.width, scene.cam.height, *tile);  // the grid fits the frame, checked before rendering
            scene_hash = scene_file_hash(f->input);
        }

        // Each frame is rendered from scratch: the same image whichever
        // frames share the run (a farm's job may hold one). A still scene
        // is rendered as it is (no frame's seed).
        for (int64_t frame = range.first; frame <= range.last; ++frame) {
            const bool of_frame = named_frames || sequence.animated();
            render_scene shot = of_frame ? sequence_frame(sequence, frame) : scene;
            if (tile) shot.settings.tile = tile_rect(shot.cam.width, shot.cam.height, *tile);
            render_result r = render(shot);
            write_image(name(f->output, frame), r.img);
            if (tile) {
                const std::string image_path = name(f->output, frame);
                tile_record record{*tile, shot.settings.tile, shot.cam.width, shot.cam.height, of_frame ? frame : 0,
                                   shot.settings.seed, shot.settings.spp, scene_hash,
                                   std::filesystem::path(image_path).filename().string()};
                write_tile_record(tile_sidecar_path(image_path), record);
            }
            if (!json_scene && !r.stats.objects.empty() && r.stats.objects.front().chunks == 0) {
                const object_render_stats& o = r.stats.objects.front();
                warn_if_pruned_whole(f->input, make_transition(o.u, scene.objects.front().params.transition),
                                     o.elements_total);
            }
            if (!f->stats.empty()) write_text_file(name(f->stats, frame), stats_json(r.stats) + "\n");
            if (named_frames) std::printf("frame %lld: ", (long long)frame);
            print_summary(r.stats, name(f->output, frame));
            std::fflush(stdout);
        }
    });
}

}  // namespace sprune::cli
