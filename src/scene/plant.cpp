// The built-in plant: a bush of branching stems with leaves along its twigs.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "sprune/plant.h"
#include "sprune/random.h"

namespace sprune {

namespace {

struct rng {
    splitmix64 bits;
    float uniform() { return bits.next_float(); }  // [0, 1)
    float range(float a, float b) { return a + (b - a) * uniform(); }
    vec3f direction() {  // uniform on the sphere
        float z = range(-1, 1), phi = range(0, 2 * std::numbers::pi_v<float>);
        float r = std::sqrt(std::max(0.0f, 1 - z * z));
        return {r * std::cos(phi), r * std::sin(phi), z};
    }
};

// v at unit length; up (+z) for a zero v.
vec3f unit_or_up(vec3f v) { return length(v) > 0 ? normalize(v) : vec3f{0, 0, 1}; }

// A perpendicular to d, rotated by angle around it.
vec3f perpendicular(vec3f d, float angle) {
    vec3f helper = std::fabs(d.z) < 0.9f ? vec3f{0, 0, 1} : vec3f{1, 0, 0};
    vec3f a = unit_or_up(cross(d, helper)), b = cross(d, a);
    return a * std::cos(angle) + b * std::sin(angle);
}

struct stem {
    vec3f start, direction;
    float length;
    int depth;
};

// Branches grow from points along their parent, leaning away from it and
// spiralling by the golden angle, each generation shorter; the crown is a
// rounded dome because upper branches are shorter than lower ones.
void grow(std::vector<stem>& out, const stem& parent, int max_depth, rng& r) {
    out.push_back(parent);
    if (parent.depth == max_depth) return;
    int children = parent.depth == 0 ? 7 : 5;
    const float golden = std::numbers::pi_v<float> * (3 - std::sqrt(5.0f));
    float phase = r.range(0, 6.3f);
    for (int c = 0; c < children; ++c) {
        float along = parent.depth == 0 ? r.range(0.3f, 0.95f) : r.range(0.2f, 0.95f);
        float lean = r.range(0.5f, 1.0f);  // radians from the parent
        vec3f side = perpendicular(parent.direction, phase + golden * float(c));
        vec3f dir = unit_or_up(parent.direction * std::cos(lean) + side * std::sin(lean));
        dir = unit_or_up(dir + vec3f{0, 0, 0.25f});  // phototropism: a little upward
        float shrink = parent.depth == 0 ? 0.75f * (1.1f - 0.5f * along) : 0.55f;
        stem child{parent.start + parent.direction * (parent.length * along), dir,
                   parent.length * shrink * r.range(0.8f, 1.2f), parent.depth + 1};
        grow(out, child, max_depth, r);
    }
}

}  // namespace

mesh generate_plant(const plant_params& params) {
    if (params.leaves == 0) throw error("a plant needs at least one leaf");
    if (params.leaves > 200'000'000) throw error("at most 200,000,000 leaves in one plant");
    if (!(params.height > 0) || !std::isfinite(params.height))
        throw error("plant height must be a positive number");
    if (!(params.leaf_size > 0) || !std::isfinite(params.leaf_size))
        throw error("leaf size must be a positive number");
    rng r{{params.seed * 0x2545f4914f6cdd1dull + 12345}};
    float height = float(params.height);

    std::vector<stem> stems;
    grow(stems, stem{{0, 0, 0}, {0, 0, 1}, 0.55f * height, 0}, 3, r);

    // Leaves go on the two youngest generations, in proportion to stem length.
    std::vector<double> cumulative;
    std::vector<const stem*> bearers;
    double total = 0;
    for (const stem& s : stems)
        if (s.depth >= 2) {
            total += s.length;
            cumulative.push_back(total);
            bearers.push_back(&s);
        }

    // Leaf size falls with the count so that the plant's leaf area, and so
    // its look, stays about the same at any density (0.0105 height at
    // 320,000: dense, but with gaps, so pruning without area correction shows).
    float leaf_length =
        0.0105f * float(params.leaf_size) * height * std::sqrt(320000.0f / float(params.leaves));
    leaf_length = std::min(leaf_length, 0.2f * height);

    mesh m;
    size_t n = params.leaves;
    m.positions.reserve(4 * n);
    m.colors.reserve(4 * n);
    m.face_sizes.assign(n, 4);
    m.face_indices.reserve(4 * n);
    for (size_t i = 0; i < n; ++i) {
        double pick = r.uniform() * total;
        size_t b = std::lower_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin();
        const stem& s = *bearers[std::min(b, bearers.size() - 1)];
        float t = r.range(0.1f, 1.0f);
        vec3f base = s.start + s.direction * (s.length * t);
        // Leaves point outward from the stem and a little toward the light,
        // with a random roll: orientations vary widely, as on a real bush.
        vec3f out = perpendicular(s.direction, r.range(0, 6.3f));
        vec3f dir = unit_or_up(out * 0.8f + s.direction * 0.4f + r.direction() * 0.35f);
        vec3f side = unit_or_up(cross(dir, unit_or_up(r.direction() + vec3f{0, 0, 1.5f})));
        float len = leaf_length * r.range(0.6f, 1.4f);
        float width = len * r.range(0.3f, 0.45f);
        base = base + out * (0.2f * len);
        vec3f mid = base + dir * (0.4f * len);
        uint32_t first = uint32_t(m.positions.size());
        m.positions.push_back(base);
        m.positions.push_back(mid + side * (0.5f * width));
        m.positions.push_back(base + dir * len);
        m.positions.push_back(mid - side * (0.5f * width));
        // Greens from dark to yellowish, lighter toward the tip; a few leaves
        // turning (reddish-brown) give the colour variance contrast works on.
        float hue = r.uniform();
        float value = r.range(0.55f, 1.0f);
        vec3f green = hue < 0.06f ? vec3f{0.55f, 0.30f, 0.12f}
                                  : vec3f{0.18f + 0.25f * hue, 0.45f + 0.15f * hue, 0.10f};
        for (int v = 0; v < 4; ++v) {
            float tip = v == 2 ? 1.15f : v == 0 ? 0.85f : 1.0f;
            vec3f srgb = green * (value * tip);
            m.colors.push_back({srgb_to_linear(std::min(srgb.x, 1.0f)),
                                srgb_to_linear(std::min(srgb.y, 1.0f)),
                                srgb_to_linear(std::min(srgb.z, 1.0f))});
            m.face_indices.push_back(first + uint32_t(v));
        }
    }
    return m;
}

}  // namespace sprune
