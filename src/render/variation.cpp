// Per-object variation of elements (render.h's element_variation): a wind
// bend of the whole object and a jitter of each element, applied to the kept
// elements after pruning, in object space.
#include <algorithm>
#include <cmath>
#include <numbers>

#include "render_detail.h"
#include "sprune/random.h"

namespace sprune::render_detail {

namespace {

// Rotation by angle about a unit axis (Rodrigues), applied to d.
vec3f rotate(vec3f d, vec3f axis, float angle) {
    float c = std::cos(angle), s = std::sin(angle);
    return d * c + cross(axis, d) * s + axis * (dot(axis, d) * (1 - c));
}

}  // namespace

void apply_variation(const element_variation& variation, std::span<const element_record> elements,
                     std::span<vertex> vertices, const bounds3f& bounds) {
    if (!variation.any()) return;
    const float base = bounds.lo.z, height = std::max(bounds.hi.z - bounds.lo.z, 1e-12f);
    // The wind's direction: one per object, from its seed.
    splitmix64 object_rng{splitmix64_mix(variation.seed ^ 0x9e3779b97f4a7c15ull)};
    const float wind_angle = float(2 * std::numbers::pi) * object_rng.next_float();
    const vec3f wind{std::cos(wind_angle), std::sin(wind_angle), 0};
    const float bend = float(variation.bend), jitter = float(variation.jitter);
    for (size_t i = 0; i < elements.size(); ++i) {
        const element_record& e = elements[i];
        if (e.first_vertex + uint64_t(e.vertex_count) > vertices.size()) break;  // not this prefix's
        vertex* v = vertices.data() + e.first_vertex;
        if (jitter > 0) {
            // Element i's draws depend on (seed, i) alone: the same whatever the prefix.
            splitmix64 r{splitmix64_mix(variation.seed * splitmix64_increment + splitmix64_mix(i))};
            float a = 2 * float(std::numbers::pi) * r.next_float(), cz = 2 * r.next_float() - 1;
            float sz = std::sqrt(std::max(0.0f, 1 - cz * cz));
            vec3f axis{sz * std::cos(a), sz * std::sin(a), cz};
            float angle = jitter * float(std::numbers::pi / 4) * (2 * r.next_float() - 1);
            float b = 2 * float(std::numbers::pi) * r.next_float(), dz = 2 * r.next_float() - 1;
            float ds = std::sqrt(std::max(0.0f, 1 - dz * dz));
            vec3f offset = vec3f{ds * std::cos(b), ds * std::sin(b), dz} *
                           (jitter * std::sqrt(std::max(0.0f, e.area)) * std::cbrt(r.next_float()));
            for (uint32_t k = 0; k < e.vertex_count; ++k)
                v[k].position = e.pivot + offset + rotate(v[k].position - e.pivot, axis, angle);
        }
        if (bend > 0) {
            for (uint32_t k = 0; k < e.vertex_count; ++k) {
                vec3f& p = v[k].position;
                float f = std::clamp((p.z - base) / height, 0.0f, 1.0f);
                float sway = f * f * bend;
                p = p + wind * (sway * height);
                p.z -= 0.5f * sway * sway * height;
            }
        }
    }
}

}  // namespace sprune::render_detail
