// The pruning math against FORMULAS.md: properties over whole ranges of u and t.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "sprune/prune.h"

using namespace sprune;

namespace {

// Exact integral of s over [0, 1]: s is linear between its breakpoints, so the
// midpoint rule on each piece is exact.
double integral_of_s(const transition_region& r) {
    std::vector<double> cuts = {0, 1, r.u, r.u - r.t, r.u + r.t};
    for (double& c : cuts) c = std::clamp(c, 0.0, 1.0);
    std::sort(cuts.begin(), cuts.end());
    double sum = 0;
    for (size_t i = 0; i + 1 < cuts.size(); ++i)
        if (cuts[i + 1] > cuts[i])
            sum += (cuts[i + 1] - cuts[i]) * area_scale(r, 0.5 * (cuts[i] + cuts[i + 1]));
    return sum;
}

std::vector<double> u_grid() {
    std::vector<double> us;
    for (double u = 0.001; u < 1; u *= 1.07) us.push_back(u);
    for (double u : {0.05, 0.1, 0.3, 0.4, 0.5, 0.6, 0.9, 0.95, 0.999, 1.0}) us.push_back(u);
    return us;
}
std::vector<double> t_grid() { return {0, 0.001, 0.01, 0.05, 0.1, 0.2, 0.3, 0.45, 0.5}; }

// A small object: n single-quad elements on a grid near the origin (so float
// positions keep ~1e-7 relative precision), two types, varied
// colours, areas and orientations (widths along x, axis along y).
struct test_object {
    std::vector<element_type> types;
    std::vector<element_record> elements;
    std::vector<vertex> vertices;
};

test_object make_object(size_t n) {
    test_object o;
    o.types.resize(2);
    o.types[0].name = "leaf";
    o.types[1].name = "grass";
    for (size_t i = 0; i < n; ++i) {
        float w = 0.1f + 0.05f * float(i % 7), len = 0.5f + 0.1f * float(i % 5);
        float x0 = float(i % 10) * 2, z0 = float(i / 10) * 0.5f;
        element_record e{};
        e.first_vertex = uint32_t(o.vertices.size());
        e.vertex_count = 4;
        e.first_face = uint32_t(i);
        e.face_count = 1;
        e.type = uint16_t(i % 3 == 0 ? 1 : 0);
        e.pivot = {x0 + w / 2, len / 2, z0};
        e.axis = (i % 4 == 0) ? vec3f{0, 0, 0} : vec3f{0, 1, 0};  // some uniform, some width
        e.area = w * len;
        float g = 0.2f + 0.6f * float((i * 37) % 11) / 10.0f;
        vec3f c{g * 0.5f, g, 0.1f + 0.02f * float(i % 3)};
        o.vertices.push_back({{x0, 0, z0}, c});
        o.vertices.push_back({{x0 + w, 0, z0}, c * 0.9f});
        o.vertices.push_back({{x0 + w, len, z0}, c});
        o.vertices.push_back({{x0, len, z0}, c * 1.1f});
        o.elements.push_back(e);
        element_type& t = o.types[e.type];
        t.count++;
        t.total_area += e.area;
        t.mean_color = t.mean_color + c * e.area;  // the four corners average to c
    }
    for (auto& t : o.types) {
        t.mean_color = t.mean_color * float(1.0 / t.total_area);
        t.mean_area = t.total_area / double(t.count);
    }
    return o;
}

double quad_area(const vertex* v) {  // a planar quad, as two triangles
    auto tri = [](vec3f a, vec3f b, vec3f c) { return 0.5 * double(length(cross(b - a, c - a))); };
    return tri(v[0].position, v[1].position, v[2].position) +
           tri(v[0].position, v[2].position, v[3].position);
}

}  // namespace

TEST(Prune, UnprunedFractionFollowsEquation1) {
    EXPECT_EQ(unpruned_fraction(0.5, 3), 1.0);
    EXPECT_EQ(unpruned_fraction(1.0, 3), 1.0);
    EXPECT_NEAR(unpruned_fraction(3.0, 3), 0.5, 1e-15);
    EXPECT_NEAR(unpruned_fraction(9.0, 3), 0.25, 1e-15);
    EXPECT_NEAR(unpruned_fraction(4.0, 2), 0.25, 1e-15);
    // Monotone decreasing beyond 1.
    double last = 1;
    for (double z = 1.01; z < 1000; z *= 1.1) {
        double u = unpruned_fraction(z, 3);
        EXPECT_LT(u, last);
        last = u;
    }
}

