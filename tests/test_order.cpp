// The reverse pruning order, measured on a 100,000-element object: prefixes
// must be spread evenly in space (stratified) and the order must not
// correlate with size, colour, orientation or position.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <set>
#include <vector>

#include "sprune/plant.h"
#include "sprune/order.h"

using namespace sprune;

namespace {

struct leaf_stats {
    std::vector<vec3f> pivot;
    std::vector<double> area, lum, normal_z;
};

// The built-in plant's leaves: clumped along twigs, varied in size, colour
// and orientation, like the objects sprune is for. Computed here from the
// mesh, so the test does not depend on element finding.
const leaf_stats& plant_leaves() {
    static const leaf_stats stats = [] {
        mesh m = generate_plant({.leaves = 100000, .seed = 7});
        leaf_stats s;
        for (size_t f = 0; f < m.face_count(); ++f) {
            const uint32_t* q = &m.face_indices[4 * f];
            vec3f p[4], c{};
            for (int i = 0; i < 4; ++i) p[i] = m.positions[q[i]], c = c + m.colors[q[i]] * 0.25f;
            vec3f n = cross(p[2] - p[0], p[3] - p[1]);
            float len = length(n);
            s.pivot.push_back((p[0] + p[1] + p[2] + p[3]) * 0.25f);
            s.area.push_back(0.5 * len);
            s.lum.push_back(luminance(c));
            s.normal_z.push_back(std::fabs(n.z / len));  // two-sided leaves: |n.z|
        }
        return s;
    }();
    return stats;
}

std::vector<double> ranks(const std::vector<double>& v) {  // ties get their mean rank
    std::vector<size_t> idx(v.size());
    std::iota(idx.begin(), idx.end(), 0);
    std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return v[a] < v[b]; });
    std::vector<double> r(v.size());
    for (size_t i = 0; i < idx.size();) {
        size_t j = i;
        while (j + 1 < idx.size() && v[idx[j + 1]] == v[idx[i]]) ++j;
        for (size_t k = i; k <= j; ++k) r[idx[k]] = 0.5 * double(i + j);
        i = j + 1;
    }
    return r;
}

double spearman(const std::vector<double>& a, const std::vector<double>& b) {
    std::vector<double> ra = ranks(a), rb = ranks(b);
    double ma = std::accumulate(ra.begin(), ra.end(), 0.0) / ra.size();
    double mb = std::accumulate(rb.begin(), rb.end(), 0.0) / rb.size();
    double sab = 0, saa = 0, sbb = 0;
    for (size_t i = 0; i < ra.size(); ++i) {
        sab += (ra[i] - ma) * (rb[i] - mb);
        saa += (ra[i] - ma) * (ra[i] - ma);
        sbb += (rb[i] - mb) * (rb[i] - mb);
    }
    return sab / std::sqrt(saa * sbb);
}

// Variance of the per-cell counts of a prefix of u n elements, over the cells
// of a 3D grid on the bounds that expect at least 20 of them, relative to the
// variance independent sampling would give: u (1 - u) N_c for a cell of N_c
// elements (Poisson's u N_c, with the factor 1 - u for drawing without
// replacement). 1 for a random order, smaller for a stratified one.
double variance_ratio(const std::vector<vec3f>& pts, const std::vector<uint32_t>& order, double u) {
    bounds3f b;
    for (vec3f p : pts) b.add(p);
    size_t m = size_t(std::llround(u * double(pts.size())));
    // About 40 expected per occupied cell; the plant fills ~1/4 of its box.
    int g = std::max(2, int(std::cbrt(double(m) / 40 * 4)));
    auto cell = [&](vec3f p) {
        vec3f e = b.extent();
        int c[3];
        for (int a = 0; a < 3; ++a)
            c[a] = std::clamp(int((component(p, a) - component(b.lo, a)) / component(e, a) * g), 0, g - 1);
        return (c[2] * g + c[1]) * g + c[0];
    };
    std::map<int, double> all, prefix;
    for (size_t i = 0; i < pts.size(); ++i) all[cell(pts[order[i]])] += 1;
    for (size_t i = 0; i < m; ++i) prefix[cell(pts[order[i]])] += 1;
    double num = 0, den = 0;
    int used = 0;
    for (auto [c, count] : all) {
        double expected = count * double(m) / double(pts.size());
        if (expected < 20) continue;
        double d = prefix[c] - expected;
        num += d * d;
        den += expected * (1 - u);
        ++used;
    }
    EXPECT_GE(used, 10) << "too few cells for u = " << u;
    return num / den;
}

