// Internal to the renderer: what its passes (pass_layout.cpp, build_pass.cpp,
// render.cpp) and the memory estimate (memory.cpp) share.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "sprune/chunks.h"
#include "sprune/file.h"
#include "sprune/render/render.h"
#include "sprune/transform.h"

namespace sprune::render_detail {

enum class pass_kind { image, prepass };

// A moving object's transform at shutter time t in [0, 1]: linear between
// its equally spaced steps (render_object::motion), as Embree's instance is.
inline std::array<float, 12> motion_transform(const std::vector<std::array<float, 12>>& steps, double t) {
    const double at = std::clamp(t, 0.0, 1.0) * double(steps.size() - 1);
    const size_t step = std::min(steps.size() - 2, size_t(at));
    const double w = at - double(step);
    std::array<float, 12> m;
    for (size_t i = 0; i < m.size(); ++i)
        m[i] = float(double(steps[step][i]) + w * (double(steps[step + 1][i]) - double(steps[step][i])));
    return m;
}

inline bool needs_calibration(const render_object& o) {
    return o.prune && !o.chunks && !o.table_in_use &&
           (o.contrast == contrast_mode::shaded || (o.visible_area && o.params.area));
}

// The scene with each object's table_in_use set: objects whose file has a
// calibration table take their corrections from it (render.h's use_table).
render_scene resolve_tables(const render_scene& scene);
// Per object: whether a pass instances it (a prototype shared per u level)
// rather than flattening it (pass_layout.cpp).
std::vector<bool> instanced_objects(const render_scene& scene);
// Sets p.table and p.lookup: the object's table at u for the scene's view
// and sun, turned into the object's frame (pass_layout.cpp).
struct object_plan;
void look_up_table(object_plan& p, const render_object& spec, const render_scene& scene, const file_info& info,
                   double u);

// What blurs an object on the film (pass_layout.cpp's blur_of): the
// circle of confusion's diameter in pixels, the least over the depths of
// its transformed bounds (its sharpest part decides; 0 where the focus
// plane crosses them), and the distance its bounds' centre moves on the
// film over the shutter, in pixels (the path over shutter steps).
struct object_blur {
    double coc_px = 0, motion_px = 0;
    double screen_z = 0;  // z from screen size alone (the camera's distance)
};
object_blur blur_of(const render_object& spec, const render_scene& scene, const file_info& info);

// An object's plan for a pass, from its file's header alone.
struct object_plan {
    prune_plan plan;   // what is loaded
    prune_plan asked;  // what the view asks for (z, k, k1), reported even when pruning is off
    prune_params params;
    double distance = 0;
    bool unpruned = false;
    object_blur blur;
    double footprint_px = 1;  // blur_footprint(blur): asked.z is screen_z times it (or a forced z)
    // The u of each cause alone: screen size, screen size with the defocus,
    // screen size with the motion (blur-driven pruning uses both together).
    double u_screen = 1, u_defocus = 1, u_motion = 1;
    // table_in_use: the table's values for this view (instances: at their u level).
    std::shared_ptr<const calibration_table> table;
    calibration_lookup lookup;
};

// The local mean's reach, in pixels: a 5 x 5 window (render.cpp).
inline constexpr int contrast_radius = 2;

// What a tile's pass shoots: the tile grown by halo pixels (the local
// mean's reach), clipped to the width x height frame; the whole frame
// without a tile. crop_to_tile then cuts the tile's pixels out of the shot's
// image (nothing where the shot is the tile).
pixel_rect tile_shot(const pixel_rect& tile, int width, int height, int halo);
void crop_to_tile(image& img, const pixel_rect& shot, const pixel_rect& tile);

// A lone object's shaded contrast, after its pass: each hit colour pulled
// toward the mean hit colour of the pixels around by alpha, background
// where a pixel is not covered (render.cpp).
void contrast_about_local_mean(image& img, double alpha, vec3f background);
// The same with an alpha per pixel (row-major, the image's size; empty:
// alpha for every pixel).
void contrast_about_local_mean(image& img, std::span<const float> alpha_of_pixel, vec3f background,
                               double alpha = 1);

// An object's plan for a pass, from its file's header alone (pass_layout.cpp).
object_plan plan_object(const render_object& spec, const render_scene& scene, const file_info& info,
                        pass_kind pass);

// How each object of a pass enters Embree, decided from the headers and plans
// alone, so that the memory estimate and the build agree (pass_layout.cpp).
struct prototype_spec {
    std::string file;
    prune_plan plan;  // object space, colours uncorrected (instances correct them per hit)
    uint64_t first_object = 0;  // the first instance's index (its spec gives the params)
    double area_factor = 1;     // the further area factor of its kept elements (the key's)
    uint64_t instances = 0;
    uint64_t frame_kept = 0;  // a tile's pass: what the frame keeps (plan.kept is 0 where no instance is loaded)
};
struct object_layout {
    object_plan planned;  // instances: planned.plan is the prototype's
    int64_t prototype = -1;  // >= 0: an instance of pass_layout::prototypes[prototype]
    double alpha = 1;        // instances: the albedo contrast alpha applied per hit
    // A tile's pass (render_settings::tile): the object can neither be seen
    // through the tile nor shadow what is; planned.plan.kept is then 0 and
    // frame_kept what the whole frame keeps.
    bool culled = false;
    uint64_t frame_kept = 0;
    bounds3f reach;  // a tile's pass: where the object's kept geometry can be, at most (world space)
};
struct pass_layout {
    std::vector<object_layout> objects;
    std::vector<prototype_spec> prototypes;
    // Two levels for many flattened objects (unless instancing is off, the
    // paper's one-level renderer): each gets a BVH of its own, built as soon
    // as it is loaded, and an identity instance above it. Embree's build
    // needs scratch memory in proportion to what it builds: one BVH over
    // everything peaks at about twice what it keeps, one per object at what
    // they all keep plus one object's scratch.
    bool own_bvh = false;
    bool own_compact = false;  // those BVHs compact (from the flattened objects' planned quads)
    bool packed = false;       // flattened objects' faces packed (render_settings::packing)
    uint64_t culled = 0;       // a tile's pass: the objects not loaded (object_layout::culled)
};
struct header_cache;
pass_layout layout_pass(const render_scene& scene, pass_kind pass, header_cache& headers);

// A tile's pass: marks the objects that cannot matter to the tile's pixels
// culled (tile_cull.cpp). Decided from the headers, the plans and the
// largest distance a kept element's vertex can move from its pivot; the
// layout's other decisions (instancing, BVHs) stay the whole frame's.
void cull_for_tile(const render_scene& scene, pass_layout& layout, header_cache& headers);

// What a chunked object's chunks are pruned for: the camera and its transform (pass_layout.cpp).
chunk_view chunk_view_of(const render_object& spec, const render_scene& scene);

// Files opened once per render or estimate, however many objects share them
// (a reader maps its file; only the pages a prefix touches are read).
struct header_cache {
    std::map<std::string, std::shared_ptr<sprune_reader>> readers;
    const std::shared_ptr<sprune_reader>& reader(const std::string& path) {
        auto it = readers.find(path);
        if (it == readers.end()) it = readers.emplace(path, std::make_shared<sprune_reader>(path)).first;
        return it->second;
    }
    const file_info& get(const std::string& path) { return reader(path)->info(); }
};

// Variation (render.h's element_variation) applied to an object's kept
// elements in object space: elements are the prefix's records (their index
// is their rank), vertices the pruned copy they own, bounds the object's
// (variation.cpp).
void apply_variation(const element_variation& variation, std::span<const element_record> elements,
                     std::span<vertex> vertices, const bounds3f& bounds);

// The memory a pass needs, from the headers and plans (memory.cpp).
memory_estimate estimate_pass(const render_scene& scene, pass_kind pass, header_cache& headers);
// Throws error when e is over budget, saying which pass (memory.cpp).
void check_budget(const memory_estimate& e, uint64_t budget, bool prepass);

}  // namespace sprune::render_detail
