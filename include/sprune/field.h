// sprune: the built-in grass field, one object that reaches from the camera
// to the horizon (the test case for chunks.h).
#pragma once

#include <cstdint>

#include "sprune/mesh.h"
#include "sprune/strands.h"

namespace sprune {

struct field_params {
    uint64_t blades = 1000000;  // number of blades, each one element
    double width = 20;          // metres across x: the strip is x in [-width/2, width/2]
    double length = 200;        // metres along +y from y = 0
    double blade_height = 0.3;  // metres, a blade's mean height
    double blade_width = 0.01;  // metres, a blade's mean width at its base
    uint64_t seed = 1;
};

// A strip of grass on the ground plane z = 0: blades rooted uniformly at
// random in the strip, each a quad (base to the middle) and a triangle (the
// tapering tip) sharing two vertices, bent to one side by a random amount,
// facing a random way, with a per-blade green, darker at the root. The
// ground itself is not emitted. Deterministic for a seed. Throws error for
// a count of 0 or over 200,000,000, or a size that is not a positive number.
mesh generate_field(const field_params& params);

// The same field's blades (the same seed, the same blades) as strands
// (`generate field --curves`): each a polyline of 3 points, the polygon
// blade's root, middle and tip, of widths 1, 0.8 and 0.05 times its base
// width (about its area), a colour per point, darker at the root.
strand_input generate_field_strands(const field_params& params);

}  // namespace sprune