TEST(Prune, IntegralOfAreaScaleIsOneForEveryUAndT) {
    for (double trans : t_grid())
        for (double u : u_grid()) {
            transition_region r = make_transition(u, trans);
            EXPECT_NEAR(integral_of_s(r), 1.0, 1e-12) << "u=" << u << " trans=" << trans;
        }
}

TEST(Prune, DiscreteSumOfScalesApproachesOne) {
    const uint64_t n = 100000;
    for (double trans : t_grid())
        for (double u : u_grid()) {
            transition_region r = make_transition(u, trans);
            uint64_t kept = kept_count(r, n);
            double sum = 0;
            for (uint64_t i = 0; i < kept; ++i) sum += area_scale(r, (i + 0.5) / n);
            // Each of the few pieces' ends errs by at most one element's share, s_max / n.
            EXPECT_NEAR(sum / n, 1.0, 3 * r.s_max / n) << "u=" << u << " trans=" << trans;
        }
}

TEST(Prune, AreaScaleNeverIncreasesAlongX) {
    for (double trans : t_grid())
        for (double u : u_grid()) {
            transition_region r = make_transition(u, trans);
            double last = INFINITY;
            for (int i = 0; i <= 4000; ++i) {
                double s = area_scale(r, i / 4000.0);
                ASSERT_LE(s, last + 1e-12) << "u=" << u << " trans=" << trans << " x=" << i / 4000.0;
                ASSERT_GE(s, 0);
                last = s;
            }
        }
}

TEST(Prune, TransitionMatchesThePapersExample) {
    // Figure 4b: u = 0.3, t = 0.1: x <= 0.2 enlarged by 10/3, x > 0.4 pruned.
    transition_region r = make_transition(0.3, 0.1);
    EXPECT_DOUBLE_EQ(r.t, 0.1);
    EXPECT_DOUBLE_EQ(area_scale(r, 0.1), 1 / 0.3);
    EXPECT_DOUBLE_EQ(area_scale(r, 0.3), 0.5 / 0.3);
    EXPECT_EQ(area_scale(r, 0.41), 0);
    // The yellow line: at u = 0.5 the element at x = 0.4 is fully enlarged.
    EXPECT_DOUBLE_EQ(area_scale(make_transition(0.5, 0.1), 0.4), 2.0);
    // Near u = 0: t shrinks to u, the ramp starts at x = 0.
    transition_region low = make_transition(0.04, 0.1);
    EXPECT_DOUBLE_EQ(low.t, 0.04);
    EXPECT_DOUBLE_EQ(area_scale(low, 0), 1 / 0.04);
    EXPECT_EQ(area_scale(low, 0.081), 0);
    // Near u = 1: t shrinks to 1 - u and the last element keeps s_min > 0.
    transition_region high = make_transition(0.95, 0.1);
    EXPECT_NEAR(high.t, 0.05, 1e-15);
    EXPECT_NEAR(high.s_max, 1 / (1 - 0.0025 / 0.1), 1e-12);
    EXPECT_NEAR(high.s_min, high.s_max * 0.5, 1e-12);
    EXPECT_GT(area_scale(high, 0.9999), 0);
    // Abrupt pruning (t = 0) has its own case: no division by zero at the ends.
    for (double u : {0.001, 0.5, 0.999, 1.0}) {
        transition_region a = make_transition(u, 0);
        EXPECT_TRUE(std::isfinite(a.s_max) && std::isfinite(a.s_min)) << u;
        EXPECT_DOUBLE_EQ(area_scale(a, u * 0.999), u >= 1 ? 1 : 1 / u);
    }
    // u = 1: nothing pruned, nothing scaled, for any requested t.
    for (double trans : t_grid()) {
        transition_region one = make_transition(1, trans);
        EXPECT_EQ(area_scale(one, 0.0), 1);
        EXPECT_EQ(area_scale(one, 0.99999), 1);
    }
}

