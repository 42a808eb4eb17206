// The pruning math: FORMULAS.md sections 2 to 5, equation numbers from the paper.
#include "sprune/prune.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#if defined(__SSE2__)
#include <emmintrin.h>
#include <xmmintrin.h>
#endif

namespace sprune {

void validate(const prune_params& p) {
    if (!(p.h > 1) || !std::isfinite(p.h))
        throw error("h must be a finite number greater than 1 (got " + short_number(p.h) + ")");
    if (!(p.transition >= 0 && p.transition <= 0.5))
        throw error("transition must be in [0, 0.5] (got " + short_number(p.transition) + ")");
    if (!(p.kmax >= 1) || !std::isfinite(p.kmax))
        throw error("kmax must be a finite number >= 1 (got " + short_number(p.kmax) + ")");
    if (!(p.k1 >= 0) || !std::isfinite(p.k1))
        throw error("k1 must be a finite number > 0, or 0 to estimate it (got " + short_number(p.k1) + ")");
    const export_light& l = p.light;
    if (!is_finite(l.sun_dir)) throw error("the sun direction must be finite");
    auto colour = [](vec3f c) { return is_finite(c) && c.x >= 0 && c.y >= 0 && c.z >= 0; };
    if (!colour(l.sun_color)) throw error("the sun colour must be finite and >= 0");
    if (!colour(l.sky)) throw error("the sky colour must be finite and >= 0");
    if (length(l.sun_dir) > 0 && !l.bake) throw error("a sun direction to bake for conflicts with no bake");
    if (length(l.sun_dir) > 0 && !p.use_table)
        throw error("a sun direction to bake for needs the file's calibration table (it conflicts with no table)");
}

// Equation 1: u = z^(-log_h 2), with log_h 2 = ln 2 / ln h; u(h) = 1/2.
double unpruned_fraction(double z, double h) {
    if (z <= 1) return 1;
    return std::pow(z, -std::numbers::ln2 / std::log(h));
}

double pruning_distance(double u, double h) { return u >= 1 ? 1 : std::pow(u, -std::log(h) / std::numbers::ln2); }

// FORMULAS.md 5, with the Appendix's typos fixed and abrupt pruning (trans = 0)
// given its own case: s = 1/u below u, 0 above.
transition_region make_transition(double u, double trans) {
    transition_region r;
    r.u = u;
    if (u >= 1) return r;  // nothing pruned: s = 1 everywhere
    if (trans <= 0) {
        r.t = 0;
        r.s_max = 1 / u;
        r.s_min = 0;
        return r;
    }
    r.t = (u - trans < 0) ? u : (u + trans > 1) ? 1 - u : trans;
    if (u + trans < 1) {
        r.s_max = 1 / u;
        r.s_min = 0;
    } else {
        r.s_max = 1 / (1 - r.t * r.t / trans);
        r.s_min = r.s_max * (1 - r.t / trans);
    }
    return r;
}

double area_scale(const transition_region& r, double x) {
    if (r.u >= 1) return 1;
    if (r.t <= 0) return x < r.u ? r.s_max : 0;
    double lerp = (x < r.u - r.t) ? 1 : (x < r.u + r.t) ? (r.u + r.t - x) / (2 * r.t) : 0;
    return r.s_min + (r.s_max - r.s_min) * lerp;
}

uint64_t kept_count(const transition_region& r, uint64_t n) {
    if (r.u >= 1) return n;
    // Rounded up so the count covers the whole transition region; a relative
    // slack of 1e-12 absorbs rounding: (0.3 + 0.1) * 10 is 4.000000000000001
    // in doubles, and must read 4 elements, not 5.
    double want = (r.u + r.t) * static_cast<double>(n);
    double kept = std::ceil(want * (1 - 1e-12));
    return std::min<uint64_t>(n, static_cast<uint64_t>(std::max(0.0, kept)));
}

bool prunes_every_element(const transition_region& r, uint64_t n) {
    return n > 0 && !(area_scale(r, 0.5 / static_cast<double>(n)) > 0);
}

// Equation 17; at u = 1 it is exactly 1.
double contrast_alpha(double u, double z, double k1, double kmax) {
    if (u >= 1) return 1;
    double k = k1 * z * z;  // k = k1 z^2
    double unpruned = std::min(k, kmax);
    if (!(unpruned > 0)) return 1;
    return std::sqrt(std::min(u * k, kmax) / unpruned);
}

double z_from_distance(double distance, double fov_deg, int height_px, double element_size) {
    double pixel_angle = 2 * std::tan(fov_deg * std::numbers::pi / 360) / height_px;
    return distance * pixel_angle / element_size;
}

double blur_footprint(double coc_px, double motion_px) {
    const double across = 1 + 0.75 * coc_px * coc_px;  // the axis across the motion
    const double along = across + motion_px * motion_px;
    return std::pow(along * across, 0.25);
}

double blurred_contrast_alpha(double alpha, double footprint_px) {
    if (!(footprint_px > 1)) return alpha;
    return std::sqrt(1 - (1 - alpha * alpha) / (footprint_px * footprint_px));
}

double estimate_k1(uint64_t n, const bounds3f& bounds, double element_size) {
    vec3f e = bounds.extent();
    double surface = 2.0 * (double(e.x) * e.y + double(e.y) * e.z + double(e.z) * e.x);
    double covered_pixels = (surface / 4) / (element_size * element_size);
    if (!(covered_pixels > 0)) return 1;
    return std::max(1e-6, double(n) / covered_pixels);
}

double total_area(std::span<const element_type> types) {
    double total = 0;
    for (const auto& t : types) total += t.total_area;
    return total;
}

double element_size(std::span<const element_type> types, uint64_t n, double length_scale) {
    const double total = total_area(types);
    return n > 0 && total > 0 ? std::sqrt(total / double(n)) * length_scale : 1;
}

prune_plan make_plan(std::span<const element_type> types, uint64_t n, const bounds3f& bounds,
                     const view_spec& view, const prune_params& params) {
    validate(params);
    int asked = (view.u != 0) + (view.z != 0) + (view.distance != 0);
    if (asked != 1) throw error("give exactly one of u, z and distance");
    if (view.u != 0 && !(view.u > 0 && view.u <= 1))
        throw error("u must be in (0, 1] (got " + short_number(view.u) + ")");
    if (view.z != 0 && !(view.z > 0 && std::isfinite(view.z)))
        throw error("z must be a finite number > 0 (got " + short_number(view.z) + ")");
    if (view.distance != 0 && !(view.distance > 0 && std::isfinite(view.distance)))
        throw error("distance must be a finite number > 0 (got " + short_number(view.distance) + ")");
    if (view.distance != 0 && !(view.fov_deg > 0 && view.fov_deg < 180))
        throw error("fov must be in (0, 180) degrees (got " + short_number(view.fov_deg) + ")");
    if (view.distance != 0 && view.height_px < 1)
        throw error("height must be at least 1 pixel");

    prune_plan plan;
    plan.total = n;
    double size = element_size(types, n);
    plan.k1 = params.k1 > 0 ? params.k1 : estimate_k1(n, bounds, size);
    double u;
    if (view.u != 0) {
        u = view.u;
        plan.z = pruning_distance(u, params.h);
    } else {
        plan.z = view.z != 0 ? view.z
                             : z_from_distance(view.distance, view.fov_deg, view.height_px, size);
        u = unpruned_fraction(plan.z, params.h);
    }
    plan.k = plan.k1 * plan.z * plan.z;
    plan.region = make_transition(u, params.transition);
    plan.kept = kept_count(plan.region, n);
    plan.area = params.area;
    plan.alpha = params.contrast ? contrast_alpha(u, plan.z, plan.k1, params.kmax) : 1;
    plan.type_means.reserve(types.size());
    for (const auto& t : types) plan.type_means.push_back(t.mean_color);
    plan.type_factor.assign(types.size(), 1.0);
    return plan;
}

double element_scale(const prune_plan& plan, uint64_t i, uint16_t type) {
    if (plan.region.u >= 1) return 1;
    double x = (double(i) + 0.5) / double(plan.total);
    double s = area_scale(plan.region, x);
    // Without area correction the survivors keep their size; the transition
    // still fades them (s / s_max runs from 1 down to s_min / s_max).
    if (!plan.area) return s / plan.region.s_max;
    return s * (type < plan.type_factor.size() ? plan.type_factor[type] : 1.0);
}

const char* to_string(fade_mode mode) { return name_of(fade_mode_names, mode); }
fade_mode parse_fade_mode(const std::string& text) { return parse_name(fade_mode_names, text, "fade"); }

bool fades_by_opacity(const prune_plan& plan, fade_mode fade) {
    return fade == fade_mode::opacity && plan.region.u < 1 && plan.region.s_min < plan.region.s_max;
}

prune_plan faded_shape(const prune_plan& plan, fade_mode fade) {
    prune_plan shape = plan;
    if (fades_by_opacity(plan, fade)) shape.region.s_min = shape.region.s_max;
    return shape;
}

double element_opacity(const prune_plan& plan, uint64_t i) {
    return area_scale(plan.region, (double(i) + 0.5) / double(plan.total)) / plan.region.s_max;
}

void apply_exact_area(prune_plan& plan, std::span<const element_type> types,
                      std::span<const element_record> kept_elements) {
    std::vector<double> kept_area(types.size(), 0.0);
    plan.type_factor.assign(types.size(), 1.0);
    uint64_t count = std::min<uint64_t>(plan.kept, kept_elements.size());
    for (uint64_t i = 0; i < count; ++i) {
        const auto& e = kept_elements[i];
        if (e.type < kept_area.size()) kept_area[e.type] += element_scale(plan, i, e.type) * e.area;
    }
    for (size_t t = 0; t < types.size(); ++t)
        if (kept_area[t] > 0) plan.type_factor[t] = types[t].total_area / kept_area[t];
}

namespace {
#if defined(__SSE2__)
// The per-vertex transform of prune_vertices for one four-vertex element, four
// vertices a lane: the same operations in the same order as the scalar loop,
// so the results are the same bits. in and out hold 4 interleaved vertices
// {x y z r g b}.
inline void transform_quad(const float* in, float* out, vec3f pivot, vec3f axis, float r, vec3f colour_scale,
                    vec3f offset) {
    __m128 v0 = _mm_loadu_ps(in), v1 = _mm_loadu_ps(in + 6), v2 = _mm_loadu_ps(in + 12),
           v3 = _mm_loadu_ps(in + 18);
    _MM_TRANSPOSE4_PS(v0, v1, v2, v3);  // x, y, z, red of the four vertices
    __m128 zero = _mm_setzero_ps();
    __m128 gb01 = _mm_loadh_pi(_mm_loadl_pi(zero, (const __m64*)(in + 4)), (const __m64*)(in + 10));
    __m128 gb23 = _mm_loadh_pi(_mm_loadl_pi(zero, (const __m64*)(in + 16)), (const __m64*)(in + 22));
    __m128 green = _mm_shuffle_ps(gb01, gb23, _MM_SHUFFLE(2, 0, 2, 0));
    __m128 blue = _mm_shuffle_ps(gb01, gb23, _MM_SHUFFLE(3, 1, 3, 1));

    __m128 px = _mm_set1_ps(pivot.x), py = _mm_set1_ps(pivot.y), pz = _mm_set1_ps(pivot.z);
    __m128 ax = _mm_set1_ps(axis.x), ay = _mm_set1_ps(axis.y), az = _mm_set1_ps(axis.z);
    __m128 vr = _mm_set1_ps(r);
    __m128 dx = _mm_sub_ps(v0, px), dy = _mm_sub_ps(v1, py), dz = _mm_sub_ps(v2, pz);
    __m128 d_dot_a = _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, ax), _mm_mul_ps(dy, ay)), _mm_mul_ps(dz, az));
    __m128 k = _mm_mul_ps(_mm_set1_ps(1 - r), d_dot_a);
    __m128 x = _mm_add_ps(_mm_add_ps(px, _mm_mul_ps(dx, vr)), _mm_mul_ps(ax, k));
    __m128 y = _mm_add_ps(_mm_add_ps(py, _mm_mul_ps(dy, vr)), _mm_mul_ps(ay, k));
    __m128 z = _mm_add_ps(_mm_add_ps(pz, _mm_mul_ps(dz, vr)), _mm_mul_ps(az, k));
    __m128 red = _mm_add_ps(_mm_mul_ps(v3, _mm_set1_ps(colour_scale.x)), _mm_set1_ps(offset.x));
    green = _mm_add_ps(_mm_mul_ps(green, _mm_set1_ps(colour_scale.y)), _mm_set1_ps(offset.y));
    blue = _mm_add_ps(_mm_mul_ps(blue, _mm_set1_ps(colour_scale.z)), _mm_set1_ps(offset.z));

    _MM_TRANSPOSE4_PS(x, y, z, red);  // back to x y z red per vertex
    __m128 gb_lo = _mm_unpacklo_ps(green, blue), gb_hi = _mm_unpackhi_ps(green, blue);  // g0 b0 g1 b1, g2 b2 g3 b3
    _mm_storeu_ps(out, x);
    _mm_storel_pi((__m64*)(out + 4), gb_lo);
    _mm_storeu_ps(out + 6, y);
    _mm_storeh_pi((__m64*)(out + 10), gb_lo);
    _mm_storeu_ps(out + 12, z);
    _mm_storel_pi((__m64*)(out + 16), gb_hi);
    _mm_storeu_ps(out + 18, red);
    _mm_storeh_pi((__m64*)(out + 22), gb_hi);
}
#endif

