// sprune: the built-in procedural plant (like the paper's Figure 1).
#pragma once

#include "sprune/mesh.h"

namespace sprune {

struct plant_params {
    uint64_t leaves = 320000;  // number of leaves (each one planar quad)
    uint64_t seed = 1;
    double height = 2.0;       // metres, roughly the plant's height
    double leaf_size = 1.0;    // leaf length relative to the default (0.0105 height at 320,000 leaves)
};

// A bush: a trunk splitting into branches and twigs, with leaves clustered
// along the twigs (varied size, orientation and colour). Each leaf is one
// kite-shaped quad with per-vertex colours; stems are not emitted as
// geometry. Deterministic for a seed.
mesh generate_plant(const plant_params& params);

}  // namespace sprune