TEST(Prune, KeptCountIsCeilOfUPlusTTimesN) {
    EXPECT_EQ(kept_count(make_transition(0.3, 0.1), 10), 4u);
    EXPECT_EQ(kept_count(make_transition(0.25, 0.1), 100), 35u);
    EXPECT_EQ(kept_count(make_transition(0.2501, 0.1), 100), 36u);
    EXPECT_EQ(kept_count(make_transition(0.1, 0), 1000), 100u);
    EXPECT_EQ(kept_count(make_transition(0.95, 0.1), 77), 77u);
    EXPECT_EQ(kept_count(make_transition(1, 0.1), 5), 5u);
    EXPECT_EQ(kept_count(make_transition(0.5, 0.1), 0), 0u);
    EXPECT_EQ(kept_count(make_transition(0.001, 0.1), 1), 1u);
    // In general: every element with x_i - 0.5/n < u + t is read, and no other.
    for (uint64_t n : {1ull, 7ull, 100ull, 12345ull})
        for (double trans : t_grid())
            for (double u : u_grid()) {
                transition_region r = make_transition(u, trans);
                uint64_t kept = kept_count(r, n);
                ASSERT_LE(kept, n);
                double bound = (r.u + r.t) * double(n);
                if (kept > 0) {
                    EXPECT_LT(double(kept - 1), bound * (1 + 1e-9)) << u << " " << n;
                }
                if (kept < n) {
                    EXPECT_GE(double(kept), bound * (1 - 1e-9)) << u << " " << n;
                    // Beyond the kept ones s is zero: nothing that matters is dropped.
                    EXPECT_EQ(area_scale(r, (kept + 0.5) / n), 0) << u << " " << n;
                }
            }
}

TEST(Prune, AlphaMatchesEquation17) {
    // k1 z^2 and u k1 z^2 both below kmax: alpha^2 = u.
    EXPECT_NEAR(contrast_alpha(0.25, 4, 1, 121), 0.5, 1e-15);
    // Both above kmax: no change.
    EXPECT_EQ(contrast_alpha(0.5, 100, 1, 121), 1.0);
    // Unpruned count above kmax, pruned below: alpha^2 = u k1 z^2 / kmax.
    EXPECT_NEAR(contrast_alpha(0.1, 20, 1, 121) * contrast_alpha(0.1, 20, 1, 121), 40.0 / 121, 1e-14);
    // k1 enters as k = k1 z^2.
    EXPECT_NEAR(contrast_alpha(0.5, 2, 3, 64), std::sqrt(6.0 / 12.0), 1e-15);
    EXPECT_EQ(contrast_alpha(1, 5, 1, 64), 1.0);
    // The largest change is near z = sqrt(kmax / k1) (Figure 6).
    double h = 3, k1 = 1, kmax = 121, worst = 1, worst_z = 0;
    for (double z = 1; z < 1000; z *= 1.01) {
        double a = contrast_alpha(unpruned_fraction(z, h), z, k1, kmax);
        if (a < worst) worst = a, worst_z = z;
    }
    EXPECT_NEAR(worst_z, std::sqrt(kmax / k1), 0.2);
}

// Equation 17 through make_plan, the numbers worked by hand from
// FORMULAS.md (h = 3, so u(z) = z^(-ln 2 / ln 3): u(3) = 1/2, u(9) = 1/4,
// u(27) = 1/8, u(81) = 1/16; k1 = 1, kmax = 121, so k = z^2):
//   z = 3:  k = 9,    u k = 4.5:    alpha^2 = 4.5 / 9 = 1/2
//   z = 9:  k = 81,   u k = 20.25:  alpha^2 = 20.25 / 81 = 1/4
//   z = 27: k = 729 (kmax 121), u k = 91.125: alpha^2 = 91.125 / 121
//   z = 81: k = 6561, u k = 410 (both kmax): alpha = 1
// and with kmax out of reach, alpha = sqrt(u) for each u asked.
TEST(Prune, AlphaScalesWithUAsEquation17) {
    std::vector<element_type> types(1);
    types[0].total_area = 1;
    bounds3f b;
    b.add({0, 0, 0});
    b.add({1, 1, 1});
    prune_params p;
    p.h = 3;
    p.k1 = 1;
    p.kmax = 121;
    struct expected {
        double z, u, alpha;
    };
    for (expected e : {expected{3, 0.5, 0.70710678118654752}, expected{9, 0.25, 0.5},
                       expected{27, 0.125, 0.86781286781985380}, expected{81, 0.0625, 1}}) {
        prune_plan plan = make_plan(types, 1000, b, {.z = e.z}, p);
        EXPECT_NEAR(plan.region.u, e.u, 1e-14) << "z " << e.z;
        EXPECT_NEAR(plan.k, e.z * e.z, 1e-9) << "z " << e.z;
        EXPECT_NEAR(plan.alpha, e.alpha, 1e-14) << "z " << e.z;
    }
    p.kmax = 1e9;
    for (expected e : {expected{0, 0.5, 0.70710678118654752}, expected{0, 0.25, 0.5}, expected{0, 0.09, 0.3},
                       expected{0, 0.01, 0.1}}) {
        prune_plan plan = make_plan(types, 1000, b, {.u = e.u}, p);
        EXPECT_NEAR(plan.alpha, e.alpha, 1e-14) << "u " << e.u;
    }
    // Contrast off: alpha stays 1 whatever u.
    p.contrast = false;
    EXPECT_EQ(make_plan(types, 1000, b, {.u = 0.01}, p).alpha, 1.0);
}

