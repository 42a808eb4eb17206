// Strands drawn by Embree's curves (curves.cpp). Internal to src/render.
//
// A scene whose object's file has strands (sprune/strands.h) is rendered
// here, not by the polygon passes: the object's pruned prefix, its widths
// scaled by the plan (prune_widths), as one Embree curve geometry per basis (polylines: *_LINEAR_CURVE; B-splines:
// *_BSPLINE_CURVE), flat (ribbons facing the ray) or round (tubes) by
// render_settings::strand_shape.
//
// Shading, per sample (Kajiya and Kay 1989, with T the unit tangent at the
// hit, L toward the sun, E toward the eye):
//   albedo (sky + sun sin(T, L) visible) + sun ks (max(0, sin(T,L) sin(T,E) - cos(T,L) cos(T,E)))^p visible
// with ks = strand_specular and p = strand_shininess, visible 0 or 1 from a
// shadow ray toward the sun (the sky, as for polygons, is unoccluded).
//
// Contrast is measured in the image's own pass and corrected on it: alpha
// from the strands the covered pixels see (their effective count, in the
// stats' effective_k), each hit colour pulled toward the local mean hit
// colour (render.cpp's contrast_about_local_mean); curves.cpp has the formula.
//
// Limits, each refused with an error naming the file: a scene of more than
// one object, a tile, motion over the shutter, chunks, the opacity fade.
#pragma once

#include "sprune/render/render.h"

namespace sprune::render_detail {

inline constexpr float strand_specular = 0.06f;  // ks: a dielectric fibre's reflectance, roughly
inline constexpr float strand_shininess = 40.0f;  // p: a highlight about 20 degrees wide

// Whether any object of the scene is a file with strands (headers only).
bool scene_has_strands(const render_scene& scene);

// Renders a scene of one strand object, as render() does a polygon one.
render_result render_strands(const render_scene& scene);

}  // namespace sprune::render_detail
