// Strands as elements: their checks, their measures (strands.h).
#include "sprune/strands.h"

#include <cmath>
#include <string>
#include <tuple>

namespace sprune {

namespace {

// Steps per B-spline span for its length and area: the curve's length
// converges as 1/steps^2; at 8 a quarter circle's span is within 0.1%.
constexpr int bspline_steps = 8;

std::string points(uint32_t n) { return std::to_string(n) + (n == 1 ? " point" : " points"); }

}  // namespace

strand_measure measure_strand(element_kind kind, const vertex* p, const float* w, uint32_t count) {
    strand_measure m;
    double centroid[3] = {0, 0, 0}, colour[3] = {0, 0, 0};
    // One piece of the curve from a to b, widths wa and wb, colours ca and cb:
    // its length weighs its midpoint and mean colour; its area is the
    // trapezoid of the widths.
    auto piece = [&](vec3f a, vec3f b, float wa, float wb, vec3f ca, vec3f cb) {
        const double len = length(b - a);
        m.length += len;
        m.area += len * 0.5 * (double(wa) + wb);
        centroid[0] += len * 0.5 * (double(a.x) + b.x);
        centroid[1] += len * 0.5 * (double(a.y) + b.y);
        centroid[2] += len * 0.5 * (double(a.z) + b.z);
        colour[0] += len * 0.5 * (double(ca.x) + cb.x);
        colour[1] += len * 0.5 * (double(ca.y) + cb.y);
        colour[2] += len * 0.5 * (double(ca.z) + cb.z);
    };
    if (kind == element_kind::bspline) {
        for (uint32_t s = 0; s + 3 < count; ++s) {
            auto at = [&](float t) {
                return std::tuple{bspline_point(p[s].position, p[s + 1].position, p[s + 2].position, p[s + 3].position, t),
                                  bspline_point(w[s], w[s + 1], w[s + 2], w[s + 3], t),
                                  bspline_point(p[s].color, p[s + 1].color, p[s + 2].color, p[s + 3].color, t)};
            };
            auto [a, wa, ca] = at(0);
            for (int k = 1; k <= bspline_steps; ++k) {
                auto [b, wb, cb] = at(float(k) / bspline_steps);
                piece(a, b, wa, wb, ca, cb);
                a = b, wa = wb, ca = cb;
            }
        }
    } else {
        for (uint32_t i = 0; i + 1 < count; ++i)
            piece(p[i].position, p[i + 1].position, w[i], w[i + 1], p[i].color, p[i + 1].color);
    }
    if (m.length > 0) {
        m.pivot = {float(centroid[0] / m.length), float(centroid[1] / m.length), float(centroid[2] / m.length)};
        m.color = {float(colour[0] / m.length), float(colour[1] / m.length), float(colour[2] / m.length)};
    } else if (count > 0) {
        double sum[6] = {};
        for (uint32_t i = 0; i < count; ++i) {
            sum[0] += p[i].position.x, sum[1] += p[i].position.y, sum[2] += p[i].position.z;
            sum[3] += p[i].color.x, sum[4] += p[i].color.y, sum[5] += p[i].color.z;
        }
        m.pivot = {float(sum[0] / count), float(sum[1] / count), float(sum[2] / count)};
        m.color = {float(sum[3] / count), float(sum[4] / count), float(sum[5] / count)};
    }
    return m;
}

element_set make_strands(const strand_input& input, const std::string& type) {
    const size_t n = input.positions.size();
    if (input.sizes.empty()) throw error("no strands");
    if (!input.colors.empty() && input.colors.size() != n)
        throw error(std::to_string(input.colors.size()) + " strand colours for " + std::to_string(n) + " points");
    if (!input.widths.empty() && input.widths.size() != n)
        throw error(std::to_string(input.widths.size()) + " strand widths for " + std::to_string(n) + " points");
    if (n > 0xffffffffu) throw error("too many strand points for 32-bit indices");
    const uint32_t lo = strand_min_points(input.kind), hi = strand_max_points;
    element_set set;
    element_type strand_type;
    strand_type.name = type;
    strand_type.mode = scale_mode::width;
    set.types.push_back(strand_type);
    set.elements.reserve(input.sizes.size());
    set.vertices.reserve(n);
    set.widths.reserve(n);
    size_t next = 0;
    for (size_t s = 0; s < input.sizes.size(); ++s) {
        const uint32_t count = input.sizes[s];
        const std::string name = "strand " + std::to_string(s);
        if (count < lo || count > hi)
            throw error(name + " has " + points(count) + " (a " + to_string(input.kind) + " strand needs " +
                        std::to_string(lo) + " to " + std::to_string(hi) + ")");
        if (next + count > n) throw error(name + " runs past the " + points(uint32_t(n)) + " given");
        element_record e{};
        e.first_vertex = uint32_t(next);
        e.first_face = 0;
        e.vertex_count = count;
        e.kind = input.kind;
        for (uint32_t i = 0; i < count; ++i, ++next) {
            const float w = input.widths.empty() ? input.width : input.widths[next];
            if (!(std::isfinite(w) && w > 0))
                throw error(name + " has a width of " + short_number(w) + " at point " + std::to_string(i) +
                            " (widths must be finite and > 0)");
            if (!is_finite(input.positions[next]))
                throw error(name + " has a non-finite coordinate at point " + std::to_string(i));
            const vec3f colour = input.colors.empty() ? vec3f{0.5f, 0.5f, 0.5f} : input.colors[next];
            set.vertices.push_back({input.positions[next], colour});
            set.widths.push_back(w);
        }
        set.elements.push_back(e);
    }
    if (next != n) throw error("strand sizes add up to " + std::to_string(next) + " of " + points(uint32_t(n)));
    update_element_stats(set);
    return set;
}

}  // namespace sprune