// s(x_i) as a function of the element index, with the divisions hoisted:
// x_i = (i + 0.5) / n, and s is flat, then linear in i, then flat.
struct scale_by_index {
    double s_min = 1, span = 0, a = 0, b = 0;  // s = s_min + span * clamp(a - b i, 0, 1)
    double step_end = 0;                       // t = 0: lerp = 1 for i + 0.5 < u n
    bool abrupt = false;

    scale_by_index(const prune_plan& plan) {
        const transition_region& r = plan.region;
        if (r.u >= 1) return;  // s = 1: s_min = 1, span = 0
        double n = double(plan.total), to_unpruned = plan.area ? 1 : 1 / r.s_max;
        s_min = r.s_min * to_unpruned;
        span = (r.s_max - r.s_min) * to_unpruned;
        if (r.t <= 0) {
            abrupt = true;
            step_end = r.u * n;
        } else {
            a = (r.u + r.t - 0.5 / n) / (2 * r.t);
            b = 1 / (n * 2 * r.t);
        }
    }
    double operator()(uint64_t i) const {
        double lerp = abrupt ? (double(i) + 0.5 < step_end ? 1.0 : 0.0)
                             : std::clamp(a - b * double(i), 0.0, 1.0);
        return s_min + span * lerp;
    }
};

