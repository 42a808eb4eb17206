// sRGB transfer functions (IEC 61966-2-1).
#include <algorithm>
#include <array>

#include "sprune/common.h"

namespace sprune {

float srgb_to_linear(float encoded) {
    return encoded <= 0.04045f ? encoded / 12.92f
                               : std::pow((encoded + 0.055f) / 1.055f, 2.4f);
}

float linear_to_srgb(float linear) {
    return linear <= 0.0031308f ? linear * 12.92f
                                : 1.055f * std::pow(linear, 1.0f / 2.4f) - 0.055f;
}

uint8_t linear_to_srgb8(float linear) {
    if (!(linear > 0)) return 0;  // also catches NaN
    if (linear >= 1) return 255;
    return static_cast<uint8_t>(std::lround(linear_to_srgb(linear) * 255.0f));
}

float srgb8_to_linear(uint8_t code) {
    static const std::array<float, 256> table = [] {
        std::array<float, 256> t{};
        for (int i = 0; i < 256; ++i) t[i] = srgb_to_linear(i / 255.0f);
        return t;
    }();
    return table[code];
}

}  // namespace sprune