// element_scale against s(x) worked by hand (FORMULAS.md 3 and 5), n = 200,
// u = 0.3, trans = 0.1: t = 0.1, s_max = 1/u = 10/3, s_min = 0, kept =
// ceil(0.4 * 200) = 80, x_i = (i + 0.5) / 200. Below u - t = 0.2 (i <= 39)
// s = 10/3; in the ramp s = s_max (u + t - x) / (2t) = (10/3) (0.4 - x_i) / 0.2
// = (79.5 - i) / 12. So s_i = min(10/3, (79.5 - i) / 12): s_40 = 79/24,
// s_79 = 1/24. Without area correction s / s_max = min(1, (79.5 - i) / 40);
// exact area multiplies each type's s by its factor.
TEST(Prune, ElementScaleIsSOfXWorkedByHand) {
    std::vector<element_type> types(2);
    types[0].total_area = types[1].total_area = 1;
    bounds3f b;
    b.add({0, 0, 0});
    b.add({1, 1, 1});
    prune_params p;
    p.transition = 0.1;
    prune_plan plan = make_plan(types, 200, b, {.u = 0.3}, p);
    ASSERT_EQ(plan.kept, 80u);
    EXPECT_DOUBLE_EQ(element_scale(plan, 0, 0), 10.0 / 3);
    EXPECT_DOUBLE_EQ(element_scale(plan, 39, 0), 10.0 / 3);
    EXPECT_NEAR(element_scale(plan, 40, 0), 79.0 / 24, 1e-13);
    EXPECT_NEAR(element_scale(plan, 60, 0), 19.5 / 12, 1e-13);
    EXPECT_NEAR(element_scale(plan, 79, 0), 1.0 / 24, 1e-13);  // (0.4 - x) rounds in x
    for (uint64_t i = 0; i < plan.kept; ++i)
        EXPECT_NEAR(element_scale(plan, i, 0), std::min(10.0 / 3, (79.5 - double(i)) / 12), 1e-13) << i;
    plan.type_factor = {1, 1.5};  // what exact area sets per type
    EXPECT_DOUBLE_EQ(element_scale(plan, 10, 1), 5.0);
    EXPECT_NEAR(element_scale(plan, 40, 1), 1.5 * 79.0 / 24, 1e-13);
    p.area = false;
    prune_plan unscaled = make_plan(types, 200, b, {.u = 0.3}, p);
    for (uint64_t i = 0; i < unscaled.kept; ++i)
        EXPECT_NEAR(element_scale(unscaled, i, 0), std::min(1.0, (79.5 - double(i)) / 40), 1e-13) << i;
    // u = 1: every element keeps its size.
    EXPECT_EQ(element_scale(make_plan(types, 200, b, {.u = 1}, {}), 150, 0), 1.0);
}

