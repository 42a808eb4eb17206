// A pass planned from its files' headers alone (render_detail.h): each
// object's prune plan, and how the objects enter Embree (flattened, or
// instances of shared prototypes). The memory estimate (memory.cpp) and the
// build (build_pass.cpp) both start from it.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <map>
#include <string>

#include "render_detail.h"
#include "sprune/chunks.h"
#include "sprune/file.h"
#include "sprune/render/render.h"

namespace sprune::render_detail {

object_blur blur_of(const render_object& spec, const render_scene& scene, const file_info& info) {
    object_blur b;
    const affine xf{spec.transform};
    const camera& cam = scene.cam;
    const vec3f forward = normalize(cam.look_at - cam.position);
    if (cam.lens_radius > 0 && !info.bounds.empty()) {
        double near = INFINITY, far = -INFINITY;
        for (int corner = 0; corner < 8; ++corner) {
            const double depth = dot(xf.apply(info.bounds.corner(corner)) - cam.position, forward);
            near = std::min(near, depth), far = std::max(far, depth);
        }
        const double focus = cam.focus();
        // Behind the camera, or straddling the focus plane: some part is sharp.
        if (near > 0 && !(near <= focus && focus <= far))
            b.coc_px = std::min(lens_coc_pixels(cam, near), lens_coc_pixels(cam, far));
    }
    if (scene.motion.any() || !spec.motion.empty()) {
        // The film is the frame's: cam's width, height and (per time) fov.
        const camera_path path{cam, scene.motion.camera};
        double last_x = 0, last_y = 0;
        constexpr int steps = 16;
        for (int step = 0; step <= steps; ++step) {
            const double t = double(step) / steps;
            const camera c = scene.motion.any() ? camera_at(path, t) : cam;
            const vec3f centre =
                (spec.motion.empty() ? xf : affine{motion_transform(spec.motion, t)}).apply(info.bounds.center());
            const vec3f f = normalize(c.look_at - c.position), right = normalize(cross(f, c.up));
            const vec3f up = cross(right, f), d = centre - c.position;
            const double depth = dot(d, f);
            if (!(depth > 0)) return b.motion_px = 0, b;  // behind the camera at some time: not measured
            const double pixel = 2 * std::tan(c.fov_deg * std::numbers::pi / 360) / cam.height;
            const double x = dot(d, right) / depth / pixel, y = dot(d, up) / depth / pixel;
            if (step > 0) b.motion_px += std::hypot(x - last_x, y - last_y);
            last_x = x, last_y = y;
        }
    }
    return b;
}

void look_up_table(object_plan& p, const render_object& spec, const render_scene& scene, const file_info& info,
                   double u) {
    affine xf{spec.transform};
    vec3f centre = xf.apply(info.bounds.center());
    vec3f to_camera = scene.cam.position - centre;
    vec3f view = length(to_camera) > 0 ? xf.inverse_direction(to_camera) : vec3f{0, 0, 1};
    vec3f sun = xf.inverse_direction(normalize(scene.sun.direction));
    // The pixel's footprint in element sizes from the camera, even where u
    // is forced: k depends on what a pixel covers, not on how u was chosen.
    const double element_size = sprune::element_size(info.types, info.element_count, xf.scale());
    // A blurred pixel averages the elements of its effective footprint,
    // whatever drove u (blur-driven or not): k, and so alpha, are the table's there.
    const double footprint =
        std::max(1e-9, z_from_distance(std::max(1e-9, double(length(to_camera))), scene.cam.fov_deg, scene.cam.height,
                                       element_size) *
                           p.footprint_px);
    p.table = info.calibration;
    p.lookup = look_up(*info.calibration, u, footprint, p.params.kmax, view, sun);
    p.lookup.alpha = blurred_contrast_alpha(p.lookup.alpha, p.footprint_px);
}

render_scene resolve_tables(const render_scene& scene) {
    render_scene out = scene;
    header_cache headers;
    for (render_object& o : out.objects) {
        const bool wants = o.contrast == contrast_mode::shaded || (o.visible_area && o.params.area);
        o.table_in_use = o.use_table && o.prune && !o.chunks && wants && headers.get(o.file).calibration != nullptr;
    }
    return out;
}

// The pre-pass plans calibrated objects unpruned (the reference their
// coverage and mean shaded colour are measured on).
object_plan plan_object(const render_object& spec, const render_scene& scene, const file_info& info,
                        pass_kind pass) {
    object_plan p;
    affine xf{spec.transform};
    vec3f centre = xf.apply(info.bounds.center());
    p.distance = length(centre - scene.cam.position);
    const double element_size = sprune::element_size(info.types, info.element_count, xf.scale());

    prune_params& params = p.params;
    params = spec.params;
    int m = scene.settings.spp;
    if (!spec.kmax_given) params.kmax = double(m) * m;
    params.contrast = spec.contrast != contrast_mode::off;
    p.unpruned = !spec.prune || (pass == pass_kind::prepass && needs_calibration(spec));
    // The object's view as it is where it forces u or z; else the camera's z.
    // k1 is scale-free (n over covered pixels, both in element sizes), so
    // only z needs the world element size; make_plan estimates k1.
    const bool forced = spec.view.u > 0 || spec.view.z > 0;
    // Blur: a pixel's samples spread over its effective footprint w
    // (blur_footprint), so it averages the elements of a pixel w times wider,
    // as if the object were w times farther: z_eff = z w. Blur-driven
    // pruning takes u at z_eff; without it u is screen size's, but k and
    // alpha are still at z_eff (the image is blurred either way).
    p.blur = blur_of(spec, scene, info);
    p.footprint_px = blur_footprint(p.blur.coc_px, p.blur.motion_px);
    const double screen_z =
        std::max(z_from_distance(p.distance, scene.cam.fov_deg, scene.cam.height, element_size), 1e-9);  // a camera at the centre: z -> 0
    p.blur.screen_z = screen_z;
    view_spec from_camera;
    if (!forced) from_camera.z = scene.settings.blur_prune ? screen_z * p.footprint_px : screen_z;
    p.plan = make_plan(info.types, info.element_count, info.bounds, forced ? spec.view : from_camera, params);
    if (!forced && !scene.settings.blur_prune && p.footprint_px != 1) {
        p.plan.z = screen_z * p.footprint_px;
        p.plan.k = p.plan.k1 * p.plan.z * p.plan.z;
        p.plan.alpha = params.contrast ? contrast_alpha(p.plan.region.u, p.plan.z, p.plan.k1, params.kmax) : 1;
    }
    p.plan.alpha = blurred_contrast_alpha(p.plan.alpha, p.footprint_px);
    p.u_screen = unpruned_fraction(screen_z, params.h);
    p.u_defocus = unpruned_fraction(screen_z * blur_footprint(p.blur.coc_px, 0), params.h);
    p.u_motion = unpruned_fraction(screen_z * blur_footprint(0, p.blur.motion_px), params.h);
    p.asked = p.plan;
    if (p.unpruned) p.plan = make_plan(info.types, info.element_count, info.bounds, {.u = 1}, params);
    if (spec.table_in_use && !p.unpruned) look_up_table(p, spec, scene, info, p.plan.region.u);
    return p;
}

chunk_view chunk_view_of(const render_object& spec, const render_scene& scene) {
    return {scene.cam.position, spec.transform, scene.cam.fov_deg, scene.cam.height};
}

namespace {
// Flattened whatever the mode: calibrated objects (their corrections are
// measured on their own geometry) and varied ones (unique by design).
bool instanceable(const render_object& spec) {
    return !needs_calibration(spec) && !spec.variation.any() && !spec.chunks;
}
}  // namespace

std::vector<bool> instanced_objects(const render_scene& scene) {
    std::map<std::string, uint64_t> sharing;  // instanceable objects per file
    for (const render_object& o : scene.objects)
        if (instanceable(o)) ++sharing[o.file];
    const instancing_mode mode = scene.settings.instancing;
    std::vector<bool> out;
    out.reserve(scene.objects.size());
    for (const render_object& o : scene.objects)
        out.push_back(mode != instancing_mode::off && instanceable(o) &&
                      (mode == instancing_mode::on || sharing[o.file] >= 2));
    return out;
}

pass_layout layout_pass(const render_scene& scene, pass_kind pass, header_cache& headers) {
    pass_layout layout;
    layout.objects.reserve(scene.objects.size());
    const render_settings& s = scene.settings;
    const std::vector<bool> instanced = instanced_objects(scene);
    // What makes two instances' geometry the same: the file, u's level, and
    // what shapes the pruned elements besides u.
    struct key {
        std::string file;
        int level;
        double transition, area_factor;
        bool area, exact_area;
        fade_mode fade;
        auto operator<=>(const key&) const = default;
    };
    std::map<key, int64_t> index;
    const double levels = double(s.u_levels);
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        const render_object& spec = scene.objects[i];
        const file_info& info = headers.get(spec.file);
        object_layout& ol = layout.objects.emplace_back();
        ol.planned = plan_object(spec, scene, info, pass);
        if (spec.chunks && !ol.planned.unpruned)  // the prefix its nearest part needs
            ol.planned.plan.kept = chunked_prefix_count(info, chunk_view_of(spec, scene), ol.planned.params);
        if (!instanced[i]) continue;
        object_plan& p = ol.planned;
        // u rounded up to its level 2^(-level / levels): at most a factor
        // 2^(1 / levels) more elements than the view asks for.
        const double u = p.plan.region.u;
        const int level = u >= 1 ? 0 : int(std::min(4096.0, std::floor(-levels * std::log2(u) + 1e-9)));
        const double u_level = std::exp2(-double(level) / levels);
        prune_params shape = p.params;
        shape.contrast = false;  // colours stay the file's: each instance corrects its own
        // A table's area factor depends on the view: instances share their
        // level's mean over the table's directions, their colours their own view's.
        double factor = p.unpruned ? 1.0 : spec.area_factor;
        if (p.table && u_level < 1) {
            look_up_table(p, spec, scene, info, u_level);
            if (spec.visible_area) factor *= mean_area_factor(*p.table, u_level);
        }
        key k{spec.file, level, shape.transition, shape.area ? factor : 1.0, shape.area, shape.exact_area, spec.fade};
        auto [it, added] = index.emplace(k, int64_t(layout.prototypes.size()));
        if (added) {
            prototype_spec& proto = layout.prototypes.emplace_back();
            proto.file = spec.file;
            proto.plan = make_plan(info.types, info.element_count, info.bounds, {.u = u_level}, shape);
            proto.first_object = i;
            proto.area_factor = k.area_factor;
        }
        prototype_spec& proto = layout.prototypes[size_t(it->second)];
        ++proto.instances;
        ol.prototype = it->second;
        p.plan = proto.plan;
        if (!p.unpruned && spec.contrast != contrast_mode::off && u_level < 1)
            ol.alpha = spec.alpha > 0 ? std::min(1.0, spec.alpha)
                       : p.table      ? p.lookup.alpha
                                      : blurred_contrast_alpha(contrast_alpha(u_level, p.asked.z, p.asked.k1, p.params.kmax),
                                                               p.footprint_px);
    }
    uint64_t flat_objects = 0;
    double flat_quads = 0;
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        if (layout.objects[i].prototype >= 0) continue;
        const file_info& info = headers.get(scene.objects[i].file);
        ++flat_objects;
        if (info.element_count > 0)
            flat_quads += double(info.face_count) * double(std::min(info.element_count, layout.objects[i].planned.plan.kept)) /
                          double(info.element_count);
    }
    layout.own_bvh = s.instancing != instancing_mode::off && flat_objects >= 2;
    layout.own_compact = s.compact == compact_mode::on ||
                         (s.compact == compact_mode::automatic && flat_quads >= double(s.compact_threshold));
    layout.packed = s.packing == compact_mode::on ||
                    (s.packing == compact_mode::automatic && flat_quads >= double(s.compact_threshold));
    if (pass == pass_kind::image && !s.tile.empty()) cull_for_tile(scene, layout, headers);
    return layout;
}

}  // namespace sprune::render_detail
