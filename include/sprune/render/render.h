// sprune: the Embree ray tracer that renders pruned objects.
//
// A scene is a camera, a sun, a sky and objects, each a .sprune file placed
// by an affine transform and pruned for the view: z comes from the camera's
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
#include "sprune/prune.h"

namespace sprune {

struct camera {
    vec3f position{0, -5, 1};
    vec3f look_at{0, 0, 1};
    vec3f up{0, 0, 1};
    double fov_deg = 40;  // vertical field of view, (0, 180)
    int width = 256, height = 256;  // pixels, >= 1
};

struct sun_light {
    vec3f direction{0.3f, -0.5f, 0.8f};  // toward the sun (normalised when used), not zero
    vec3f color{1, 1, 1};                // reflected by a white surface facing the sun
};

// How contrast is preserved (paper section 2.3).
enum class contrast_mode {
    off,     // no correction
    albedo,  // the paper's approximation: vertex colours pulled toward the type's mean (equation 8)
    shaded,  // final shaded colours corrected with a measured alpha and means:
             // c' = m_unpruned + alpha (c - m_pruned), see render() in render.cpp
};
inline constexpr enum_name<contrast_mode> contrast_mode_names[] = {
    {contrast_mode::off, "off"}, {contrast_mode::albedo, "albedo"}, {contrast_mode::shaded, "shaded"}};
const char* to_string(contrast_mode mode);
contrast_mode parse_contrast_mode(const std::string& text);  // a name above; throws error

// When Embree's compact BVH (RTC_SCENE_FLAG_COMPACT) is used: it indexes into
// the vertex buffer instead of copying quads, less memory for slower traversal.
enum class compact_mode { automatic, on, off };
inline constexpr enum_name<compact_mode> compact_mode_names[] = {
    {compact_mode::automatic, "auto"}, {compact_mode::on, "on"}, {compact_mode::off, "off"}};
const char* to_string(compact_mode mode);
compact_mode parse_compact_mode(const std::string& text);  // a name above; throws error

// How objects that share a file enter Embree.
//   automatic: instanced where two or more objects share a file;
//   on:        every object that can be, instanced;
//   off:       every object flattened: its own world-space copy of what it
//              keeps (the paper's renderer, the baseline).
// An instance refers to a prototype: one pruned prefix of a file in object
// space, with u quantised up to a level 2^(-i / u_levels), shared by every
// instance of that file at that level through Embree instancing; the
// instance's transform, its normal and its colour correction (albedo
// contrast, equation 8 with the instance's own alpha) are applied per hit.
// Objects that cannot share a prototype are always flattened: calibrated
// ones (visible area, shaded contrast: their correction is measured on
// their own geometry) and varied ones (below).
enum class instancing_mode { automatic, on, off };
inline constexpr enum_name<instancing_mode> instancing_mode_names[] = {
    {instancing_mode::automatic, "auto"}, {instancing_mode::on, "on"}, {instancing_mode::off, "off"}};
const char* to_string(instancing_mode mode);
instancing_mode parse_instancing_mode(const std::string& text);  // a name above; throws error

// Per-object variation of the elements, as production plants have it: it
// makes every object unique, so a varied object is never instanced.
// Deterministic for a seed, and the same for an element whatever the prefix
// (element i's offsets depend on (seed, i) alone), so that pruning keeps a
// subset of the varied object.
//   bend:   a wind bend: a point at height fraction f of the object's bounds
//           (0 at its base, 1 at its top) moves f^2 * bend * height along a
//           horizontal wind direction drawn from the seed, its height kept
//           to first order (it also drops by f^4 bend^2 height / 2);
//   jitter: each element turns about its pivot by up to jitter * 45 degrees
//           around a random axis and moves by up to jitter times its own size
//           (the square root of its area).
struct element_variation {
    double bend = 0, jitter = 0;  // >= 0; both 0: none
    uint64_t seed = 0;
    bool any() const { return bend > 0 || jitter > 0; }
};

struct render_object {
    std::string file;  // a .sprune file
    // Row-major 3x4 affine transform, object to world: p' = M p (last column translation).
    std::array<float, 12> transform{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    prune_params params;  // params.contrast is ignored: contrast below decides
    bool kmax_given = false;  // false: params.kmax is set to the samples per pixel m * m
    bool prune = true;        // false: u forced to 1 (everything, uncorrected)
    double u = 0;             // > 0: force this fraction kept (instead of z from the camera)
    double z = 0;             // > 0: force this scaled distance
    // The defaults are the measured best (Figure 2): shaded contrast and
    // visible area. Both cost an unpruned pre-pass of the object.
    contrast_mode contrast = contrast_mode::shaded;
    // Visible-area correction (with params.area): the kept elements' area is
    // scaled by a further factor, found by the calibration pre-passes, that
    // makes the pruned object cover as many pixel samples as the unpruned one
    // (clumped elements overlap their neighbours; once pruned they overlap
    // less, and 1/u alone then over-covers). See render() in render.cpp.
    bool visible_area = true;
    // Where the object's file has a calibration table (sprune calibrate), the
    // table replaces the pre-passes that visible_area and shaded contrast
    // would run: the area factor, the shaded means and alpha come from it,
    // measured once per file, and no unpruned geometry is built. false: the
    // pre-passes even so (the measured reference).
    bool use_table = true;
    // Set by render() (not an input): the table is in use for this object.
    bool table_in_use = false;
    double area_factor = 1;  // a further area scale of the kept elements (visible_area finds its own)
    double alpha = 0;        // > 0: force this contrast alpha (albedo contrast), instead of equation 17's
    element_variation variation;
    // An object that spans many distances (a field of grass as one mesh):
    // z per chunk of its elements instead of one z (sprune/chunks.h: the
    // prefix its nearest part needs is read, split into chunks by a k-d tree
    // until each chunk's size is at most a quarter of its distance, and each
    // chunk keeps its own u of it). Chunked objects are flattened, take area
    // 1/u and albedo contrast per chunk (shaded contrast and visible area,
    // measured per image, do not apply), and cannot be varied.
    bool chunks = false;
    fade_mode fade = fade_mode::area;  // chunked objects fade by area only
};

struct render_settings {
    int spp = 8;          // m: m x m samples per pixel (kmax = m * m), >= 1
    uint64_t seed = 1;
    // The colour of rays that miss, drawn into an opaque image; none: the
    // image is transparent.
    std::optional<vec3f> background;
    compact_mode compact = compact_mode::automatic;
    uint64_t compact_threshold = 1u << 20;  // automatic: compact from this many quads on
    int threads = 0;                         // 0: all the machine's
    bool count_elements = false;  // count the distinct elements seen in each pixel
    int prepass_divisor = 4;      // calibration pre-passes: a pixel pair every this many pixels (1: all), >= 1
    // Bytes a pass may need (estimate_render_memory); render() throws error
    // before building a pass estimated over it. 0: default_memory_budget().
    uint64_t memory_budget = 0;
    instancing_mode instancing = instancing_mode::automatic;
    int u_levels = 4;      // instancing: levels of u per halving, >= 1 (u is rounded up to 2^(-i / u_levels))
    bool progress = true;  // progress bars on standard error, when it is a terminal (sprune/render/progress.h)
};

struct render_scene {
    camera cam;
    sun_light sun;
    vec3f sky{0.3f, 0.3f, 0.3f};  // constant ambient light
    render_settings settings;
    std::vector<render_object> objects;
};

// What happened to one object.
struct object_render_stats {
    std::string file;
    uint64_t elements_total = 0, elements_loaded = 0;
    uint64_t triangles = 0;  // quads count twice
    double u = 1, alpha = 1, k = 0, k1 = 0, z = 1, kmax = 0, distance = 0;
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
    // Which corrections were used: "table" (the file's calibration table),
    // "measured" (the pre-passes), "formula" (1/u and equation 17 from the
    // header's k1 estimate), or "none" (drawn whole: prune off, or u = 1).
    std::string calibration = "formula";
    double table_k_unpruned = 0, table_k_pruned = 0;  // the table's k at this z (table only)
    // The table's effective k (1 / sum(w_i^2), counted among its 16 x 16
    // samples) at this z, unpruned and pruned: what alpha is computed from.
    double table_k_effective_unpruned = 0, table_k_effective_pruned = 0;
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
    double build_seconds = 0;    // reading, pruning and Embree's build, both passes
    double prepass_seconds = 0;  // rendering the shaded-contrast pre-pass
    double render_seconds = 0;   // rendering the image
    uint64_t rays = 0;           // primary and shadow rays of the image's pass
    double rays_per_second = 0;
    uint64_t embree_bytes = 0;          // peak bytes Embree held (its memory monitor)
    uint64_t embree_bytes_current = 0;  // bytes Embree held when the image was done
    uint64_t peak_rss_bytes = 0;        // the process's peak resident set so far
    // Memory of the passes, measured (the largest over the passes): the
    // pruned vertex copies, and the file bytes the prefixes touched (header,
    // tables and the checksum chunks verified).
    uint64_t vertex_bytes = 0, mapped_bytes = 0;
    // estimate_render_memory's figures: the largest pass's total (what the
    // budget was checked against), the calibration pre-pass's (0 without
    // one), and the budget.
    uint64_t estimated_bytes = 0, estimated_prepass_bytes = 0, memory_budget = 0;
    // Instancing (the image's pass): the prototypes built, the objects drawn
    // as their instances, and the elements held in memory (each prototype
    // once, each flattened object once) against elements_loaded (drawn).
    uint64_t prototypes = 0, instances = 0, elements_stored = 0;
    bool compact = false;  // the image's scene was built with RTC_SCENE_FLAG_COMPACT
    bool counted = false;  // count_elements was on: counted_k and counted_pixels are meaningful
    int spp = 0, width = 0, height = 0;
};

struct render_result {
    image img;
    render_stats stats;
};

// render()'s rules for the values a scene holds, shared with the scene
// reader, which names the key that breaks one. Each returns "" where the
// value is allowed, else what is wrong, such as "must be in [1, 64] (got 0)"
// (render() prefixes the setting's name: "spp must be ...").
std::string spp_problem(int spp);                // [1, 64]
std::string image_side_problem(int pixels);      // width or height, [1, 65536]
std::string fov_problem(double degrees);         // (0, 180)
std::string camera_problem(const camera& c);     // finite; look_at apart from position; up not along the view
std::string transform_problem(const std::array<float, 12>& m);  // finite, invertible
std::string u_levels_problem(int levels);        // [1, 64]
std::string prepass_divisor_problem(int divisor);  // >= 1

// Renders the scene. Throws error for invalid settings, unreadable files,
// Embree failures (its error callback records them; they are checked after
// each commit and after rendering), and a pass estimated over the memory
// budget (checked for every pass before anything is built).
render_result render(const render_scene& scene);

// What one pass of render() needs in memory, estimated from the files'
// headers and the plans alone (no geometry is read). Per object: the kept
// prefix's faces and vertices in proportion to its elements; then
//   vertex_bytes: the pruned positions, 12 bytes a kept vertex plus one of padding
//                 (colours are read from the file and corrected per hit);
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
// "123", "512M", "8G", "1.5GiB", "64 KB": bytes; K, M, G, T are powers of 1024.
// Throws error naming the text if it is not one.
uint64_t parse_byte_size(const std::string& text);

// Reads a JSON scene (docs: see the comment at the top of scene_json.cpp).
// Object file names are relative to the scene file's folder. Errors name the
// file, and the line for syntax errors: "scene.json:14: ...".
render_scene read_scene_json(const std::string& path);

// The stats as a JSON document: the first object's u, alpha, k, k1, z, kmax
// at the top level beside the totals, and every object under "objects".
std::string stats_json(const render_stats& stats);

// The process's peak resident set size in bytes (getrusage), 0 if unknown.
uint64_t peak_rss_bytes();

}  // namespace sprune
