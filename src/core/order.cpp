// The reverse pruning order (paper section 2.1).
#include "sprune/order.h"

#include "sprune/random.h"

#include <algorithm>
#include <cstring>

namespace sprune {

const char* to_string(order_method method) { return name_of(order_method_names, method); }
order_method parse_order_method(const std::string& text) { return parse_name(order_method_names, text, "order"); }

namespace {

// SplitMix64's step and mix (random.h): the same orders on every platform.
uint64_t mix(uint64_t x) { return splitmix64_mix(x + splitmix64_increment); }
double unit(uint64_t bits) { return double(bits >> 11) * 0x1.0p-53; }  // [0, 1)

std::vector<uint32_t> random_order(size_t n, uint64_t seed) {
    std::vector<uint32_t> order(n);
    for (size_t i = 0; i < n; ++i) order[i] = uint32_t(i);
    uint64_t state = mix(seed ^ 0x5851f42d4c957f2dull);
    for (size_t i = n; i > 1; --i) {  // Fisher-Yates, with Lemire's unbiased range reduction
        state = mix(state);
        uint64_t j = uint64_t((__uint128_t(state) * i) >> 64);
        std::swap(order[i - 1], order[j]);
    }
    return order;
}

struct item {
    float p[3];
    uint32_t index;
};

struct stratifier {
    std::vector<item> items;
    std::vector<uint32_t> order, scratch;
    uint64_t seed;

    // Orders items[lo, hi): partitions them at the median of the longest side,
    // orders each half, then merges the halves proportionally. Element i of a
    // half of size m gets the key (i + phase) / m, with a random phase per half,
    // so that any prefix takes from each half in proportion to its size.
    void build(size_t lo, size_t hi, uint64_t node) {
        size_t n = hi - lo;
        if (n == 1) {
            order[lo] = items[lo].index;
            return;
        }
        float mn[3] = {INFINITY, INFINITY, INFINITY}, mx[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (size_t i = lo; i < hi; ++i)
            for (int a = 0; a < 3; ++a) {
                mn[a] = std::min(mn[a], items[i].p[a]);
                mx[a] = std::max(mx[a], items[i].p[a]);
            }
        int axis = 0;
        for (int a = 1; a < 3; ++a)
            if (mx[a] - mn[a] > mx[axis] - mn[axis]) axis = a;
        size_t mid = lo + n / 2;
        // Ties broken by index: the halves are then a function of the set alone,
        // whatever nth_element's internal order, which makes the result portable.
        std::nth_element(items.begin() + lo, items.begin() + mid, items.begin() + hi,
                         [axis](const item& a, const item& b) {
                             return a.p[axis] < b.p[axis] ||
                                    (a.p[axis] == b.p[axis] && a.index < b.index);
                         });
        build(lo, mid, mix(node * 2 + 1));
        build(mid, hi, mix(node * 2 + 2));
        merge(lo, mid, hi, node);
    }

    void merge(size_t lo, size_t mid, size_t hi, uint64_t node) {
        double na = double(mid - lo), nb = double(hi - mid);
        uint64_t r = mix(node ^ seed);
        double pa = unit(r), pb = unit(mix(r));
        size_t i = lo, j = mid, k = 0;
        while (i < mid && j < hi) {
            double ka = (double(i - lo) + pa) / na, kb = (double(j - mid) + pb) / nb;
            scratch[k++] = ka <= kb ? order[i++] : order[j++];
        }
        while (i < mid) scratch[k++] = order[i++];
        while (j < hi) scratch[k++] = order[j++];
        std::memcpy(order.data() + lo, scratch.data(), k * sizeof(uint32_t));
    }
};

std::vector<uint32_t> stratified_order(std::span<const vec3f> points, uint64_t seed) {
    stratifier s;
    s.seed = mix(seed ^ 0x2545f4914f6cdd1dull);
    size_t n = points.size();
    s.items.resize(n);
    for (size_t i = 0; i < n; ++i) {
        vec3f p = points[i];
        s.items[i] = {{p.x, p.y, p.z}, uint32_t(i)};
    }
    s.order.resize(n);
    s.scratch.resize(n);
    if (n > 0) s.build(0, n, s.seed);
    return std::move(s.order);
}

}  // namespace

std::vector<uint32_t> pruning_order(std::span<const vec3f> points, order_method method,
                                    uint64_t seed) {
    if (points.size() > UINT32_MAX) throw error("too many elements for one object (at most 2^32 - 1)");
    for (const vec3f& p : points)
        if (!is_finite(p)) throw error("an element's position is not finite");
    return method == order_method::random ? random_order(points.size(), seed)
                                          : stratified_order(points, seed);
}

}  // namespace sprune
