// A scene as data (sprune/scene.h): its modes' names, the rules for its
// values, and the camera along its keys.
#include "sprune/scene.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <numbers>
#include <string>

#include "sprune/transform.h"

namespace sprune {

const char* to_string(contrast_mode mode) { return name_of(contrast_mode_names, mode); }
contrast_mode parse_contrast_mode(const std::string& text) { return parse_name(contrast_mode_names, text, "contrast"); }
const char* to_string(compact_mode mode) { return name_of(compact_mode_names, mode); }
compact_mode parse_compact_mode(const std::string& text) { return parse_name(compact_mode_names, text, "compact"); }
compact_mode parse_packing_mode(const std::string& text) { return parse_name(compact_mode_names, text, "packing"); }
const char* to_string(instancing_mode mode) { return name_of(instancing_mode_names, mode); }
instancing_mode parse_instancing_mode(const std::string& text) {
    return parse_name(instancing_mode_names, text, "instancing");
}
const char* to_string(strand_shape shape) { return name_of(strand_shape_names, shape); }
strand_shape parse_strand_shape(const std::string& text) { return parse_name(strand_shape_names, text, "strand shape"); }

std::string spp_problem(int spp) {
    return spp >= 1 && spp <= 64 ? "" : "must be in [1, 64] (got " + std::to_string(spp) + ")";
}

std::string image_side_problem(int pixels) {
    return pixels >= 1 && pixels <= 1 << 16 ? "" : "must be in [1, 65536] (got " + std::to_string(pixels) + ")";
}

std::string fov_problem(double degrees) {
    return degrees > 0 && degrees < 180 ? "" : "must be in (0, 180) degrees (got " + short_number(degrees) + ")";
}

std::string camera_problem(const camera& c) {
    if (!is_finite(c.position) || !is_finite(c.look_at) || !is_finite(c.up))
        return "position, look_at and up must be finite";
    vec3f forward = c.look_at - c.position;
    if (!(length(forward) > 0)) return "look_at must differ from its position";
    if (!(length(cross(normalize(forward), normalize(c.up))) > 1e-6f))
        return "up must not be parallel to the view direction";
    return "";
}

std::string lens_problem(const camera& c) {
    if (!(c.lens_radius >= 0 && std::isfinite(c.lens_radius)))
        return "lens radius must be a finite number >= 0 (got " + short_number(c.lens_radius) + ")";
    if (!(c.focus_distance >= 0 && std::isfinite(c.focus_distance)))
        return "focus distance must be a finite number > 0, or 0 for the distance to look_at (got " +
               short_number(c.focus_distance) + ")";
    return "";
}

double lens_radius_from_f_number(double focal_length, double f_number) {
    if (!(focal_length > 0 && std::isfinite(focal_length)))
        throw error("focal length must be a finite number > 0 (got " + short_number(focal_length) + ")");
    if (!(f_number > 0 && std::isfinite(f_number)))
        throw error("f-number must be a finite number > 0 (got " + short_number(f_number) + ")");
    return focal_length / (2 * f_number);
}

double lens_coc_pixels(const camera& c, double depth) {
    if (!(c.lens_radius > 0) || !(depth > 0)) return 0;
    // A pixel's angular size in tangent units: the film spans 2 tan(fov / 2)
    // over its height.
    const double pixel = 2 * std::tan(c.fov_deg * std::numbers::pi / 360) / c.height;
    return 2 * c.lens_radius * std::fabs(1 / depth - 1 / c.focus()) / pixel;
}

std::array<float, 12> transform_at(std::span<const transform_key> keys, double frame,
                                   const std::array<float, 12>& fallback) {
    if (keys.empty()) return fallback;
    if (!(frame > keys.front().frame)) return keys.front().transform;
    if (!(frame < keys.back().frame)) return keys.back().transform;
    auto after = std::upper_bound(keys.begin(), keys.end(), frame,
                                  [](double f, const transform_key& k) { return f < k.frame; });
    const transform_key& a = *(after - 1);
    const transform_key& b = *after;
    const double w = (frame - a.frame) / (b.frame - a.frame);
    std::array<float, 12> m;
    for (size_t i = 0; i < m.size(); ++i)
        m[i] = float(double(a.transform[i]) + w * (double(b.transform[i]) - double(a.transform[i])));
    return m;
}

std::string transform_problem(const std::array<float, 12>& m) {
    for (float v : m)
        if (!std::isfinite(v)) return "must be finite";
    return affine{m}.scale() > 0 ? "" : "must be invertible";
}

std::string u_levels_problem(int levels) {
    return levels >= 1 && levels <= 64 ? "" : "must be in [1, 64] (got " + std::to_string(levels) + ")";
}

std::string prepass_divisor_problem(int divisor) {
    return divisor >= 1 ? "" : "must be at least 1 (got " + std::to_string(divisor) + ")";
}

uint64_t parse_byte_size(const std::string& text) {
    auto bad = [&]() {
        return error("memory size must be a number of bytes, optionally with K, M, G or T (got '" + text + "')");
    };
    size_t used = 0;
    double value = 0;
    try {
        value = std::stod(text, &used);
    } catch (const std::exception&) {
        throw bad();
    }
    std::string unit = text.substr(used);
    unit.erase(0, unit.find_first_not_of(' '));
    for (char& c : unit) c = char(std::toupper(static_cast<unsigned char>(c)));
    double scale = 1;
    if (!unit.empty() && unit != "B") {
        const std::string prefixes = "KMGT";
        size_t power = prefixes.find(unit[0]);
        std::string rest = unit.substr(1);
        if (power == std::string::npos || !(rest.empty() || rest == "B" || rest == "IB")) throw bad();
        scale = std::pow(1024.0, double(power + 1));
    }
    double bytes = value * scale;
    if (!(bytes >= 0 && bytes < 9e18) || text.find_first_of("0123456789") == std::string::npos ||
        std::isspace(static_cast<unsigned char>(text[0])))
        throw bad();
    return uint64_t(std::llround(bytes));
}

camera camera_at(const camera_path& path, double frame) {
    if (!std::isfinite(frame)) throw error("camera_at: the frame must be a finite number (got " + short_number(frame) + ")");
    const std::vector<camera_key>& keys = path.keys;
    for (size_t i = 0; i < keys.size(); ++i) {
        if (!std::isfinite(keys[i].frame))
            throw error("camera path: key " + std::to_string(i) + "'s frame is not a finite number");
        if (i > 0 && !(keys[i].frame > keys[i - 1].frame))
            throw error("camera path: key frames must increase strictly (key " + std::to_string(i) + " at frame " +
                        short_number(keys[i].frame) + " follows frame " + short_number(keys[i - 1].frame) + ")");
    }
    camera c = path.base;
    if (keys.empty()) return c;
    auto set = [&c](const camera_key& k) {
        c.position = k.position;
        c.look_at = k.look_at;
        c.fov_deg = k.fov_deg;
        return c;
    };
    if (frame <= keys.front().frame) return set(keys.front());
    if (frame >= keys.back().frame) return set(keys.back());
    // The first key after frame; the one before it is at or before frame.
    auto after = std::upper_bound(keys.begin(), keys.end(), frame,
                                  [](double f, const camera_key& k) { return f < k.frame; });
    const camera_key& a = *(after - 1);
    const camera_key& b = *after;
    if (frame == a.frame) return set(a);
    double w = (frame - a.frame) / (b.frame - a.frame);
    auto mix = [w](float x, float y) { return float(double(x) + w * (double(y) - double(x))); };
    auto mix3 = [&mix](vec3f x, vec3f y) { return vec3f{mix(x.x, y.x), mix(x.y, y.y), mix(x.z, y.z)}; };
    c.position = mix3(a.position, b.position);
    c.look_at = mix3(a.look_at, b.look_at);
    c.fov_deg = a.fov_deg + w * (b.fov_deg - a.fov_deg);
    return c;
}

}  // namespace sprune
