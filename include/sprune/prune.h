// sprune: the pruning math (FORMULAS.md; the paper's sections 2.1 to 2.4).
//
// Symbols follow the paper's Figure 5: z distance (scaled so that z = 1 where
// an element is one pixel across), h the z at which half the elements are
// pruned, u the fraction unpruned, x the position in the reverse pruning
// order, s the area scale, t the half-size of the transition region, k the
// elements per pixel (k1 at z = 1, kmax at most), alpha the contrast factor.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sprune/elements.h"

namespace sprune {

// The light another renderer will draw a pruned export under (prune_file,
// where the file has a calibration table): the shadows and sky occlusion
// that the pruned neighbours no longer cast are baked into the kept
// elements' colours for it, as the table's ratio of unpruned to pruned mean
// shading (shading_ratio, calibration_table.h).
struct export_light {
    bool bake = true;             // false: nothing baked (a renderer without shadows or sky occlusion)
    vec3f sun_dir{};              // toward the sun, in the file's frame; zero: no particular sun
    vec3f sun_color{1, 1, 1};     // with sun_dir: what a white surface facing the sun reflects
    vec3f sky{0.3f, 0.3f, 0.3f};  // with sun_dir: the uniform sky's radiance (the object occludes it)
};

// Parameters shared by `sprune prune`, `sprune render` and the library.
struct prune_params {
    double h = 3;             // z where half the elements are pruned; > 1
    double transition = 0.1;  // requested half-size of the transition region ("trans"); [0, 0.5]
    double kmax = 64;         // most elements a pixel can see (samples per pixel); >= 1
    double k1 = 0;            // elements per pixel at z = 1; 0 = estimate from the file's header
    bool area = true;         // scale kept elements' area (section 2.2)
    bool contrast = true;     // pull kept colours toward the type mean (section 2.3)
    bool exact_area = false;  // renormalise so each type's kept area equals its total exactly
    bool use_table = true;    // where the file has a calibration table, its area factor and alpha (prune_file)
    export_light light{};     // with the table, the shading baked into the colours (prune_file)
};
// Throws error naming the parameter if any is out of range.
void validate(const prune_params& params);

// u(z), equation 1: 1 for z <= 1, else z^(-log_h 2).
double unpruned_fraction(double z, double h);
// Its inverse: the z at which u in (0, 1] is reached, u^(-log_2 h) (1 at u = 1).
double pruning_distance(double u, double h);

// The transition region for a given u and requested half-size (FORMULAS.md 5).
struct transition_region {
    double u = 1;      // fraction unpruned
    double t = 0;      // half-size actually used, adjusted at the ends
    double s_min = 1;  // area scale at x = u + t
    double s_max = 1;  // area scale for x < u - t
};
transition_region make_transition(double u, double trans);

// s(x): the area scale of the element at position x in the order.
// Never increases with x; integrates to 1 over [0, 1].
double area_scale(const transition_region& region, double x);

// Elements that must be read: ceil((u + t) n), at most n; 0 for n = 0.
uint64_t kept_count(const transition_region& region, uint64_t n);

// Whether the region leaves none of n > 0 elements drawn: the first, at x =
// 1 / (2n), already has s = 0 (it lies past u + t, u - t when t = 0). A
// one-element object goes at u + t <= 1/2 (u <= 0.4 with t = 0.1); the
// command line warns of it.
bool prunes_every_element(const transition_region& region, uint64_t n);

// alpha, equation 17: sqrt(min(u k1 z^2, kmax) / min(k1 z^2, kmax)).
double contrast_alpha(double u, double z, double k1, double kmax);

// The area of every element of an object: its types' total areas summed.
double total_area(std::span<const element_type> types);
// The element size z is measured in: the square root of the mean element
// area of an object of n elements, times length_scale (a transform's, for
// world units); 1 where there are no elements or no area.
double element_size(std::span<const element_type> types, uint64_t n, double length_scale = 1);

// z from a camera: z = 1 where an element of size element_size (world units,
// e.g. sqrt of the mean element area) spans one pixel of an image height_px
// high with vertical field of view fov_deg, at the given distance.
double z_from_distance(double distance, double fov_deg, int height_px, double element_size);

// The effective footprint of a blurred pixel, in pixels: how many times
// farther an unblurred object would have to be for a pixel to average as
// many of its elements as this one's blur does (so z_eff = z w, for
// pruning and for k = k1 z_eff^2 alike). A pixel's samples spread over
// the pixel box (width 1), the lens's circle of confusion (a disc of
// diameter coc_px) and the object's motion on the film over the shutter (a
// segment of length motion_px). The elements a filter averages grow with its
// noise-equivalent area, 1 / integral of the normalised filter squared;
// each part replaced by the Gaussian of the same variance (per axis: the box
// 1/12, the disc coc^2/16, the segment motion^2/12 along its direction) it is
// proportional to the product of the two axes' standard deviations, so
//   w^2 = sqrt((1 + motion^2 + 3/4 coc^2) (1 + 3/4 coc^2)),
// 1 without blur. A disc grows the area in both directions (w ~ 0.87 coc),
// a motion in one only (w ~ sqrt(motion)): docs/results.md measures it
// against the unpruned blurred render.
double blur_footprint(double coc_px, double motion_px);

// The contrast alpha a blurred pixel takes, from the alpha of equation 17
// (or the calibration table's) at the effective footprint w. Contrast is
// corrected pixel by pixel (each hit, or each pixel about its 5 x 5 local
// mean): it assumes that pruning's extra noise is independent from pixel to
// pixel, each pixel averaging its own elements. Blurred over w pixels,
// neighbouring pixels share their elements, so the extra noise is common to
// the w x w pixels around; what differs from pixel to pixel is the
// sampling's noise, which pruning does not raise. Only about 1 / w^2 of the
// extra variance is the pixel's own, so
//   alpha_w^2 = 1 - (1 - alpha^2) / w^2:
// alpha at w = 1, toward 1 as the blur grows (docs/results.md measures it).
double blurred_contrast_alpha(double alpha, double footprint_px);

// k1 estimate: n divided by the pixels the object covers at z = 1. The
// covered area is the mean projected area of the bounding box (its surface
// area / 4, Cauchy's formula), measured in pixels of side element_size.
double estimate_k1(uint64_t n, const bounds3f& bounds, double element_size);

// Everything the per-element loop needs, decided once per object and view.
struct prune_plan {
    uint64_t total = 0;          // n
    uint64_t kept = 0;           // elements read and written
    double z = 1, k = 0, k1 = 0; // distance, elements per pixel k = k1 z^2, and k1
    double alpha = 1;            // contrast factor (1 when contrast is off)
    transition_region region;
    bool area = true;
    std::vector<vec3f> type_means;     // c-bar per type
    std::vector<double> type_factor;   // extra area factor per type (exact_area), else 1
    std::vector<vec3f> type_shading;   // per type, the colours' further factor (a baked shading
                                       // ratio, apply_calibration); empty: none
};

// What the view asks for: exactly one of u, z and distance (0: not given).
// The command line's --u, --z, --distance, --fov and --height fill one, and
// a renderer's object carries one (scene.h's render_object::view).
struct view_spec {
    double u = 0;          // > 0: force this fraction kept, (0, 1]
    double z = 0;          // > 0: this scaled distance (z = 1: an element spans one pixel), finite
    double distance = 0;   // > 0: the camera's distance in world units, finite; z from it (z_from_distance)
    double fov_deg = 40;   // with distance: the vertical field of view in degrees, (0, 180)
    int height_px = 1080;  // with distance: the image height in pixels, >= 1
};

// Makes a plan for an object whose types, element count, bounds are given.
// Throws error on invalid parameters (u outside (0,1], negative distance ...).
prune_plan make_plan(std::span<const element_type> types, uint64_t n, const bounds3f& bounds,
                     const view_spec& view, const prune_params& params);

// How elements in the transition region fade out (the paper's section 2.4:
// "more transparent or smaller").
//   area:    by size: element i's area scales by s(x_i) (Figure 4b);
//   opacity: by transparency: every kept element takes the full scale
//            s_max, and its opacity is s(x_i) / s_max (element_opacity): the
//            same expected area times opacity, without the shrinking. The
//            renderer blends a fading element by its opacity in every
//            sample (alpha compositing, front to back, and shadow rays
//            attenuated by 1 - opacity); its pre-passes keep or pass it by
//            a draw, the same in expectation.
enum class fade_mode { area, opacity };
inline constexpr enum_name<fade_mode> fade_mode_names[] = {{fade_mode::area, "area"}, {fade_mode::opacity, "opacity"}};
const char* to_string(fade_mode mode);
fade_mode parse_fade_mode(const std::string& text);  // a name above; throws error

// Whether the plan's elements fade by opacity: the opacity fade, and a
// transition region whose elements would shrink (u < 1, s_min < s_max).
bool fades_by_opacity(const prune_plan& plan, fade_mode fade);
// The plan the kept elements' positions are scaled by: plan itself, or under
// the opacity fade every element at the full scale s_max.
prune_plan faded_shape(const prune_plan& plan, fade_mode fade);
// Element i's (0-based) opacity under the opacity fade: s(x_i) / s_max.
double element_opacity(const prune_plan& plan, uint64_t i);

// Exact-area renormalisation: given the plan and the first plan.kept element
// records, sets plan.type_factor so that, per type, sum(s_i a_i) over the kept
// elements equals the type's total area (types with no kept area keep 1).
void apply_exact_area(prune_plan& plan, std::span<const element_type> types,
                      std::span<const element_record> kept_elements);

// The per-element loop: writes the plan.kept elements' scaled and recoloured
// vertices (a strand's positions are copied: its width scales instead,
// prune_widths) (and normals, if in_normals is not empty) to out, which must hold
// as many vertices as the kept elements own. A colour c becomes
// r (alpha c + (1 - alpha) c-bar), r its type's plan.type_shading per
// channel (1 where that is empty: the same bits as without it). Faces need
// no change: the kept elements are a prefix, so their indices stay valid.
// At z <= 1 (u = 1, alpha = 1) the output equals the input bit for bit.
void prune_vertices(const prune_plan& plan, std::span<const element_record> elements,
                    std::span<const vertex> in_vertices, std::span<const vec3f> in_normals,
                    std::span<vertex> out_vertices, std::span<vec3f> out_normals);

// The widths of the kept strands (element_set::widths), each strand's
// scaled by the s prune_vertices gives its element (a strand's area is its
// length times its width, so the width scales by s; polygon vertices' 0
// stay 0). out must hold as many widths as the kept elements own vertices.
// At u = 1 (or with area correction off and no transition) the widths are
// copied bit for bit.
void prune_widths(const prune_plan& plan, std::span<const element_record> elements,
                  std::span<const float> in_widths, std::span<float> out_widths);

// One element's part of prune_vertices, for callers that choose each
// element's scale and colour themselves (chunks.h): its vertices scaled by
// area scale s about its pivot (by its scale mode) and recoloured
// c' = alpha c + color_offset, where color_offset = (1 - alpha) c-bar of its
// type (equation 8). in and out point at its vertex_count vertices; normals
// likewise, or null. Same operations, so the same bits, as prune_vertices.
void prune_element(const element_record& e, float s, float alpha, vec3f color_offset,
                   const vertex* in, vertex* out, const vec3f* in_normals, vec3f* out_normals);

// Scale applied to element i (0-based) by the plan: s(x_i) times its type's factor,
// or 1 where area correction is off and the element is kept.
double element_scale(const prune_plan& plan, uint64_t i, uint16_t type);

}  // namespace sprune