// One element of prune_vertices: in and out point at its vertex_count
// vertices (and normals, where in_normals is not null); a colour c becomes
// colour_scale c + offset, per channel.
inline void transform_element(const element_record& e, float s, vec3f colour_scale, vec3f offset,
                              const vertex* in, vertex* out, const vec3f* in_normals,
                              vec3f* out_normals) {
    // Uniform (axis 0): every direction by r = sqrt(s). Width: the part of
    // d = p - pivot across the axis by r = s, the part along it kept:
    //   p' = pivot + r d + (1 - r) (d . axis) axis.
    // Either way the element's area scales by s.
    if (e.strand()) {  // its width scales (prune_widths); its points stay
        for (uint32_t v = 0; v < e.vertex_count; ++v)
            out[v] = {in[v].position, mul(in[v].color, colour_scale) + offset};
        if (in_normals && out_normals) std::copy(in_normals, in_normals + e.vertex_count, out_normals);
        return;
    }
    bool uniform = e.axis.x == 0 && e.axis.y == 0 && e.axis.z == 0;
    float r = uniform ? std::sqrt(s) : s;
    auto transform = [&](uint32_t v) {
        vec3f d = in[v].position - e.pivot;
        out[v].position = e.pivot + d * r + e.axis * ((1 - r) * dot(d, e.axis));
        out[v].color = mul(in[v].color, colour_scale) + offset;
    };
    if (e.vertex_count == 4) {  // quads: the common case
#if defined(__SSE2__)
        transform_quad(&in->position.x, &out->position.x, e.pivot, e.axis, r, colour_scale, offset);
#else
        for (uint32_t v = 0; v < 4; ++v) transform(v);
#endif
    } else {
        for (uint32_t v = 0; v < e.vertex_count; ++v) transform(v);
    }
    if (in_normals && out_normals) {
        // Normals transform by the inverse transpose: the part across the
        // axis by 1/s; renormalised. Uniform scaling keeps them.
        for (uint32_t v = 0; v < e.vertex_count; ++v) {
            vec3f n = in_normals[v];
            if (!uniform && s > 0) {
                vec3f along = e.axis * dot(n, e.axis);
                n = along + (n - along) * (1 / s);
                float len = length(n);
                if (len > 0) n = n * (1 / len);
            }
            out_normals[v] = n;
        }
    }
}
}  // namespace

