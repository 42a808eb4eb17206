// sprune: the Embree ray tracer that renders pruned objects.
//
// A scene (sprune/scene.h; its JSON, sprune/scene_json.h) is a camera, a
// sun, a sky and objects, each a .sprune file placed by an affine transform
// and pruned for the view: z comes from the camera's
// distance to the object's transformed bounds centre, u and alpha from the
// pruning plan, and only the prefix of kept elements is read from the file.
//
// Shading, per sample of a pixel (m x m stratified jittered samples, box
// filter, each sample weighs 1/(m m)):
//   hit:  albedo * (sun_color * max(0, dot(n, sun_dir)) * visible + sky_color)
//         where n is the geometric normal turned toward the viewer (two-sided
//         Lambert), visible is 0 or 1 from a shadow ray toward the sun, and
//         the sky term is a constant ambient light (no occlusion);
//   miss: the background, or black when there is none.
// The image's RGB is the average of its samples; alpha is coverage, the
// fraction of samples that hit geometry. With a background the image is
// opaque (image::opaque); with none it is transparent, its colour that of
// the hits alone, associated with alpha (sprune/render/image.h).
//
// Deterministic: each pixel's samples come from a generator seeded by
// (seed, pixel index), so the image does not depend on the thread count.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "sprune/render/image.h"
#include "sprune/scene.h"
#include "sprune/scene_json.h"