TEST(Prune, ParametersOutOfRangeAreRefused) {
    prune_params p;
    p.h = 1;
    EXPECT_THROW(validate(p), error);
    p = {};
    p.transition = 0.6;
    EXPECT_THROW(validate(p), error);
    p = {};
    p.transition = -0.01;
    EXPECT_THROW(validate(p), error);
    p = {};
    p.kmax = 0.5;
    EXPECT_THROW(validate(p), error);
    p = {};
    EXPECT_NO_THROW(validate(p));
    std::vector<element_type> types(1);
    types[0].total_area = 1;
    bounds3f b;
    b.add({0, 0, 0});
    b.add({1, 1, 1});
    auto plan_with = [&](view_spec v) { return make_plan(types, 10, b, v, p); };
    EXPECT_THROW(plan_with({.u = 1.5}), error);
    EXPECT_THROW(plan_with({.u = -0.1}), error);
    EXPECT_THROW(plan_with({.distance = -3}), error);
    EXPECT_THROW(plan_with({.z = NAN}), error);
    EXPECT_THROW(plan_with({}), error);
    EXPECT_THROW(plan_with({.u = 0.5, .z = 2}), error);
    EXPECT_NO_THROW(plan_with({.u = 1}));
}

TEST(Prune, DistanceToZ) {
    // An element 0.01 across at 1 unit with a 90-degree fov on 200 pixels:
    // a pixel spans 2/200 = 0.01 there, so z = 1.
    EXPECT_NEAR(z_from_distance(1, 90, 200, 0.01), 1.0, 1e-12);
    EXPECT_NEAR(z_from_distance(7, 90, 200, 0.01), 7.0, 1e-12);
}

TEST(Prune, ExactAreaKeepsEachTypesAreaTo1e9) {
    test_object o = make_object(997);
    bounds3f b;
    for (auto& v : o.vertices) b.add(v.position);
    for (double u : {0.013, 0.1, 0.37, 0.8, 0.97})
        for (double trans : {0.0, 0.1, 0.5}) {
            prune_params p;
            p.transition = trans;
            p.exact_area = true;
            prune_plan plan = make_plan(o.types, o.elements.size(), b, {.u = u}, p);
            apply_exact_area(plan, o.types, o.elements);
            std::vector<double> kept(2, 0.0), geometric(2, 0.0);
            std::vector<vertex> out(o.vertices.size());
            prune_vertices(plan, o.elements, o.vertices, {}, out, {});
            for (uint64_t i = 0; i < plan.kept; ++i) {
                const auto& e = o.elements[i];
                kept[e.type] += element_scale(plan, i, e.type) * e.area;
                geometric[e.type] += quad_area(&out[e.first_vertex]);
            }
            for (int t = 0; t < 2; ++t) {
                EXPECT_NEAR(kept[t] / o.types[t].total_area, 1.0, 1e-9) << "u=" << u << " t=" << trans;
                // The written geometry is float: its area agrees to float precision.
                EXPECT_NEAR(geometric[t] / o.types[t].total_area, 1.0, 1e-5) << "u=" << u;
            }
        }
}

TEST(Prune, WrittenGeometryHasTheScaledArea) {
    test_object o = make_object(200);
    bounds3f b;
    for (auto& v : o.vertices) b.add(v.position);
    prune_plan plan = make_plan(o.types, o.elements.size(), b, {.u = 0.3}, {});
    ASSERT_EQ(plan.kept, 80u);
    std::vector<vertex> out(o.vertices.size());
    prune_vertices(plan, o.elements, o.vertices, {}, out, {});
    for (uint64_t i = 0; i < plan.kept; ++i) {
        const auto& e = o.elements[i];
        // n = 200, u = 0.3, t = 0.1: s_i = min(10/3, (79.5 - i) / 12)
        // (Prune.ElementScaleIsSOfXWorkedByHand has the derivation).
        double s = std::min(10.0 / 3, (79.5 - double(i)) / 12);
        EXPECT_NEAR(quad_area(&out[e.first_vertex]), s * e.area, 1e-5 * (1 + s * e.area)) << i;
        // Width scaling keeps the extent along the axis.
        if (e.axis.y == 1) {
            EXPECT_NEAR(out[e.first_vertex + 2].position.y, o.vertices[e.first_vertex + 2].position.y, 1e-6);
        }
    }
}