void prune_vertices(const prune_plan& plan, std::span<const element_record> elements,
                    std::span<const vertex> in_vertices, std::span<const vec3f> in_normals,
                    std::span<vertex> out_vertices, std::span<vec3f> out_normals) {
    uint64_t count = std::min<uint64_t>(plan.kept, elements.size());
    bool normals = !in_normals.empty() && !out_normals.empty();
    if (plan.region.u >= 1 && plan.alpha == 1) {
        // Nothing pruned, nothing recoloured: the kept elements own a prefix of
        // the vertices, copied as they are (bit for bit).
        uint64_t verts = count ? elements[count - 1].first_vertex + elements[count - 1].vertex_count : 0;
        std::copy(in_vertices.begin(), in_vertices.begin() + verts, out_vertices.begin());
        if (normals) std::copy(in_normals.begin(), in_normals.begin() + verts, out_normals.begin());
        return;
    }
    scale_by_index scale_at(plan);
    // Equation 8, c' = c-bar + alpha (c - c-bar), as alpha c + (1 - alpha) c-bar,
    // then times the type's shading ratio r where the plan has one:
    // (r alpha) c + r (1 - alpha) c-bar (r = 1 changes no bit).
    float alpha = float(plan.alpha);
    std::vector<vec3f> color_offset(plan.type_means.size()), colour_scale(plan.type_means.size(), {alpha, alpha, alpha});
    for (size_t t = 0; t < color_offset.size(); ++t) {
        color_offset[t] = plan.type_means[t] * (1 - alpha);
        if (t < plan.type_shading.size()) {
            colour_scale[t] = plan.type_shading[t] * alpha;
            color_offset[t] = mul(plan.type_shading[t], color_offset[t]);
        }
    }
    std::vector<double> factor(plan.type_means.size(), 1.0);
    if (plan.area)
        for (size_t t = 0; t < factor.size() && t < plan.type_factor.size(); ++t) factor[t] = plan.type_factor[t];

    for (uint64_t i = 0; i < count; ++i) {
        const element_record& e = elements[i];
        size_t type = e.type < factor.size() ? e.type : 0;
        float s = float(scale_at(i) * (factor.empty() ? 1.0 : factor[type]));
        vec3f offset = color_offset.empty() ? vec3f{} : color_offset[type];
        vec3f scale = colour_scale.empty() ? vec3f{alpha, alpha, alpha} : colour_scale[type];
        transform_element(e, s, scale, offset, in_vertices.data() + e.first_vertex,
                          out_vertices.data() + e.first_vertex,
                          normals ? in_normals.data() + e.first_vertex : nullptr,
                          normals ? out_normals.data() + e.first_vertex : nullptr);
    }
}