namespace sprune {

// What happened to one object.
struct object_render_stats {
    std::string file;
    uint64_t elements_total = 0, elements_loaded = 0;
    uint64_t triangles = 0;  // quads count twice
    uint64_t segments = 0;   // strands: the curve segments drawn (a polyline's between points, a B-spline's spans)
    double u = 1, alpha = 1, k = 0, k1 = 0, z = 1, kmax = 0, distance = 0;
    // Blur (render_settings::blur_prune): the circle of confusion's diameter
    // and the motion over the shutter, in pixels; the effective footprint w
    // (prune.h's blur_footprint) and the screen-size z (z is z_screen w
    // where blur drives pruning); the u that screen size alone, screen size
    // with the defocus and screen size with the motion would give.
    double coc_px = 0, motion_px = 0, footprint_px = 1, z_screen = 1;
    double u_screen = 1, u_defocus = 1, u_motion = 1;
    // Shaded contrast only: per type, the mean shaded colour of hits measured
    // unpruned (the target) and pruned (the origin) by the pre-passes; alpha
    // is then the measured one.
    std::vector<vec3f> mean_shaded, mean_pruned;
    // Calibration: the pixel noise of hit luminance, unpruned and pruned.
    std::array<double, 2> prepass_variance{0, 0};
    // Calibration (visible area or shaded contrast): the area factor applied,
    // and the coverage (mean alpha over the pre-pass pixels) unpruned, pruned
    // with 1/u alone, and pruned with the factor.
    double area_factor = 1;
    std::array<double, 3> prepass_coverage{0, 0, 0};
    // Where the coverage model's factor left the pruned coverage more than 1%
    // off and a second step followed: the model's factor and the coverage it
    // gave (both 0 where there was no second step).
    std::array<double, 2> area_first_guess{0, 0};
    // The opacity fade under a table: the coverage of the pruned object faded
    // by area (the reference), by opacity with the table's area factor, and
    // by opacity with the factor applied (area_factor); 0 where not measured.
    std::array<double, 3> fade_coverage{0, 0, 0};
    // Which corrections were used: "table" (the file's calibration table),
    // "measured" (the pre-passes), "formula" (1/u and equation 17 from the
    // header's k1 estimate), or "none" (drawn whole: prune off, or u = 1).
    std::string calibration = "formula";
    double table_k_unpruned = 0, table_k_pruned = 0;  // the table's k at this z (table only)
    // The table's effective k (1 / sum(w_i^2), counted among its 16 x 16
    // samples) at this z, unpruned and pruned: equation 17's alpha_k.
    double table_k_effective_unpruned = 0, table_k_effective_pruned = 0;
    double table_alpha_k = 1;
    // The table's measured detail at this z, unpruned and pruned: alpha where
    // the table has it (a table of format version 1 does not: alpha_k).
    double table_detail_unpruned = 0, table_detail_pruned = 0;
    // count_elements: the mean number of distinct elements seen by the pixels
    // whose every sample hit this object, and how many such pixels there were.
    // effective_k: the mean over those pixels of 1 / sum(w_i^2), w_i the
    // fraction of the pixel's samples that saw element i.
    // pooled_k: 1 / the mean over those pixels of sum(w_i^2), the factor of
    // their mean colour variance (alpha^2 is its pruned over unpruned ratio).
    double counted_k = 0, effective_k = 0, pooled_k = 0;
    uint64_t counted_pixels = 0;
    // Chunked objects: the chunks, and the range of their u (u above is the
    // fraction of the object's elements kept over all chunks).
    uint64_t chunks = 0;
    double chunk_u_min = 1, chunk_u_max = 1;
};

struct render_stats {
    std::vector<object_render_stats> objects;
    uint64_t elements_total = 0, elements_loaded = 0, triangles = 0;  // over all objects
    uint64_t segments = 0;  // strands' curve segments, over all objects
    double build_seconds = 0;    // reading, pruning and Embree's build, both passes
    double prepass_seconds = 0;  // rendering the shaded-contrast pre-pass
    double render_seconds = 0;   // rendering the image
    uint64_t rays = 0;           // primary and shadow rays of the image's pass
    double rays_per_second = 0;
    uint64_t embree_bytes = 0;          // peak bytes Embree held (its memory monitor)
    uint64_t embree_bytes_current = 0;  // bytes Embree held when the image was done
    uint64_t peak_rss_bytes = 0;        // the process's peak resident set so far
    // Memory of the passes, measured (the largest over the passes): the
    // pruned vertex copies (or packed faces), and the file bytes the prefixes touched (header,
    // tables and the checksum chunks verified).
    uint64_t vertex_bytes = 0, mapped_bytes = 0;
    // estimate_render_memory's figures: the largest pass's total (what the
    // budget was checked against), the calibration pre-pass's (0 without
    // one), and the budget.
    uint64_t estimated_bytes = 0, estimated_prepass_bytes = 0, memory_budget = 0;
    // The measured calibration's pre-passes: a pixel pair every this many
    // pixels, or 1 (every pixel; where the objects cover few of the sparse
    // ones); 0 without pre-passes.
    int prepass_stride = 0;
    // Instancing (the image's pass): the prototypes built, the objects drawn
    // as their instances, and the elements held in memory (each prototype
    // once, each flattened object once) against elements_loaded (drawn).
    uint64_t prototypes = 0, instances = 0, elements_stored = 0;
    bool compact = false;  // the image's scene was built with RTC_SCENE_FLAG_COMPACT
    // The image's faces held packed (render_settings::packing), by the size
    // of their corners' grid: 8 bits, 16 bits (0, 0: none packed).
    uint64_t packed_faces_8bit = 0, packed_faces_16bit = 0;
    bool counted = false;  // count_elements was on: counted_k and counted_pixels are meaningful
    int spp = 0, width = 0, height = 0;  // the frame's size (a tile's image is the tile's)
    // A tile's render (render_settings::tile): its rectangle, and the
    // objects not loaded because they cannot matter to it (empty, 0: the frame).
    pixel_rect tile;
    uint64_t objects_skipped = 0;
};

struct render_result {
    image img;
    render_stats stats;
};

// Renders the scene. Throws error for invalid settings, unreadable files,
// Embree failures (its error callback records them; they are checked after
// each commit and after rendering), and a pass estimated over the memory
// budget (checked for every pass before anything is built).
render_result render(const render_scene& scene);

// What one pass of render() needs in memory, estimated from the files'
// headers and the plans alone (no geometry is read). Per object: the kept
// prefix's faces and vertices in proportion to its elements; then
//   vertex_bytes: the pruned positions, 12 bytes a kept vertex plus one of padding
//                 (colours are read from the file and corrected per hit), or
//                 packed faces (render_settings::packing): 12 or 24 bytes a
//                 face's corners, as its clusters' distance from the camera
//                 chooses, its index and its cluster's share;
//   embree_bytes: Embree's BVH and quad data at the build's peak, a measured
//                 constant per quad (compact or not) and per object (see
//                 render.cpp, where they come from);
//   mapped_bytes: the file pages the prefix touches (header and tables, and
//                 each checksum chunk the prefix reaches): resident while read;
//   fixed_bytes:  the image (4 floats a pixel), the calibration images, the
//                 largest prefix's transient pruned copy (24 bytes a vertex), the
//                 per-row sums, and per-object bookkeeping.
struct memory_estimate {
    uint64_t vertex_bytes = 0, embree_bytes = 0, mapped_bytes = 0, fixed_bytes = 0;
    // quads and triangles (quads count twice): the geometry held (a
    // prototype once, however many instances draw it).
    uint64_t objects = 0, quads = 0, triangles = 0;
    uint64_t prototypes = 0, instances = 0;
    bool compact = false;  // the pass would be built with RTC_SCENE_FLAG_COMPACT
    uint64_t total() const { return vertex_bytes + embree_bytes + mapped_bytes + fixed_bytes; }
};
// unpruned = false: the largest of the passes render() would build (the
// calibration pre-pass loads calibrated objects whole; then the image pass).
// unpruned = true: one pass with every object whole (u = 1), the baseline a
// scene could not be rendered with. Both follow scene.settings.instancing
// (off: every object flattened, as the paper's renderer held it). Throws
// error for unreadable files.
memory_estimate estimate_render_memory(const render_scene& scene, bool unpruned);
inline uint64_t estimate_render_bytes(const render_scene& scene, bool unpruned) {
    return estimate_render_memory(scene, unpruned).total();
}

// 80% of physical memory (sysconf), or of the cgroup's limit where that is lower.
uint64_t default_memory_budget();

// The stats as a JSON document: the first object's u, alpha, k, k1, z, kmax
// at the top level beside the totals, and every object under "objects".
std::string stats_json(const render_stats& stats);

// The process's peak resident set size in bytes (getrusage), 0 if unknown.
uint64_t peak_rss_bytes();

}  // namespace sprune
