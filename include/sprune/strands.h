// sprune: strands (hair, fur, grass as curves) as elements.
//
// A strand is an element without faces whose vertices are the control
// points of a curve, from root to tip, with a width at each
// (element_set::widths): a polyline (element_kind::linear) or a uniform
// cubic B-spline (element_kind::bspline), the curves Embree draws as
// RTC_GEOMETRY_TYPE_*_LINEAR_CURVE and *_BSPLINE_CURVE. Its area, what
// pruning preserves, is its length times its width: the integral of the
// width along the curve. Area scaling widens a kept strand (its width times
// s) and leaves its shape alone.
#pragma once

#include <string>
#include <vector>

#include "sprune/elements.h"

namespace sprune {

// Strands as users have them (OBJ "l" lines, PLY strand elements): runs of
// points, with a colour and a width at each point.
struct strand_input {
    element_kind kind = element_kind::linear;  // the basis of every strand
    std::vector<vec3f> positions;
    std::vector<vec3f> colors;     // empty (mid grey), or one per point, linear RGB
    std::vector<float> widths;     // empty (then `width` for every point), or one per point
    std::vector<uint32_t> sizes;   // points of each strand, in order; they add up to positions.size()
    float width = 0;               // where widths is empty: every point's width
};

// Checks strands against the limits (each of strand_min_points(kind) to
// strand_max_points points, finite positions, every width finite and > 0,
// at least one strand) and returns them as elements of one type named
// `type` (scale mode width), in their order, with their statistics. Throws
// error naming the first strand (0-based) that fails, e.g.
// "strand 3 has 1 point (a linear strand needs 2 to 64)".
element_set make_strands(const strand_input& input, const std::string& type);

// One strand's measures, from its control points and widths (count points
// from the given pointers): the length-weighted centroid (the pivot), its
// area (the integral of width along the curve), its length-weighted mean
// colour. A B-spline is measured on its curve, 8 steps a span; a polyline
// on its segments. A strand of zero length has area 0, the points' mean as
// pivot and their mean colour.
struct strand_measure {
    vec3f pivot;
    double area = 0;
    double length = 0;
    vec3f color;
};
strand_measure measure_strand(element_kind kind, const vertex* points, const float* widths, uint32_t count);

// The uniform cubic B-spline's point at t in [0, 1] of the span of control
// values p0..p3 (the span runs between points near p1 and p2).
template <typename T>
T bspline_point(const T& p0, const T& p1, const T& p2, const T& p3, float t) {
    const float s = 1 - t;
    const float b0 = s * s * s / 6, b1 = (3 * t * t * t - 6 * t * t + 4) / 6;
    const float b2 = (-3 * t * t * t + 3 * t * t + 3 * t + 1) / 6, b3 = t * t * t / 6;
    return p0 * b0 + p1 * b1 + p2 * b2 + p3 * b3;
}

}  // namespace sprune