void prune_widths(const prune_plan& plan, std::span<const element_record> elements,
                  std::span<const float> in_widths, std::span<float> out_widths) {
    const uint64_t count = std::min<uint64_t>(plan.kept, elements.size());
    const uint64_t widths = count ? uint64_t{elements[count - 1].first_vertex} + elements[count - 1].vertex_count : 0;
    if (in_widths.size() < widths || out_widths.size() < widths)
        throw error("prune_widths: fewer widths than the kept elements' vertices");
    if (plan.region.u >= 1) {
        std::copy(in_widths.begin(), in_widths.begin() + widths, out_widths.begin());
        return;
    }
    const scale_by_index scale_at(plan);
    for (uint64_t i = 0; i < count; ++i) {
        const element_record& e = elements[i];
        const double factor = plan.area && e.type < plan.type_factor.size() ? plan.type_factor[e.type] : 1.0;
        const float s = e.strand() ? float(scale_at(i) * factor) : 1.0f;
        for (uint32_t v = e.first_vertex; v < e.first_vertex + e.vertex_count; ++v) out_widths[v] = in_widths[v] * s;
    }
}

void prune_element(const element_record& e, float s, float alpha, vec3f color_offset,
                   const vertex* in, vertex* out, const vec3f* in_normals, vec3f* out_normals) {
    transform_element(e, s, {alpha, alpha, alpha}, color_offset, in, out, in_normals, out_normals);
}

}  // namespace sprune