void check_no_correlation(order_method method) {
    const leaf_stats& s = plant_leaves();
    std::vector<uint32_t> order = pruning_order(s.pivot, method, 3);
    std::vector<double> position(order.size());
    for (size_t i = 0; i < order.size(); ++i) position[order[i]] = double(i);
    std::vector<double> x, y, z;
    for (vec3f p : s.pivot) x.push_back(p.x), y.push_back(p.y), z.push_back(p.z);
    struct named { const char* name; const std::vector<double>* values; };
    for (named a : {named{"area", &s.area}, {"luminance", &s.lum}, {"normal z", &s.normal_z},
                    {"x", &x}, {"y", &y}, {"z", &z}}) {
        double rho = spearman(position, *a.values);
        std::printf("  %s order: spearman(order, %s) = %+.4f\n", to_string(method), a.name, rho);
        EXPECT_LE(std::fabs(rho), 0.02) << to_string(method) << " " << a.name;
    }
}

}  // namespace

TEST(Order, IsAPermutationAndDeterministic) {
    const leaf_stats& s = plant_leaves();
    for (order_method m : {order_method::random, order_method::stratified}) {
        std::vector<uint32_t> a = pruning_order(s.pivot, m, 11), b = pruning_order(s.pivot, m, 11);
        EXPECT_EQ(a, b);
        std::vector<uint32_t> c = pruning_order(s.pivot, m, 12);
        EXPECT_NE(a, c);
        std::vector<uint32_t> sorted = a;
        std::sort(sorted.begin(), sorted.end());
        for (size_t i = 0; i < sorted.size(); ++i) ASSERT_EQ(sorted[i], i);
    }
    EXPECT_TRUE(pruning_order({}, order_method::stratified, 1).empty());
    std::vector<vec3f> one = {{1, 2, 3}};
    EXPECT_EQ(pruning_order(one, order_method::stratified, 1), std::vector<uint32_t>{0});
    std::vector<vec3f> bad = {{1, 2, 3}, {NAN, 0, 0}};
    EXPECT_THROW(pruning_order(bad, order_method::random, 1), error);
}

// With 25 to 60 cells at small u, one order's ratio is itself noisy (a
// chi-square over its cells: about sqrt(2 / cells) = 0.2 to 0.3 relative), so
// the random order's mean over 8 seeds is checked, within 3 of its standard
// errors; every stratified seed must reach 0.5 on its own.
constexpr int seeds = 8;

TEST(Order, RandomPrefixesHavePoissonVariance) {
    const leaf_stats& s = plant_leaves();
    for (double u : {0.01, 0.03, 0.1, 0.3}) {
        double sum = 0;
        for (int seed = 0; seed < seeds; ++seed)
            sum += variance_ratio(s.pivot, pruning_order(s.pivot, order_method::random, seed), u);
        std::printf("  random     u=%.2f variance ratio %.3f (mean of %d seeds)\n", u, sum / seeds, seeds);
        EXPECT_NEAR(sum / seeds, 1.0, 0.3) << u;
    }
}

TEST(Order, StratifiedPrefixesAreEven) {
    const leaf_stats& s = plant_leaves();
    for (double u : {0.01, 0.03, 0.1, 0.3}) {
        double sum = 0, worst = 0;
        for (int seed = 0; seed < seeds; ++seed) {
            double r = variance_ratio(s.pivot, pruning_order(s.pivot, order_method::stratified, seed), u);
            EXPECT_LE(r, 0.5) << "u=" << u << " seed=" << seed;
            sum += r;
            worst = std::max(worst, r);
        }
        std::printf("  stratified u=%.2f variance ratio %.3f (mean of %d seeds, worst %.3f)\n", u,
                    sum / seeds, seeds, worst);
    }
}

TEST(Order, RandomDoesNotCorrelate) { check_no_correlation(order_method::random); }
TEST(Order, StratifiedDoesNotCorrelate) { check_no_correlation(order_method::stratified); }

TEST(Order, ParseNames) {
    EXPECT_EQ(parse_order_method("random"), order_method::random);
    EXPECT_EQ(parse_order_method("stratified"), order_method::stratified);
    EXPECT_THROW(parse_order_method("sorted"), error);
}
