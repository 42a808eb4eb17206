// sprune: the built-in fur ball, strands grown on a closed body.
#pragma once

#include "sprune/strands.h"

namespace sprune {

struct fur_params {
    uint64_t strands = 100000;
    uint64_t seed = 1;
    double radius = 1;          // the body: a sphere of this radius about the origin
    double length = 0.3;        // a strand's mean length, in radii (each varies by +-20%)
    double width = 0;           // a strand's width at its root; 0: half the mean spacing of the roots
    uint32_t points = 6;        // control points a strand, within strands.h's limits for the curve
    element_kind curve = element_kind::linear;
    uint64_t clumps = 0;        // clumps of strands; 0: one for every 40 strands
    double clumping = 0.6;      // [0, 1]: how far a strand's tip is pulled to its clump's
    double curl = 0.15;         // the curl's radius at the tip, in strand lengths
    double turns = 1.5;         // the curl's turns along a strand
    vec3f colors[2] = {{0.30f, 0.16f, 0.06f}, {0.80f, 0.72f, 0.55f}};  // linear RGB: the two coats
};

// A fur ball: strands rooted over the sphere in clumps (roots spread about
// each clump's centre), grown along the surface normal and combed a little
// toward -z, each clump's tips drawn together, every strand curled about
// its direction, tapering to a third of its root width. A clump wears one
// of the two colours, in patches over the body, each strand darker at its
// root (a colour per point). The body itself is not emitted: the fur covers
// it. Deterministic for a seed. Throws error for parameters out of range.
strand_input generate_fur(const fur_params& params);

}  // namespace sprune
