// The built-in grass field: a strip of bent blades on the ground plane.
#include "sprune/field.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "sprune/random.h"

namespace sprune {

namespace {
void check_size(double value, const char* what) {
    if (!(value > 0) || !std::isfinite(value)) throw error(std::string("field ") + what + " must be a positive number");
}
}  // namespace

namespace {

// One blade's draw: where it stands, which way it faces and leans, its size
// and its green. The same draws make the polygon blade and the strand.
struct blade {
    vec3f root, across, bend;  // across: the blade's width direction; bend: out of its plane
    float h, w, lean;
    vec3f green;               // sRGB, before the shade along the blade
    float value;
    // The middle leans out by a third of the tip's lean, so the blade
    // curves rather than tilts; the tip sinks as it leans.
    vec3f middle() const { return root + vec3f{0, 0, 0.55f * h} + bend * (0.3f * lean); }
    vec3f tip() const { return root + vec3f{0, 0, h * (1 - 0.2f * std::fabs(lean) / h)} + bend * lean; }
    vec3f color(float shade) const {
        const vec3f srgb = green * (value * shade);
        return {srgb_to_linear(std::min(srgb.x, 1.0f)), srgb_to_linear(std::min(srgb.y, 1.0f)),
                srgb_to_linear(std::min(srgb.z, 1.0f))};
    }
};

class blade_source {
public:
    explicit blade_source(const field_params& params) : params_(params), bits_{params.seed * 0x2545f4914f6cdd1dull + 777} {
        if (params.blades == 0) throw error("a field needs at least one blade");
        if (params.blades > 200'000'000) throw error("at most 200,000,000 blades in one field");
        check_size(params.width, "width");
        check_size(params.length, "length");
        check_size(params.blade_height, "blade height");
        check_size(params.blade_width, "blade width");
    }
    blade next() {
        const float half_width = float(params_.width / 2), length = float(params_.length);
        blade b;
        b.root = {range(-half_width, half_width), range(0, length), 0};
        const float facing = range(0, 2 * std::numbers::pi_v<float>);
        b.across = {std::cos(facing), std::sin(facing), 0};
        b.bend = {-b.across.y, b.across.x, 0};
        b.h = float(params_.blade_height) * range(0.7f, 1.3f);
        b.w = float(params_.blade_width) * range(0.8f, 1.2f);
        b.lean = b.h * range(-0.4f, 0.4f);  // the tip leans out by up to 40% of the height
        // Greens from bluish to yellowish, a few dry blades: the colour
        // variance contrast correction works on.
        const float hue = bits_.next_float();
        b.value = range(0.6f, 1.0f);
        b.green = hue < 0.04f ? vec3f{0.55f, 0.50f, 0.25f}
                              : vec3f{0.15f + 0.3f * hue, 0.40f + 0.2f * hue, 0.08f + 0.06f * (1 - hue)};
        return b;
    }

private:
    float range(float a, float b) { return a + (b - a) * bits_.next_float(); }
    const field_params& params_;
    splitmix64 bits_;
};

}  // namespace

mesh generate_field(const field_params& params) {
    blade_source source(params);
    mesh m;
    size_t n = params.blades;
    m.positions.reserve(5 * n);
    m.colors.reserve(5 * n);
    m.face_sizes.reserve(2 * n);
    m.face_indices.reserve(7 * n);
    for (size_t i = 0; i < n; ++i) {
        const blade b = source.next();
        const vec3f middle = b.middle(), tip = b.tip();
        uint32_t first = uint32_t(m.positions.size());
        m.positions.push_back(b.root - b.across * (0.5f * b.w));
        m.positions.push_back(b.root + b.across * (0.5f * b.w));
        m.positions.push_back(middle + b.across * (0.4f * b.w));
        m.positions.push_back(middle - b.across * (0.4f * b.w));
        m.positions.push_back(tip);
        m.face_sizes.push_back(4);
        for (uint32_t v : {0u, 1u, 2u, 3u}) m.face_indices.push_back(first + v);
        m.face_sizes.push_back(3);
        for (uint32_t v : {3u, 2u, 4u}) m.face_indices.push_back(first + v);
        for (float shade : {0.55f, 0.55f, 0.85f, 0.85f, 1.1f}) m.colors.push_back(b.color(shade));  // darker at the root
    }
    return m;
}

strand_input generate_field_strands(const field_params& params) {
    blade_source source(params);
    // The polygon blade's spine, root, middle and tip, with its widths
    // there (the tip's a twentieth of the root's, not 0): the same area.
    constexpr uint32_t points = 3;
    constexpr float width[points] = {1, 0.8f, 0.05f}, shade[points] = {0.55f, 0.85f, 1.1f};
    strand_input in;
    in.kind = element_kind::linear;
    const size_t n = params.blades;
    in.positions.reserve(points * n);
    in.colors.reserve(points * n);
    in.widths.reserve(points * n);
    in.sizes.assign(n, points);
    for (size_t i = 0; i < n; ++i) {
        const blade b = source.next();
        for (const vec3f& p : {b.root, b.middle(), b.tip()}) in.positions.push_back(p);
        for (uint32_t k = 0; k < points; ++k) {
            in.colors.push_back(b.color(shade[k]));
            in.widths.push_back(b.w * width[k]);
        }
    }
    return in;
}

}  // namespace sprune
