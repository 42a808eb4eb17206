// The built-in fur ball (fur.h).
#include "sprune/fur.h"

#include <cmath>
#include <numbers>

#include "sprune/random.h"

namespace sprune {

namespace {

struct fur_rng {
    splitmix64 bits;
    double uniform() { return double(bits.next() >> 11) * 0x1.0p-53; }  // [0, 1)
    double normal() {  // Box-Muller
        const double a = 1 - uniform(), b = uniform();
        return std::sqrt(-2 * std::log(a)) * std::cos(2 * std::numbers::pi * b);
    }
    vec3f on_sphere() {
        const double z = 2 * uniform() - 1, phi = 2 * std::numbers::pi * uniform(), r = std::sqrt(1 - z * z);
        return {float(r * std::cos(phi)), float(r * std::sin(phi)), float(z)};
    }
};

// Two unit vectors perpendicular to unit d and to each other.
void frame_of(vec3f d, vec3f& a, vec3f& b) {
    a = normalize(std::fabs(d.z) < 0.9f ? cross(d, vec3f{0, 0, 1}) : cross(d, vec3f{1, 0, 0}));
    b = cross(d, a);
}

}  // namespace

strand_input generate_fur(const fur_params& p) {
    if (p.strands == 0 || p.strands > (uint64_t{1} << 28)) throw error("fur: strands must be in [1, 2^28]");
    if (!(p.radius > 0 && std::isfinite(p.radius))) throw error("fur: the radius must be finite and > 0");
    if (!(p.length > 0 && std::isfinite(p.length))) throw error("fur: the length must be finite and > 0");
    if (!(p.width >= 0 && std::isfinite(p.width))) throw error("fur: the width must be finite and >= 0");
    if (!(p.clumping >= 0 && p.clumping <= 1)) throw error("fur: clumping must be in [0, 1]");
    if (!(p.curl >= 0 && std::isfinite(p.curl)) || !(p.turns >= 0 && std::isfinite(p.turns)))
        throw error("fur: curl and turns must be finite and >= 0");
    if (!is_strand(p.curve)) throw error("fur: the curve must be linear or bspline");
    if (p.points < strand_min_points(p.curve) || p.points > strand_max_points)
        throw error("fur: a " + std::string(to_string(p.curve)) + " strand has " + std::to_string(strand_min_points(p.curve)) +
                    " to " + std::to_string(strand_max_points) + " points");
    const uint64_t clumps = p.clumps > 0 ? std::min(p.clumps, p.strands) : std::max<uint64_t>(1, p.strands / 40);
    const double area = 4 * std::numbers::pi * p.radius * p.radius;
    const double spacing = std::sqrt(area / double(p.strands));
    const double width = p.width > 0 ? p.width : 0.5 * spacing;
    // Roots spread about their clump's centre by about the clumps' spacing,
    // so that neighbouring clumps overlap and the body is covered.
    const double spread = 0.6 * std::sqrt(area / double(clumps));
    const vec3f comb{0, 0, -0.35f};

    strand_input out;
    out.kind = p.curve;
    out.positions.reserve(p.strands * p.points);
    out.colors.reserve(p.strands * p.points);
    out.widths.reserve(p.strands * p.points);
    out.sizes.assign(p.strands, p.points);
    fur_rng rng{splitmix64{splitmix64_mix(p.seed)}};
    for (uint64_t c = 0; c < clumps; ++c) {
        const vec3f centre = rng.on_sphere();
        // Patches of the two coats: a smooth function's sign over the body.
        const float patch = std::sin(3.1f * centre.x + 1.3f) * std::sin(2.7f * centre.y + 0.4f) +
                            0.6f * std::sin(4.3f * centre.z + 2.1f);
        const vec3f coat = p.colors[patch > 0.1f ? 1 : 0];
        vec3f ta, tb;
        frame_of(centre, ta, tb);
        const vec3f clump_root = centre * float(p.radius);
        const vec3f clump_dir = normalize(centre + comb - centre * dot(comb, centre));
        const uint64_t first = c * p.strands / clumps, last = (c + 1) * p.strands / clumps;
        for (uint64_t s = first; s < last; ++s) {
            const vec3f normal =
                normalize(centre + (ta * float(rng.normal()) + tb * float(rng.normal())) * float(spread / p.radius));
            const vec3f root = normal * float(p.radius);
            const double len = p.length * p.radius * (0.8 + 0.4 * rng.uniform());
            const vec3f dir = normalize(normal + comb - normal * dot(comb, normal));
            vec3f ca, cb;
            frame_of(dir, ca, cb);
            const double phase = 2 * std::numbers::pi * rng.uniform();
            const float shade = float(0.85 + 0.3 * rng.uniform());
            for (uint32_t k = 0; k < p.points; ++k) {
                const float t = float(k) / float(p.points - 1);
                // Its own direction, bent toward its clump's as it grows, and
                // its offset from the clump's root closing by `clumping` at the tip.
                const vec3f grow = normalize(dir * (1 - t) + clump_dir * t);
                const vec3f offset = (root - clump_root) * float(1 - p.clumping * t);
                const double angle = phase + 2 * std::numbers::pi * p.turns * t;
                const vec3f curl = (ca * float(std::cos(angle)) + cb * float(std::sin(angle))) * float(p.curl * len * t);
                out.positions.push_back(clump_root + offset + grow * float(len * t) + curl);
                out.colors.push_back(coat * (shade * (0.55f + 0.45f * t)));
                out.widths.push_back(float(width * (1 - 0.67 * t)));
            }
        }
    }
    return out;
}

}  // namespace sprune
