// sprune: a scene as data: the camera, the sun, the sky, the settings and
// the objects that sprune/render/render.h draws and a JSON scene holds
// (sprune/scene_json.h reads and writes them; docs/scene.md). Plain data
// and the rules for its values, no renderer: the scene generators (the
// landscape) build scenes with it without Embree.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "sprune/prune.h"

namespace sprune {

struct camera {
    vec3f position{0, -5, 1};
    vec3f look_at{0, 0, 1};
    vec3f up{0, 0, 1};
    double fov_deg = 40;  // vertical field of view, (0, 180)
    int width = 256, height = 256;  // pixels, >= 1
    // Depth of field: a thin lens of this radius (world units) in the
    // camera's plane, focused on the plane at focus_distance along the view
    // direction. A point at depth d (along the view direction) is spread
    // over a circle of confusion 2 lens_radius |1/d - 1/focus| across, in
    // the film's tangent units (lens_coc_pixels: in pixels). 0: a pinhole.
    double lens_radius = 0;     // >= 0, finite
    double focus_distance = 0;  // > 0; 0: the distance to look_at
    double focus() const { return focus_distance > 0 ? focus_distance : double(length(look_at - position)); }
};

// A thin lens from its focal length and f-number (the scene's "f_number"
// with "focal_length", in world units): its radius is focal / (2 f_number).
double lens_radius_from_f_number(double focal_length, double f_number);
// The circle of confusion's diameter in pixels of c's film (its height and
// fov) of a point at depth d > 0 along its view direction; 0 for a pinhole.
double lens_coc_pixels(const camera& c, double depth);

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
// Packed faces (render_settings::packing) take the same three names.
compact_mode parse_packing_mode(const std::string& text);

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

// How strands (sprune/strands.h) are drawn: Embree's flat curves (ribbons
// always facing the ray, the cheaper) or round ones (tubes).
enum class strand_shape { flat, round };
inline constexpr enum_name<strand_shape> strand_shape_names[] = {{strand_shape::flat, "flat"}, {strand_shape::round, "round"}};
const char* to_string(strand_shape shape);
strand_shape parse_strand_shape(const std::string& text);  // a name above; throws error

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

// An object's transform at one frame (a JSON object's "keyframes").
struct transform_key {
    double frame = 1;
    std::array<float, 12> transform{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
};

// The transform at a frame: linear between the two keys around it, entry by
// entry (as Embree interpolates a motion-blur instance's matrices: exact for
// translation and scale, a rotation's in-between shrinks a little); the
// first key's before it and the last key's after it. No keys: fallback.
std::array<float, 12> transform_at(std::span<const transform_key> keys, double frame,
                                   const std::array<float, 12>& fallback);

struct render_object {
    std::string file;  // a .sprune file
    // Row-major 3x4 affine transform, object to world: p' = M p (last column translation).
    std::array<float, 12> transform{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    // A transform path (strictly increasing frames): sequence_frame sets
    // transform to the frame's and motion to the shutter's. Empty: still.
    std::vector<transform_key> keys;
    // Motion over the shutter: the transform at motion.size() >= 2 equally
    // spaced shutter times t = i / (size - 1), linear between them (an
    // Embree motion-blur instance; a ray at time t sees the object there,
    // its shadow ray too). Empty: transform at every time.
    std::vector<std::array<float, 12>> motion;
    prune_params params;  // params.contrast is ignored: contrast below decides
    bool kmax_given = false;  // false: params.kmax is set to the samples per pixel m * m
    bool prune = true;        // false: u forced to 1 (everything, uncorrected)
    // What the object is pruned for (prune.h's view_spec), handed to
    // make_plan as it is where it forces the plan:
    //   view.u > 0: keep this fraction, (0, 1];
    //   view.z > 0: prune for this scaled distance (z = 1: an element is one
    //               pixel across); at most one of u and z.
    // With neither (the default) the camera decides: z from its distance to
    // the transformed bounds centre, its fov and image height, and the
    // element size scaled by the transform. view.distance, fov_deg and
    // height_px are the camera's to say and are not read (`sprune render
    // --distance` places the camera); render() refuses a distance beside a
    // forced u or z.
    view_spec view;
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

// A rectangle of a frame's pixels: columns [x, x + width), rows [y, y + height).
struct pixel_rect {
    int x = 0, y = 0, width = 0, height = 0;
    bool empty() const { return width <= 0 || height <= 0; }
    bool operator==(const pixel_rect&) const = default;
};

struct render_settings {
    int spp = 8;          // m: m x m samples per pixel (kmax = m * m), >= 1
    uint64_t seed = 1;
    // The colour of rays that miss, drawn into an opaque image; none: the
    // image is transparent.
    std::optional<vec3f> background;
    compact_mode compact = compact_mode::automatic;
    strand_shape strands = strand_shape::flat;  // how strands are drawn
    uint64_t compact_threshold = 1u << 20;  // automatic: compact from this many quads on
    // Flattened objects' faces held packed: nearby faces in clusters, their
    // corners quantised within each cluster's box (8 bits where that is
    // under a 256th of a pixel from the camera, else 16), intersected by an
    // Embree user geometry, instead of a copy of their positions under
    // Embree's quads: about 18 to 31 bytes a kept quad with Embree's, against 85.
    // automatic: where the flattened objects keep compact_threshold quads or more.
    compact_mode packing = compact_mode::automatic;
    int threads = 0;                         // 0: all the machine's
    bool count_elements = false;  // count the distinct elements seen in each pixel
    int prepass_divisor = 4;      // calibration pre-passes: a pixel pair every this many pixels (1: all), >= 1
    // Bytes a pass may need (estimate_render_memory); render() throws error
    // before building a pass estimated over it. 0: default_memory_budget().
    uint64_t memory_budget = 0;
    instancing_mode instancing = instancing_mode::automatic;
    int u_levels = 4;      // instancing: levels of u per halving, >= 1 (u is rounded up to 2^(-i / u_levels))
    bool progress = true;  // progress bars on standard error, when it is a terminal (sprune/render/progress.h)
    // Blur-driven pruning: an object's z is its screen-size z times its
    // effective footprint in pixels, the pixel combined with its circle of
    // confusion and its motion on screen over the shutter (render.cpp's
    // blur_footprint). false: screen size alone, whatever the blur.
    bool blur_prune = true;
    // Pixels whose rays provably miss (outside the scene's bounds projected
    // onto the film) are the background without being traced; true traces
    // them anyway, for tests and timings that compare the two (same image).
    bool trace_every_pixel = false;
    // Empty: the whole frame. Else only these pixels of the camera's frame
    // are rendered (the image is the tile's size), the same bits as the
    // whole frame's: pruning is planned for the whole frame, and objects
    // that can neither be seen through the tile nor shadow what is seen
    // through it are not loaded (render.h's render_stats::objects_skipped).
    // Needs no calibration pre-passes (a file with a calibration table, or
    // --calibration table); sprune/render/tile.h splits a frame into tiles.
    pixel_rect tile;
};

// The camera at one frame. Frames are numbers (a key may sit between two
// integer frames).
struct camera_key {
    double frame = 1;
    vec3f position{0, -5, 1};
    vec3f look_at{0, 0, 1};
    double fov_deg = 40;  // vertical field of view, (0, 180)
};


// Motion over the shutter: a ray at shutter time t in [0, 1] (0 the
// shutter's opening, 1 its closing) sees the camera along these keys, their
// frame being t (camera_at; empty: render_scene::cam at every time).
// sequence_frame (sprune/render/sequence.h) makes them from a sequence's
// camera path and its shutter; times are stratified with the pixel's samples.
struct shutter_motion {
    std::vector<camera_key> camera;
    bool any() const { return !camera.empty(); }
};

struct render_scene {
    camera cam;  // the frame's camera: what objects are pruned for (its position, fov, lens)
    sun_light sun;
    vec3f sky{0.3f, 0.3f, 0.3f};  // constant ambient light
    render_settings settings;
    std::vector<render_object> objects;
    shutter_motion motion;  // none: a still camera
};

// render()'s rules for the values a scene holds, shared with the scene
// reader, which names the key that breaks one. Each returns "" where the
// value is allowed, else what is wrong, such as "must be in [1, 64] (got 0)"
// (render() prefixes the setting's name: "spp must be ...").
std::string spp_problem(int spp);                // [1, 64]
std::string image_side_problem(int pixels);      // width or height, [1, 65536]
std::string fov_problem(double degrees);         // (0, 180)
std::string camera_problem(const camera& c);     // finite; look_at apart from position; up not along the view
std::string lens_problem(const camera& c);       // lens_radius >= 0 and focus_distance >= 0, both finite
std::string transform_problem(const std::array<float, 12>& m);  // finite, invertible
std::string u_levels_problem(int levels);        // [1, 64]
std::string prepass_divisor_problem(int divisor);  // >= 1

// "123", "512M", "8G", "1.5GiB", "64 KB": bytes; K, M, G, T are powers of 1024.
// Throws error naming the text if it is not one.
uint64_t parse_byte_size(const std::string& text);

// The camera over time: base's up, width and height, and keys' position,
// look-at and field of view. No keys: base at every frame.
struct camera_path {
    camera base;
    std::vector<camera_key> keys;  // strictly increasing frame
};

// The camera at a frame: position, look_at and fov_deg linear between the
// two keys around frame, in double; the first key's before it and the last
// key's after it (clamped, not extrapolated). At a key's frame, exactly that
// key. Throws error when the keys' frames are not finite and strictly
// increasing, or frame is not finite.
camera camera_at(const camera_path& path, double frame);

// An inclusive range of frames, first <= last, both >= 0.
struct frame_range {
    int64_t first = 1, last = 1;
    int64_t count() const { return last - first + 1; }
};

// A scene that may be a sequence (sprune/render/sequence.h renders its frames;
// a JSON scene gives it by "keyframes", "frames" and "seed_per_frame").
struct render_sequence {
    // scene.cam: the camera at frames.first; its up, width and height are
    // the path's at every frame (camera_path's base).
    render_scene scene;
    std::vector<camera_key> keys;  // empty: scene.cam at every frame
    frame_range frames;  // "frames"; without it the integer frames within the keys' span, else 1-1
    bool frames_given = false;    // the scene has "frames"
    bool seed_per_frame = false;  // frame f renders with seed + f; false: every frame the scene's seed
    // "shutter": [open, close], frames relative to the frame (frame f's
    // shutter is open from f + open to f + close); open == close: no motion blur.
    double shutter_open = 0, shutter_close = 0;
    bool animated() const {
        if (!keys.empty() || frames_given) return true;
        for (const render_object& o : scene.objects)
            if (!o.keys.empty()) return true;
        return false;
    }
};

}  // namespace sprune
