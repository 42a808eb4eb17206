// The receding plant as a movie: every frame unpruned and pruned three ways,
// and the flicker each pruned variant adds, measured against the unpruned.
#include "sprune/lab/movie.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "external_tool.h"
#include "report_format.h"
#include "sprune/lab/figure7.h"
#include "sprune/lab/video.h"
#include "sprune/file.h"
#include "sprune/render/metrics.h"
#include "sprune/render/sequence.h"
#include "sprune/text_file.h"

namespace sprune {

namespace fs = std::filesystem;
using lab_detail::fmt;
using lab_detail::seconds_since;

namespace {

constexpr const char* frame_pattern = "frame.%04d.png";

double median_of(std::vector<double> values) {
    if (values.empty()) return NAN;
    std::sort(values.begin(), values.end());
    size_t n = values.size();
    return n % 2 ? values[n / 2] : (values[n / 2 - 1] + values[n / 2]) / 2;
}

// Frames side by side, opaque (a transparent frame's colour, associated, over black).
image side_by_side(const std::vector<image>& frames) {
    image strip;
    strip.opaque = true;
    if (frames.empty()) return strip;
    int w = frames.front().width, h = frames.front().height;
    strip.width = w * int(frames.size());
    strip.height = h;
    strip.rgba.assign(size_t(strip.width) * h * 4, 0.0f);
    for (size_t i = 0; i < frames.size(); ++i)
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const float* from = &frames[i].rgba[(size_t(y) * w + x) * 4];
                float* to = &strip.rgba[(size_t(y) * strip.width + size_t(i) * w + x) * 4];
                to[0] = from[0], to[1] = from[1], to[2] = from[2], to[3] = 1;
            }
    return strip;
}

std::string describe(const movie_variant& v) {
    if (!v.prune) return "every leaf, no correction";
    return "t = " + fmt("%g", v.transition) + ", by " + to_string(v.fade);
}

// The report tables are strings joined with operator+. GCC 12 warns, falsely,
// that the inlined copy of a literal plus a temporary string may overlap
// itself (-Wrestrict, GCC bug 105329): silenced here, where it arises (clang
// has no -Wrestrict).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wrestrict"
#endif
// The reference for the ratios: the abrupt variant (t = 0), if there is one.
const movie_variant_result* abrupt_of(const movie_result& r) {
    const movie_variant_result* abrupt = nullptr;
    for (const auto& v : r.variants)
        if (v.variant.prune && v.variant.transition == 0) abrupt = &v;
    return abrupt;
}

bool has_steps(const movie_result& r) {
    return std::any_of(r.variants.begin(), r.variants.end(),
                       [](const movie_variant_result& v) { return v.step.values > 0; });
}

std::string flicker_table(const movie_result& r) {
    const movie_variant_result* abrupt = abrupt_of(r);
    bool decomposed = std::any_of(r.variants.begin(), r.variants.end(),
                                  [](const movie_variant_result& v) { return !std::isnan(v.motion_floor); });
    const bool biased = std::any_of(r.variants.begin(), r.variants.end(),
                                    [](const movie_variant_result& v) { return !v.bias.empty(); });
    std::string md = "| variant | pruning | flicker | flicker / t = 0's | mean_rel_error, max | median | "
                     "max where the unpruned covers >= " + fmt("%g", movie_covered_pixels) + " px (frame, px) | "
                     "those frames > " + fmt("%g", movie_frame_error_goal) + " |";
    if (decomposed) md += " motion floor |";
    if (biased) md += " bias over the seeds, largest magnitude there (frame, px) | those frames > " + fmt("%g", movie_frame_error_goal) + " |";
    md += "\n|---|---|---|---|---|---|---|---|" + std::string(decomposed ? "---|" : "") + (biased ? "---|---|" : "") + "\n";
    // The worst frame's value (formatted by the caller), its frame and pixels, and
    // how many frames exceed the goal.
    auto worst_text = [&r](const covered_frames_error& c, const std::string& value) {
        return (c.frames == 0 ? std::string("(none)")
                              : value + " (" + std::to_string(c.worst_frame + 1) + ", " +
                                    fmt("%.0f", r.reference_pixels[c.worst_frame]) + ")") +
               " | " + std::to_string(c.over) + " of " + std::to_string(c.frames) + " |";
    };
    for (const auto& v : r.variants) {
        if (!v.variant.prune) {
            md += "| " + v.variant.name + " | " + describe(v.variant) + " | (reference) | | | | | |" +
                  (decomposed ? " |" : "") + (biased ? " | |" : "") + "\n";
            continue;
        }
        double relative = abrupt ? v.flicker.flicker / abrupt->flicker.flicker : NAN;
        covered_frames_error covered = movie_covered_error(r, v);
        md += "| " + v.variant.name + " | " + describe(v.variant) + " | " + fmt("%.4f", v.flicker.flicker) + " | " +
              fmt("%.3f", relative) + " | " + fmt("%.4f", v.max_error) + " | " + fmt("%.4f", v.median_error) + " | " +
              worst_text(covered, fmt("%.4f", covered.max));
        if (decomposed) md += " " + fmt("%.4f", v.motion_floor) + " |";
        if (biased) {
            // The bias of largest magnitude, with its sign.
            const covered_frames_error b = movie_covered_bias(r, v);
            md += " " + worst_text(b, b.frames == 0 ? std::string() : fmt("%+.4f", v.bias[b.worst_frame]));
        }
        md += "\n";
    }
    return md;
}

// The step change's statistics, each with its ratio to abrupt's; the
// maximum's frame is the one stepped to (1-based).
std::string step_table(const movie_result& r) {
    const movie_variant_result* abrupt = abrupt_of(r);
    auto ratio = [](double value, double of) { return fmt("%.3f", value / of); };
    std::string md = "| variant | step RMS | / t = 0's | step 99.9th percentile | / t = 0's | step max | / t = 0's | "
                     "max at (frame, x, y) |\n|---|---|---|---|---|---|---|---|\n";
    for (const auto& v : r.variants) {
        if (!v.variant.prune) continue;
        const change_statistics& s = v.step;
        md += "| " + v.variant.name + " | " + fmt("%.4f", s.rms) + " | " + (abrupt ? ratio(s.rms, abrupt->step.rms) : "") +
              " | " + fmt("%.4f", s.p999) + " | " + (abrupt ? ratio(s.p999, abrupt->step.p999) : "") + " | " +
              fmt("%.4f", s.max) + " | " + (abrupt ? ratio(s.max, abrupt->step.max) : "") + " | (" +
              std::to_string(s.max_pair + 2) + ", " + std::to_string(s.max_x) + ", " + std::to_string(s.max_y) + ") |\n";
    }
    return md;
}

std::string table_text(const movie_result& r) {
    std::string md = flicker_table(r);
    if (has_steps(r)) md += "\nThe step change (what the plan's step adds at a fixed camera):\n\n" + step_table(r);
    return md;
}

std::string csv_text(const movie_result& r) {
    bool steps = has_steps(r);
    std::string out = "frame,z,unpruned_pixels";
    for (const auto& v : r.variants) {
        if (!v.variant.prune) continue;
        const std::string& n = v.variant.name;
        out += "," + n + "_u," + n + "_mean_rel_error," + n + "_change";
        if (steps) out += "," + n + "_step_rms," + n + "_step_max";
        if (!v.bias.empty()) out += "," + n + "_bias";
    }
    out += "\n";
    for (size_t f = 0; f < r.z.size(); ++f) {
        out += std::to_string(f + 1) + "," + fmt("%.9g", r.z[f]) + "," + fmt("%.9g", r.reference_pixels[f]);
        for (const auto& v : r.variants) {
            if (!v.variant.prune) continue;
            double change = v.flicker.change[f];
            out += "," + fmt("%.9g", v.u[f]) + "," + fmt("%.9g", v.flicker.mean_rel_error[f]) + "," +
                   (std::isnan(change) ? std::string() : fmt("%.9g", change));
            // The step to frame f from frame f - 1: none into the first.
            if (steps && (f == 0 || f > v.step.pair_rms.size())) out += ",,";
            if (steps && f > 0 && f <= v.step.pair_rms.size())
                out += "," + fmt("%.9g", v.step.pair_rms[f - 1]) + "," + fmt("%.9g", v.step.pair_max[f - 1]);
            if (!v.bias.empty()) out += "," + fmt("%.9g", v.bias[f]);
        }
        out += "\n";
    }
    return out;
}

std::string markdown_text(const movie_params& p, const movie_result& r) {
    const bool fixed_camera = p.camera_z > 0;
    double u_first = unpruned_fraction(p.z_near, p.h), u_last = unpruned_fraction(p.z_far, p.h);
    std::string md = fixed_camera ? "# The plant at a fixed camera, its pruning swept\n\n"
                                  : "# The receding plant, as a movie\n\n";
    std::string plant = "The built-in plant (" + std::to_string(p.leaves) + " leaves, seed " + std::to_string(p.seed) +
                        ", " + fmt("%.0f", r.plant_pixels) + " pixels tall at z = 1)";
    if (fixed_camera)
        md += plant + " seen from z = " + fmt("%g", p.camera_z) + " in every frame, pruned for u = " + fmt("%g", u_first) +
              " down to " + fmt("%g", u_last) + " (the plans of z = " + fmt("%g", p.z_near) + " to " + fmt("%g", p.z_far) +
              ") over " + std::to_string(r.z.size()) + " frames evenly spaced in log u, ";
    else
        md += plant + " from z = " + fmt("%g", p.z_near) + " to z = " + fmt("%g", p.z_far) + " over " +
              std::to_string(r.z.size()) + " frames evenly spaced in log z, ";
    md += std::to_string(p.width) + "x" + std::to_string(p.height) + " pixels, " + std::to_string(p.spp) + "x" +
          std::to_string(p.spp) + " samples per pixel (kmax = " + std::to_string(p.spp * p.spp) + "), h = " +
          fmt("%g", p.h) + ", the same sample seed in every frame" +
          (p.shutter > 0 ? "; motion blur, the shutter open for " + fmt("%g", p.shutter) +
                               " of a frame while the camera recedes (each frame's plan its own)"
                         : "") +
          ".\n\n";
    md += "- Pruned variants: the renderer's defaults (visible area, shaded contrast), their corrections from "
          "the plant's calibration table (as Figure 7 renders them; no unpruned pre-pass), measured in " +
          fmt("%.1f", r.calibration.seconds) + " s before the first frame.\n";
    md += "- flicker: the root mean square, over frames and pixels, of the frame-to-frame change of "
          "Y(pruned) - Y(unpruned), over the unpruned frames' mean Y (`sprune flicker`).\n";
    md += "- mean_rel_error: per frame, |mean Y(pruned) - mean Y(unpruned)| / mean Y(unpruned); its largest "
          "and its median over the frames, and its largest over the frames where the unpruned plant covers at "
          "least " + fmt("%g", movie_covered_pixels) + " pixels (the sum of its alpha), with how many of those "
          "exceed " + fmt("%g", movie_frame_error_goal) + ".\n";
    if (p.seeds > 1)
        md += "- bias over the seeds: per frame, the mean over " + std::to_string(p.seeds) + " sample seeds (" +
              std::to_string(p.seed) + " to " + std::to_string(p.seed + uint64_t(p.seeds) - 1) +
              ", the same plant) of (mean Y(pruned) - mean Y(unpruned)) / mean Y(unpruned), each against the "
              "unpruned render of its seed: what pruning adds to the frame's mean, with the sampling's own noise "
              "averaged down; its largest magnitude over the frames where the unpruned plant covers at least " +
              fmt("%g", movie_covered_pixels) + " pixels, and how many of those exceed " +
              fmt("%g", movie_frame_error_goal) + " (`VARIANT_bias` in flicker.csv).\n";
    if (p.decompose)
        md += "- motion floor: the flicker the camera's motion alone adds (frame f rendered with frame f-1's plan "
              "against frame f-1); step change: what the plan's step from u(f-1) to u(f) changes at frame f's "
              "camera (pops or fades, and the kept leaves' growth). The two add up to the frame-to-frame change, "
              "so flicker <= motion floor + step change (`--decompose`).\n";
    if (fixed_camera)
        md += "- step change: what the plan's step from u(f-1) to u(f) changes, frame f against frame f-1 at the "
              "one camera (pops or fades, and the kept leaves' growth); with nothing else moving, its RMS is the "
              "flicker.\n";
    if (fixed_camera || p.decompose)
        md += "- step RMS, 99.9th percentile, max: over every frame pair and pixel, of the step change's |Y| "
              "over the unpruned frames' mean Y (the percentile by nearest rank); beside each, its ratio to t = "
              "0's; the maximum's frame is the one stepped to. Per frame: the `_step_rms` and `_step_max` "
              "columns of flicker.csv.\n";
    md += "\n" + r.table + "\n";
    std::string size = " --frames " + std::to_string(p.frames) + " --width " + std::to_string(p.width) + " --height " +
                       std::to_string(p.height) + " --spp " + std::to_string(p.spp) + " --leaves " +
                       std::to_string(p.leaves) + " --h " + fmt("%g", p.h);
    md += "Per frame: flicker.csv. Made in " + fmt("%.1f", r.wall_seconds) + " s by `sprune movie " +
          (fixed_camera ? "sweep -o " + p.dir + size + " --u-first " + fmt("%g", u_first) + " --u-last " +
                              fmt("%g", u_last) + " --camera-z " + fmt("%g", p.camera_z)
                        : "recede -o " + p.dir + size + " --z-near " + fmt("%g", p.z_near) + " --z-far " +
                              fmt("%g", p.z_far) + (p.shutter > 0 ? " --shutter " + fmt("%g", p.shutter) : "") +
                              (p.decompose ? " --decompose" : "") +
                              (p.seeds > 1 ? " --seeds " + std::to_string(p.seeds) : "")) +
          "`.\n";
    if (!r.video_note.empty()) md += "\n" + r.video_note + "\n";
    return md;
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

}  // namespace

namespace {
covered_frames_error covered_of(const movie_result& r, const std::vector<double>& errors, double min_pixels,
                                double limit) {
    covered_frames_error out;
    for (size_t f = 0; f < errors.size() && f < r.reference_pixels.size(); ++f) {
        if (r.reference_pixels[f] < min_pixels) continue;
        const double e = std::fabs(errors[f]);
        ++out.frames;
        out.over += e > limit;
        if (out.frames == 1 || e > out.max) out.max = e, out.worst_frame = f;
    }
    return out;
}

// An image's mean luminance (its pixels against black, as compare's).
double mean_y(const image& img) { return mean_of(luminance_plane(img)); }
}  // namespace

covered_frames_error movie_covered_error(const movie_result& r, const movie_variant_result& v, double min_pixels,
                                         double limit) {
    return covered_of(r, v.flicker.mean_rel_error, min_pixels, limit);
}

covered_frames_error movie_covered_bias(const movie_result& r, const movie_variant_result& v, double min_pixels,
                                        double limit) {
    return covered_of(r, v.bias, min_pixels, limit);
}

std::vector<movie_variant> default_movie_variants() {
    return {{"unpruned", false, 0, fade_mode::area},
            {"abrupt", true, 0, fade_mode::area},
            {"area", true, 0.1, fade_mode::area},
            {"opacity", true, 0.1, fade_mode::opacity}};
}

void validate(const movie_params& p) {
    if (p.dir.empty()) throw error("movie: the output folder is empty");
    if (p.leaves < 1) throw error("movie: leaves must be at least 1 (got 0)");
    if (p.frames < 2 || p.frames > 100000)
        throw error("movie: frames must be in [2, 100000] (got " + std::to_string(p.frames) + ")");
    if (!(p.z_near >= 1 && p.z_far > p.z_near && std::isfinite(p.z_far)))
        throw error("movie: need 1 <= z_near < z_far (got " + fmt("%g", p.z_near) + " and " + fmt("%g", p.z_far) + ")");
    if (p.width < 1 || p.height < 1 || p.width > 16384 || p.height > 16384)
        throw error("movie: the image must be 1 to 16384 pixels each way (got " + std::to_string(p.width) + "x" +
                    std::to_string(p.height) + ")");
    if (p.spp < 1 || p.spp > 64) throw error("movie: spp must be in [1, 64] (got " + std::to_string(p.spp) + ")");
    if (!(p.h > 1 && std::isfinite(p.h))) throw error("movie: h must be a finite number > 1 (got " + fmt("%g", p.h) + ")");
    if (p.threads < 0) throw error("movie: threads must be >= 0 (got " + std::to_string(p.threads) + ")");
    if (!(p.fps > 0 && p.fps <= 1000)) throw error("movie: fps must be in (0, 1000] (got " + fmt("%g", p.fps) + ")");
    if (p.strip_frames < 0 || p.strip_frames > p.frames)
        throw error("movie: strip frames must be in [0, frames] (got " + std::to_string(p.strip_frames) + ")");
    if (!(p.camera_z >= 0 && std::isfinite(p.camera_z)))
        throw error("movie: the camera's z must be a finite number > 0, or 0 for a receding camera (got " +
                    fmt("%g", p.camera_z) + ")");
    if (!(p.shutter >= 0 && p.shutter <= 1))
        throw error("movie: the shutter must be a fraction of a frame in [0, 1] (got " + fmt("%g", p.shutter) + ")");
    if (p.camera_z > 0 && p.shutter > 0)
        throw error("movie: a fixed camera does not move over the shutter (no shutter with a fixed camera)");
    if (p.camera_z > 0 && p.decompose)
        throw error("movie: a fixed camera has no motion to split off: its flicker is the step change (no decompose)");
    if (p.seeds < 1 || p.seeds > 64) throw error("movie: seeds must be in [1, 64] (got " + std::to_string(p.seeds) + ")");
    if (p.camera_z > 0 && p.seeds > 1) throw error("movie: a fixed camera measures one seed (no seeds)");
    if (!p.variants.empty()) {
        if (p.variants.front().prune) throw error("movie: the first variant must be unpruned (the reference)");
        for (const auto& v : p.variants) {
            if (v.name.empty() || v.name.find_first_of("/\\") != std::string::npos || v.name == "." || v.name == "..")
                throw error("movie: a variant's name must be a plain folder name (got '" + v.name + "')");
            if (!(v.transition >= 0 && v.transition <= 0.5))
                throw error("movie: " + v.name + ": transition must be in [0, 0.5] (got " + fmt("%g", v.transition) + ")");
        }
    }
}

std::vector<double> movie_distances(int frames, double z_near, double z_far) {
    if (frames < 2) throw error("movie: frames must be at least 2 (got " + std::to_string(frames) + ")");
    std::vector<double> z(static_cast<size_t>(frames));
    double ratio = z_far / z_near;
    for (int i = 0; i < frames; ++i)
        z[size_t(i)] = i == 0 ? z_near : i == frames - 1 ? z_far : z_near * std::pow(ratio, double(i) / (frames - 1));
    return z;
}

movie_result make_recede_movie(const movie_params& params) {
    auto start = std::chrono::steady_clock::now();
    movie_params p = params;
    if (p.variants.empty()) p.variants = default_movie_variants();
    validate(p);
    fs::path dir = p.dir;
    create_output_folder(p.dir);

    movie_result result;
    result.z = movie_distances(p.frames, p.z_near, p.z_far);

    std::string file = (dir / "plant.sprune").string();
    result.calibration = write_receding_plant(file, p.leaves, p.seed);
    figure7_params view_params;
    view_params.width = p.width, view_params.height = p.height, view_params.spp = p.spp;
    view_params.threads = p.threads, view_params.h = p.h, view_params.seed = p.seed;
    figure7_view view = make_figure7_view(file, view_params);
    {
        sprune_reader reader(file);
        const bounds3f& b = reader.info().bounds;
        result.plant_pixels = double(b.hi.z - b.lo.z) / view.element_size;
    }

    for (const auto& v : p.variants) {
        movie_variant_result r;
        r.variant = v;
        result.variants.push_back(r);
        if (p.write_frames) create_output_folder((dir / v.name).string());
    }
    size_t strip_index = result.variants.size();
    for (size_t i = 0; i < result.variants.size(); ++i)
        if (result.variants[i].variant.name == p.strip_variant) strip_index = i;
    std::vector<size_t> strip_frames;
    for (int i = 0; i < p.strip_frames; ++i)
        strip_frames.push_back(p.strip_frames == 1 ? 0 : size_t(std::lround(double(i) * (p.frames - 1) / (p.strip_frames - 1))));
    std::vector<image> strip;

    std::vector<flicker_accumulator> accumulators(result.variants.size());
    // Per variant, the step change (movie_variant_result::step) and, with
    // decompose, the sum of squares of motion_floor's differences over frame
    // pairs and pixels.
    const bool fixed_camera = p.camera_z > 0;
    const bool measure_steps = fixed_camera || p.decompose;
    std::vector<change_accumulator> steps(result.variants.size());
    std::vector<plane> previous_test(result.variants.size());  // fixed camera: Y(TEST(f - 1))
    std::vector<double> floor_squares(result.variants.size());
    render_result fixed_reference;  // fixed camera: the reference's render, the same in every frame
    for (size_t f = 0; f < result.z.size(); ++f) {
        double z = result.z[f];
        double camera_z = fixed_camera ? p.camera_z : z;
        image reference;
        plane y_reference;
        std::vector<double> reference_y;  // with seeds: the unpruned render's mean Y per seed
        for (size_t i = 0; i < result.variants.size(); ++i) {
            const movie_variant& v = result.variants[i].variant;
            // From this frame's camera; plan_z: the distance the plan is made for.
            auto render_variant = [&](double plan_z, uint64_t seed_offset = 0) {
                render_scene scene = figure7_scene(view, camera_z, v.prune);
                scene.settings.progress = false;
                scene.settings.seed += seed_offset;
                if (p.shutter > 0) {
                    // The camera over the shutter: from this frame's distance toward
                    // the next frame's, p.shutter of the way in log z.
                    const double step = f + 1 < result.z.size() ? result.z[f + 1] / z : z / result.z[f - 1];
                    const camera far = figure7_scene(view, z * std::pow(step, p.shutter), v.prune).cam;
                    scene.motion.camera = {camera_key{0, scene.cam.position, scene.cam.look_at, scene.cam.fov_deg},
                                           camera_key{1, far.position, far.look_at, far.fov_deg}};
                }
                render_object& o = scene.objects.front();
                if (v.prune) o.view.z = plan_z;
                o.params.transition = v.transition;
                o.fade = v.fade;
                return render(scene);
            };
            render_result rendered;
            if (fixed_camera && i == 0 && f > 0) {
                rendered = fixed_reference;
            } else {
                rendered = render_variant(z);
                if (fixed_camera && i == 0) fixed_reference = rendered;
            }
            if (p.decompose && i == 0) y_reference = luminance_plane(rendered.img);
            if (fixed_camera && v.prune) {
                plane y_test = luminance_plane(rendered.img);
                if (f > 0) steps[i].add(previous_test[i], y_test);
                previous_test[i] = std::move(y_test);
            }
            if (p.decompose && i > 0 && f > 0) {
                plane y_test = luminance_plane(rendered.img);
                plane y_frozen = luminance_plane(render_variant(result.z[f - 1]).img);
                const std::vector<double>& previous = accumulators[i].previous;  // D(f - 1)
                for (size_t k = 0; k < y_test.values.size(); ++k) {
                    double motion = (y_frozen.values[k] - y_reference.values[k]) - previous[k];
                    floor_squares[i] += motion * motion;
                }
                steps[i].add(y_frozen, y_test);
            }
            result.variants[i].u.push_back(rendered.stats.objects.front().u);
            if (p.write_frames)
                write_image((dir / v.name / frame_file_name(frame_pattern, int64_t(f) + 1)).string(), rendered.img);
            if (i == strip_index && std::find(strip_frames.begin(), strip_frames.end(), f) != strip_frames.end())
                strip.push_back(rendered.img);
            if (p.seeds > 1) {
                // The frame again with each other sample seed; a pruned
                // variant's signed error against the unpruned render of each.
                std::vector<double> y(size_t(p.seeds));
                y[0] = mean_y(rendered.img);
                for (int k = 1; k < p.seeds; ++k) y[size_t(k)] = mean_y(render_variant(z, uint64_t(k)).img);
                if (i == 0) {
                    reference_y = std::move(y);
                } else {
                    double sum = 0;
                    for (size_t k = 0; k < y.size(); ++k)
                        sum += reference_y[k] > 0 ? (y[k] - reference_y[k]) / reference_y[k] : 0;
                    result.variants[i].bias.push_back(sum / double(p.seeds));
                }
            }
            if (i == 0) {
                double covered = 0;
                for (size_t k = 3; k < rendered.img.rgba.size(); k += 4) covered += rendered.img.rgba[k];
                result.reference_pixels.push_back(covered);
                reference = std::move(rendered.img);
            } else {
                accumulators[i].add(reference, rendered.img);
            }
        }
        if (p.progress) {
            std::fprintf(stderr, "[%zu/%zu] z = %.3f, u = %.4f\n", f + 1, result.z.size(), z,
                         result.variants.back().u.back());
        }
    }
    for (size_t i = 1; i < result.variants.size(); ++i) {
        movie_variant_result& r = result.variants[i];
        r.flicker = accumulators[i].result();
        r.max_error = *std::max_element(r.flicker.mean_rel_error.begin(), r.flicker.mean_rel_error.end());
        r.median_error = median_of(r.flicker.mean_rel_error);
        if (measure_steps) r.step = steps[i].result(r.flicker.ref_mean_y);
        if (p.decompose) {
            double count = double(p.frames - 1) * double(p.width) * double(p.height);
            r.motion_floor = std::sqrt(floor_squares[i] / count) / r.flicker.ref_mean_y;
        }
    }

    if (!strip.empty()) write_image((dir / "strip.png").string(), side_by_side(strip));
    if (p.video && p.write_frames) {
        if (lab_detail::find_in_path("ffmpeg").empty()) {
            result.video_note = "No movies: ffmpeg is not in PATH (Debian: apt-get install ffmpeg); the frames are "
                                "in the variants' folders.";
        } else {
            for (auto& r : result.variants) {
                video_params vp;
                vp.dir = (dir / r.variant.name).string();
                vp.output = (dir / (r.variant.name + ".mp4")).string();
                vp.fps = p.fps;
                vp.pattern = frame_pattern;
                make_video(vp);
                r.video = vp.output;
            }
        }
    }

    result.wall_seconds = seconds_since(start);
    result.table = table_text(result);
    result.csv = csv_text(result);
    result.markdown = markdown_text(p, result);
    write_text_file((dir / "flicker.csv").string(), result.csv);
    write_text_file((dir / "movie.md").string(), result.markdown);
    return result;
}

movie_params sweep_movie_defaults() {
    movie_params p;
    p.dir = "out/sweep";
    p.frames = 40;
    p.width = 128, p.height = 128;
    p.spp = 8;
    return p;
}

namespace {
// The movie a sweep is: its distances from the u's, its camera fixed.
movie_params swept(const sweep_params& params) {
    movie_params p = params.movie;
    p.z_near = pruning_distance(params.u_first, p.h);
    p.z_far = pruning_distance(params.u_last, p.h);
    p.camera_z = params.camera_z;
    return p;
}
}  // namespace

void validate(const sweep_params& p) {
    if (!(p.u_first > 0 && p.u_first <= 1))
        throw error("sweep: u_first must be in (0, 1] (got " + fmt("%g", p.u_first) + ")");
    if (!(p.u_last > 0 && p.u_last < p.u_first))
        throw error("sweep: u_last must be in (0, u_first) (got " + fmt("%g", p.u_last) + " with u_first " +
                    fmt("%g", p.u_first) + ")");
    if (!(p.camera_z > 0 && std::isfinite(p.camera_z)))
        throw error("sweep: the camera's z must be a finite number > 0 (got " + fmt("%g", p.camera_z) + ")");
    if (p.movie.decompose) throw error("sweep: a fixed camera has no motion to split off (no decompose)");
    if (!(p.movie.h > 1 && std::isfinite(p.movie.h)))
        throw error("sweep: h must be a finite number > 1 (got " + fmt("%g", p.movie.h) + ")");
    validate(swept(p));
}

movie_result make_sweep_movie(const sweep_params& params) {
    validate(params);
    return make_recede_movie(swept(params));
}

}  // namespace sprune
