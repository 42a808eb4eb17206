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

mesh generate_field(const field_params& params) {
    if (params.blades == 0) throw error("a field needs at least one blade");
    if (params.blades > 200'000'000) throw error("at most 200,000,000 blades in one field");
    check_size(params.width, "width");
    check_size(params.length, "length");
    check_size(params.blade_height, "blade height");
    check_size(params.blade_width, "blade width");
    splitmix64 bits{params.seed * 0x2545f4914f6cdd1dull + 777};
    auto range = [&](float a, float b) { return a + (b - a) * bits.next_float(); };
    float half_width = float(params.width / 2), length = float(params.length);
    float height = float(params.blade_height), base_width = float(params.blade_width);

    mesh m;
    size_t n = params.blades;
    m.positions.reserve(5 * n);
    m.colors.reserve(5 * n);
    m.face_sizes.reserve(2 * n);
    m.face_indices.reserve(7 * n);
    for (size_t i = 0; i < n; ++i) {
        vec3f root{range(-half_width, half_width), range(0, length), 0};
        float facing = range(0, 2 * std::numbers::pi_v<float>);
        vec3f across{std::cos(facing), std::sin(facing), 0};  // the blade's width direction
        vec3f bend{-across.y, across.x, 0};                   // out of its plane
        float h = height * range(0.7f, 1.3f), w = base_width * range(0.8f, 1.2f);
        // The tip leans out by up to 40% of the height; the middle, on a
        // parabola, by a third of that, so the blade curves rather than tilts.
        float lean = h * range(-0.4f, 0.4f);
        vec3f middle = root + vec3f{0, 0, 0.55f * h} + bend * (0.3f * lean);
        vec3f tip = root + vec3f{0, 0, h * (1 - 0.2f * std::fabs(lean) / h)} + bend * lean;
        uint32_t first = uint32_t(m.positions.size());
        m.positions.push_back(root - across * (0.5f * w));
        m.positions.push_back(root + across * (0.5f * w));
        m.positions.push_back(middle + across * (0.4f * w));
        m.positions.push_back(middle - across * (0.4f * w));
        m.positions.push_back(tip);
        m.face_sizes.push_back(4);
        for (uint32_t v : {0u, 1u, 2u, 3u}) m.face_indices.push_back(first + v);
        m.face_sizes.push_back(3);
        for (uint32_t v : {3u, 2u, 4u}) m.face_indices.push_back(first + v);
        // Greens from bluish to yellowish, a few dry blades: the colour
        // variance contrast correction works on. Darker at the root (shade).
        float hue = bits.next_float(), value = range(0.6f, 1.0f);
        vec3f green = hue < 0.04f ? vec3f{0.55f, 0.50f, 0.25f}
                                  : vec3f{0.15f + 0.3f * hue, 0.40f + 0.2f * hue, 0.08f + 0.06f * (1 - hue)};
        for (float shade : {0.55f, 0.55f, 0.85f, 0.85f, 1.1f}) {
            vec3f srgb = green * (value * shade);
            m.colors.push_back({srgb_to_linear(std::min(srgb.x, 1.0f)), srgb_to_linear(std::min(srgb.y, 1.0f)),
                                srgb_to_linear(std::min(srgb.z, 1.0f))});
        }
    }
    return m;
}

}  // namespace sprune
