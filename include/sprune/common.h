// sprune: common types shared by every stage.
//
// One error style across the library: every failure a user can cause (bad
// file, bad parameter) throws sprune::error, whose what() is one line that
// names the file (and the line, where it has one): "plant.ply:14: ...".
// Nothing else is thrown on purpose; the command line turns an error into
// "sprune: error: <what>" on standard error and a non-zero exit.
#pragma once

#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>

namespace sprune {

struct error : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// An integer that is the whole of text (no sign for unsigned T, no spaces,
// nothing after it): false, value unspecified, otherwise.
template <class T>
bool parse_whole(std::string_view text, T& value) {
    if (text.empty()) return false;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    return ec == std::errc{} && end == text.data() + text.size();
}

// A number as error messages give it: printf's %g ("0.25", "1e+30", "nan").
inline std::string short_number(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

// An enum's names. Each enum has one table of {value, name} pairs, beside
// it in its header, in the order messages list them (contrast_mode_names,
// fade_mode_names, ...); name_of and parse_name are its only readers, so a
// name is spelt once and every parser words its error alike.
template <class Enum>
struct enum_name {
    Enum value;
    const char* name;
};

// The names of a table, in order, as a message lists them: "a, b or c".
template <class Enum, size_t N>
std::string name_list(const enum_name<Enum> (&table)[N]) {
    std::string list;
    for (size_t i = 0; i < N; ++i) list += (i == 0 ? "" : i + 1 == N ? " or " : ", ") + std::string(table[i].name);
    return list;
}

// The name of value; "?" for a value the table lacks (a cast from a damaged number).
template <class Enum, size_t N>
constexpr const char* name_of(const enum_name<Enum> (&table)[N], Enum value) {
    for (const enum_name<Enum>& entry : table)
        if (entry.value == value) return entry.name;
    return "?";
}

// The value named text, exactly (case and all). Throws error naming what
// and the allowed names: "contrast must be off, albedo or shaded (got 'x')".
template <class Enum, size_t N>
Enum parse_name(const enum_name<Enum> (&table)[N], const std::string& text, const std::string& what) {
    for (const enum_name<Enum>& entry : table)
        if (text == entry.name) return entry.value;
    throw error(what + " must be " + name_list(table) + " (got '" + text + "')");
}

struct vec3f {
    float x = 0, y = 0, z = 0;
};

inline vec3f operator+(vec3f a, vec3f b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline vec3f operator-(vec3f a, vec3f b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline vec3f operator*(vec3f a, float s) { return {a.x * s, a.y * s, a.z * s}; }
inline vec3f mul(vec3f a, vec3f b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }  // per component
inline float dot(vec3f a, vec3f b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline vec3f cross(vec3f a, vec3f b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
// Without overflow or underflow in the squares: where their float sum is not
// a normal number (a coordinate past about 1e19, or all below 1e-19) it is
// summed again in double, so |(1e24, 1e24, 0)| is 1.41e24, not infinity.
inline float length(vec3f a) {
    const float squared = dot(a, a);
    if (std::isnormal(squared)) return std::sqrt(squared);
    const double x = a.x, y = a.y, z = a.z;
    return static_cast<float>(std::sqrt(x * x + y * y + z * z));
}
inline bool is_finite(vec3f a) {
    return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z);
}
inline float component(vec3f a, int axis) { return axis == 0 ? a.x : axis == 1 ? a.y : a.z; }
// a scaled to unit length (a itself when it is zero). Below a length of
// about 3e-39, 1 / length overflows a float: the division is then in double.
inline vec3f normalize(vec3f a) {
    const float len = length(a);
    if (!(len > 0)) return a;
    const float inverse = 1 / len;
    if (std::isfinite(inverse)) return a * inverse;
    const double l = len;
    return {static_cast<float>(a.x / l), static_cast<float>(a.y / l), static_cast<float>(a.z / l)};
}

// Axis-aligned bounds; empty() until a point is added.
struct bounds3f {
    vec3f lo{INFINITY, INFINITY, INFINITY};
    vec3f hi{-INFINITY, -INFINITY, -INFINITY};
    bool empty() const { return lo.x > hi.x; }
    void add(vec3f p) {
        lo = {std::fmin(lo.x, p.x), std::fmin(lo.y, p.y), std::fmin(lo.z, p.z)};
        hi = {std::fmax(hi.x, p.x), std::fmax(hi.y, p.y), std::fmax(hi.z, p.z)};
    }
    vec3f extent() const { return empty() ? vec3f{} : hi - lo; }
    vec3f center() const { return (lo + hi) * 0.5f; }
    // Corner k of the eight, k in [0, 8): bit 0 picks hi.x, bit 1 hi.y, bit 2 hi.z.
    vec3f corner(int k) const { return {k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z}; }
};

// Rec. 709 luminance of a linear RGB colour.
inline float luminance(vec3f c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }

// sRGB transfer functions, per channel, in [0, 1]. Colours inside sprune are
// linear; 8-bit colours in mesh files are sRGB-encoded, as tools write them.
float srgb_to_linear(float encoded);
float linear_to_srgb(float linear);
// Linear [0,1] to an 8-bit sRGB code, clamped; and back through a table.
uint8_t linear_to_srgb8(float linear);
float srgb8_to_linear(uint8_t code);

}  // namespace sprune