TEST(Prune, ContrastCorrectionScalesVarianceByAlphaSquared) {
    test_object o = make_object(1000);
    bounds3f b;
    for (auto& v : o.vertices) b.add(v.position);
    prune_params p;
    p.k1 = 1;
    p.kmax = 121;
    prune_plan plan = make_plan(o.types, o.elements.size(), b, {.z = 8}, p);
    ASSERT_LT(plan.alpha, 0.9);
    std::vector<vertex> out(o.vertices.size());
    prune_vertices(plan, o.elements, o.vertices, {}, out, {});
    double before[2] = {0, 0}, after[2] = {0, 0};
    for (uint64_t i = 0; i < plan.kept; ++i) {
        const auto& e = o.elements[i];
        vec3f mean = o.types[e.type].mean_color;
        for (uint32_t v = e.first_vertex; v < e.first_vertex + e.vertex_count; ++v) {
            vec3f d0 = o.vertices[v].color - mean, d1 = out[v].color - mean;
            before[e.type] += dot(d0, d0);
            after[e.type] += dot(d1, d1);
        }
    }
    for (int t = 0; t < 2; ++t)
        EXPECT_NEAR(after[t] / before[t], plan.alpha * plan.alpha, 1e-5);
}

TEST(Prune, NoPruningBelowZOneIsBitIdentical) {
    test_object o = make_object(300);
    std::vector<vec3f> normals(o.vertices.size(), vec3f{0.3f, 0.4f, 0.866f});
    bounds3f b;
    for (auto& v : o.vertices) b.add(v.position);
    for (double z : {0.2, 1.0}) {
        prune_plan plan = make_plan(o.types, o.elements.size(), b, {.z = z}, {});
        EXPECT_EQ(plan.kept, o.elements.size());
        EXPECT_EQ(plan.alpha, 1.0);
        std::vector<vertex> out(o.vertices.size());
        std::vector<vec3f> out_normals(normals.size());
        prune_vertices(plan, o.elements, o.vertices, normals, out, out_normals);
        EXPECT_EQ(0, std::memcmp(out.data(), o.vertices.data(), out.size() * sizeof(vertex)));
        EXPECT_EQ(0, std::memcmp(out_normals.data(), normals.data(), normals.size() * sizeof(vec3f)));
    }
}

TEST(Prune, OneElementAndEmptyObject) {
    test_object o = make_object(1);
    bounds3f b;
    for (auto& v : o.vertices) b.add(v.position);
    prune_plan plan = make_plan(o.types, 1, b, {.u = 0.01}, {});
    EXPECT_EQ(plan.kept, 1u);  // ceil((0.01 + 0.01) * 1)
    prune_plan empty = make_plan(o.types, 0, b, {.u = 0.5}, {});
    EXPECT_EQ(empty.kept, 0u);
    std::vector<vertex> none;
    prune_vertices(empty, {}, {}, {}, none, {});
}

// The four-vertex fast path computes the scalar formula lane by lane, in the
// same order: the same bits as the plain expression, for width and uniform
// elements, with and without recolouring.
TEST(Prune, QuadFastPathMatchesTheFormulaBitForBit) {
    test_object o = make_object(500);
    bounds3f b;
    for (auto& v : o.vertices) b.add(v.position);
    for (double u : {0.05, 0.3, 0.9}) {
        prune_params p;
        p.k1 = 1;
        p.kmax = 121;
        prune_plan plan = make_plan(o.types, o.elements.size(), b, {.u = u}, p);
        std::vector<vertex> out(o.vertices.size());
        prune_vertices(plan, o.elements, o.vertices, {}, out, {});
        float alpha = float(plan.alpha);
        for (uint64_t i = 0; i < plan.kept; ++i) {
            const element_record& e = o.elements[i];
            float s = float(element_scale(plan, i, e.type));
            bool uniform = e.axis.x == 0 && e.axis.y == 0 && e.axis.z == 0;
            float r = uniform ? std::sqrt(s) : s;
            vec3f offset = plan.type_means[e.type] * (1 - alpha);
            for (uint32_t v = e.first_vertex; v < e.first_vertex + e.vertex_count; ++v) {
                vec3f d = o.vertices[v].position - e.pivot;
                vertex want{e.pivot + d * r + e.axis * ((1 - r) * dot(d, e.axis)), o.vertices[v].color * alpha + offset};
                ASSERT_EQ(0, std::memcmp(&want, &out[v], sizeof(vertex))) << "u " << u << " element " << i;
            }
        }
    }
}
