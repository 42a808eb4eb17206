// The calibration table: its bytes and its lookup (calibration_table.h).
#include "sprune/calibration_table.h"

#include "sprune/prune.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

namespace sprune {

namespace {

constexpr char table_magic[8] = {'S', 'P', 'R', 'C', 'A', 'L', 'I', 'B'};
// Version 2 adds the three detail arrays; version 3 stores the five
// per-footprint arrays in 16 bits. Versions 1 (no detail) and 2 are read.
constexpr uint32_t table_version = 3;
// Bounds on the grid: far above what calibrate writes (the arrays' bytes
// are checked to be there before they are allocated).
constexpr uint32_t max_levels = 64, max_directions = 256, max_footprints = 32, max_types = 1024;

constexpr int array_count = 10;

// The arrays of a table of that version: version 1 has none of the three
// detail arrays.
int arrays_in(uint32_t version) { return version >= 2 ? array_count : array_count - 3; }
uint32_t version_of(const calibration_table& t) { return t.detail.empty() ? 1 : table_version; }

// The arrays a version stores in 16 bits (bfloat16: a float's upper half):
// from version 3, the per-footprint ones (k, k_effective and the detail's),
// estimates whose sampling error is far above bfloat16's rounding (at most
// 2^-8 of the value).
bool is_half(int array, uint32_t version) {
    return version >= 3 && (array == 2 || array == 6 || array == 7 || array == 8 || array == 9);
}

// The nearest bfloat16, ties to even; a finite value beyond bfloat16's
// largest becomes that largest (not infinity, which a reader refuses), and
// a NaN stays a NaN (which validate refuses before anything is written).
uint16_t to_half(float v) {
    uint32_t bits;
    std::memcpy(&bits, &v, 4);
    const uint32_t sign = bits & 0x80000000u, magnitude = bits & 0x7fffffffu;
    if (magnitude > 0x7f800000u) return uint16_t(sign >> 16 | 0x7fc0);
    if (magnitude >= 0x7f7f8000u && magnitude < 0x7f800000u) return uint16_t(sign >> 16 | 0x7f7f);
    bits += 0x7fff + ((bits >> 16) & 1);
    return uint16_t(bits >> 16);
}
float from_half(uint16_t h) {
    const uint32_t bits = uint32_t(h) << 16;
    float v;
    std::memcpy(&v, &bits, 4);
    return v;
}

size_t sizes_of(const calibration_table& t, size_t out[array_count], int arrays = array_count) {
    const size_t L = t.levels.size(), D = t.directions.size(), F = t.footprints.size(), T = t.type_count;
    out[0] = L * D;          // coverage
    out[1] = L * D;          // area_factor
    out[2] = L * F * D;      // k
    out[3] = L * T * D * 3;  // albedo
    out[4] = L * T * D;      // hit_share
    out[5] = L * T * D * D;  // sunlit
    out[6] = L * F * D;      // k_effective
    out[7] = arrays > 7 ? L * F * D : 0;  // detail
    out[8] = arrays > 8 ? L * F * D : 0;  // detail_flat
    out[9] = arrays > 9 ? L * F * D : 0;  // detail_colour
    size_t total = 0;
    for (int i = 0; i < array_count; ++i) total += out[i];
    return total;
}

// The table's arrays in their order in the file (const or not, one list).
template <class Table>
auto* arrays_of(Table& t, int i) {
    decltype(&t.coverage) a[array_count] = {&t.coverage,  &t.area_factor, &t.k,           &t.albedo,
                                             &t.hit_share, &t.sunlit,      &t.k_effective, &t.detail,
                                             &t.detail_flat, &t.detail_colour};
    return a[i];
}

// Linear interpolation position of x in an increasing sequence: index i and
// weight w of element i + 1 (clamped at the ends).
void bracket(std::span<const double> xs, double x, size_t& i, double& w) {
    if (xs.size() < 2 || x <= xs.front()) {
        i = 0, w = 0;
        return;
    }
    if (x >= xs.back()) {
        i = xs.size() - 2, w = 1;
        return;
    }
    i = size_t(std::upper_bound(xs.begin(), xs.end(), x) - xs.begin()) - 1;
    w = (x - xs[i]) / (xs[i + 1] - xs[i]);
}

// u's place among the levels: linear in log u between the bracketing
// levels smaller (weight 1 - w) and larger (weight w); clamped at the ends.
void level_bracket(const calibration_table& t, double u, size_t& smaller, size_t& larger, double& w) {
    const size_t L = t.levels.size();
    std::vector<double> log_u(L);  // increasing: log_u[i] is level L - 1 - i
    for (size_t l = 0; l < L; ++l) log_u[L - 1 - l] = std::log(double(t.levels[l]));
    size_t i;
    bracket(log_u, std::log(std::clamp(u, 1e-30, 1.0)), i, w);
    smaller = L < 2 ? 0 : L - 1 - i;
    larger = L < 2 ? 0 : L - 2 - i;
}

}  // namespace

double mean_area_factor(const calibration_table& t, double u) {
    if (u >= 1) return 1;
    const size_t D = t.directions.size();
    size_t smaller, larger;
    double w;
    level_bracket(t, u, smaller, larger, w);
    auto mean_log = [&](size_t l) {
        double s = 0;
        for (size_t d = 0; d < D; ++d) s += std::log(double(t.area_factor[l * D + d]));
        return s / double(D);
    };
    return std::exp((1 - w) * mean_log(smaller) + w * mean_log(larger));
}

void calibration_table::allocate() {
    size_t sizes[array_count];
    sizes_of(*this, sizes);
    for (int i = 0; i < array_count; ++i) arrays_of(*this, i)->assign(sizes[i], 0.0f);
}

void calibration_table::validate(const std::string& what) const {
    auto bad = [&](const std::string& why) { return error(what + ": invalid calibration table: " + why); };
    if (levels.empty() || levels.size() > max_levels) throw bad("level count");
    if (directions.empty() || directions.size() > max_directions) throw bad("direction count");
    if (footprints.empty() || footprints.size() > max_footprints) throw bad("footprint count");
    if (type_count == 0 || type_count > max_types) throw bad("type count");
    if (levels[0] != 1) throw bad("the first level must be u = 1");
    for (size_t l = 1; l < levels.size(); ++l)
        if (!(levels[l] > 0 && levels[l] < levels[l - 1])) throw bad("levels must decrease in (0, 1]");
    for (vec3f d : directions)
        if (!(is_finite(d) && std::fabs(length(d) - 1) < 1e-3f)) throw bad("directions must be unit vectors");
    for (size_t f = 0; f < footprints.size(); ++f)
        if (!(footprints[f] > 0 && std::isfinite(footprints[f]) && (f == 0 || footprints[f] > footprints[f - 1])))
            throw bad("footprints must increase, > 0");
    if (!(transition >= 0 && transition <= 0.5f)) throw bad("transition");
    size_t sizes[array_count];
    sizes_of(*this, sizes, arrays_in(version_of(*this)));
    for (int i = 0; i < array_count; ++i) {
        const std::vector<float>& a = *arrays_of(*this, i);
        if (a.size() != sizes[i]) throw bad("array size");
        for (float v : a)
            if (!(std::isfinite(v) && v >= 0)) throw bad("values must be finite and >= 0");
    }
    for (float f : area_factor)
        if (!(f > 0)) throw bad("area factors must be > 0");
}

void round_to_stored_precision(calibration_table& t) {
    for (int i = 0; i < array_count; ++i)
        if (is_half(i, table_version))
            for (float& v : *arrays_of(t, i)) v = from_half(to_half(v));
}

size_t serialized_bytes(const calibration_table& t) {
    const uint32_t version = version_of(t);
    size_t sizes[array_count];
    sizes_of(t, sizes, arrays_in(version));
    size_t bytes = 8 + 5 * 4 + 4 + 4 * (t.levels.size() + 3 * t.directions.size() + t.footprints.size());
    for (int i = 0; i < array_count; ++i) bytes += (is_half(i, version) ? 2 : 4) * sizes[i];
    return bytes;
}

std::vector<uint8_t> serialize(const calibration_table& t) { return serialize(t, version_of(t)); }

std::vector<uint8_t> serialize(const calibration_table& t, uint32_t version) {
    t.validate("calibration table");
    if (version != version_of(t) && !(version == 2 && version_of(t) == 3))
        throw error("calibration table: cannot be written as table version " + std::to_string(version));
    std::vector<uint8_t> out;
    auto put = [&](const void* p, size_t n) {
        if (n == 0) return;
        const size_t at = out.size();
        out.resize(at + n);
        std::memcpy(out.data() + at, p, n);
    };
    auto put_u32 = [&](uint32_t v) { put(&v, 4); };
    put(table_magic, 8);
    put_u32(version);
    put_u32(uint32_t(t.levels.size()));
    put_u32(uint32_t(t.directions.size()));
    put_u32(uint32_t(t.footprints.size()));
    put_u32(t.type_count);
    put(&t.transition, 4);
    put(t.levels.data(), 4 * t.levels.size());
    put(t.directions.data(), 12 * t.directions.size());
    put(t.footprints.data(), 4 * t.footprints.size());
    std::vector<uint16_t> halves;
    for (int i = 0; i < array_count; ++i) {
        const std::vector<float>& a = *arrays_of(t, i);
        if (!is_half(i, version)) {
            put(a.data(), 4 * a.size());
            continue;
        }
        halves.resize(a.size());
        for (size_t j = 0; j < a.size(); ++j) halves[j] = to_half(a[j]);
        put(halves.data(), 2 * halves.size());
    }
    return out;
}

calibration_table parse_calibration(std::span<const uint8_t> bytes, const std::string& what) {
    size_t at = 0;
    auto bad = [&](const std::string& why) { return error(what + ": invalid calibration section: " + why); };
    auto get = [&](void* p, size_t n) {
        if (bytes.size() - at < n) throw bad("truncated");
        if (n == 0) return;  // an empty array: its data() may be null, which memcpy must not get
        std::memcpy(p, bytes.data() + at, n);
        at += n;
    };
    char magic[8];
    get(magic, 8);
    if (std::memcmp(magic, table_magic, 8) != 0) throw bad("wrong magic");
    uint32_t version, L, D, F, T;
    get(&version, 4);
    if (version < 1 || version > table_version)
        throw bad("table version " + std::to_string(version) + " (this sprune reads " +
                  std::to_string(table_version) + ")");
    get(&L, 4), get(&D, 4), get(&F, 4), get(&T, 4);
    if (L == 0 || L > max_levels || D == 0 || D > max_directions || F == 0 || F > max_footprints || T == 0 ||
        T > max_types)
        throw bad("grid counts");
    calibration_table t;
    get(&t.transition, 4);
    t.levels.resize(L);
    t.directions.resize(D);
    t.footprints.resize(F);
    t.type_count = T;
    get(t.levels.data(), 4 * size_t(L));
    get(t.directions.data(), 12 * size_t(D));
    get(t.footprints.data(), 4 * size_t(F));
    size_t sizes[array_count];
    sizes_of(t, sizes, arrays_in(version));
    // The arrays' bytes must all be there before any is allocated: a crafted
    // grid's counts could otherwise ask for gigabytes a short section lacks.
    size_t array_bytes = 0;
    for (int i = 0; i < array_count; ++i) array_bytes += (is_half(i, version) ? 2 : 4) * sizes[i];
    if (bytes.size() - at < array_bytes) throw bad("truncated");
    std::vector<uint16_t> halves;
    for (int i = 0; i < array_count; ++i) {
        std::vector<float>& a = *arrays_of(t, i);
        a.resize(sizes[i]);
        if (!is_half(i, version)) {
            get(a.data(), 4 * sizes[i]);
            continue;
        }
        halves.resize(sizes[i]);
        get(halves.data(), 2 * sizes[i]);
        for (size_t j = 0; j < sizes[i]; ++j) a[j] = from_half(halves[j]);
    }
    if (at != bytes.size()) throw bad(std::to_string(bytes.size() - at) + " bytes after the table");
    t.validate(what);
    return t;
}

std::vector<vec3f> sphere_directions(int count) {
    std::vector<vec3f> out;
    const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
    for (int i = 0; i < count; ++i) {
        double z = 1 - (2 * i + 1) / double(count);
        double r = std::sqrt(std::max(0.0, 1 - z * z));
        double phi = golden * i;
        out.push_back({float(r * std::cos(phi)), float(r * std::sin(phi)), float(z)});
    }
    return out;
}

std::vector<double> direction_weights(std::span<const vec3f> directions, vec3f dir) {
    if (!(length(dir) > 0)) return std::vector<double>(directions.size(), 1.0 / double(std::max<size_t>(1, directions.size())));
    // A kernel of angular radius about twice the grid's spacing: smooth in
    // dir, and always at least the nearest few directions.
    const double spacing = std::sqrt(4 * std::numbers::pi / double(std::max<size_t>(1, directions.size())));
    const double cos_radius = std::cos(std::min(std::numbers::pi, 1.6 * spacing));
    std::vector<double> w(directions.size(), 0.0);
    double sum = 0;
    size_t nearest = 0;
    for (size_t d = 0; d < directions.size(); ++d) {
        double c = dot(directions[d], dir);
        if (c > dot(directions[nearest], dir)) nearest = d;
        double x = std::max(0.0, (c - cos_radius) / (1 - cos_radius));
        w[d] = x * x * x;
        sum += w[d];
    }
    if (!(sum > 0)) {
        std::fill(w.begin(), w.end(), 0.0);
        if (!w.empty()) w[nearest] = 1;
        return w;
    }
    for (double& v : w) v /= sum;
    return w;
}

double alpha_for_detail(double target, double whole, double flat, double colour) {
    if (!(whole > target)) return 1;  // pruning added no detail: nothing to take away
    // f(alpha) = flat + (whole - flat - colour) alpha + colour alpha^2, the
    // detail of the pixels with their colours' deviations scaled by alpha
    // (the middle term: coverage and colour varying together); f(1) = whole.
    const double a = colour, b = whole - flat - colour, c = flat - target;
    // Coverage alone has at least the target's detail: the alpha nearest
    // it, the minimum of the convex curve.
    if (!(c < 0)) return a > 0 ? std::clamp(-b / (2 * a), 0.0, 1.0) : 0.0;
    // f(0) < target < f(1): one crossing in (0, 1), the larger root.
    if (!(a > 0)) return std::clamp(-c / b, 0.0, 1.0);
    return std::clamp((-b + std::sqrt(std::max(0.0, b * b - 4 * a * c))) / (2 * a), 0.0, 1.0);
}

calibration_lookup look_up(const calibration_table& t, double u, double z, double kmax, vec3f view_dir,
                           vec3f sun_dir) {
    calibration_lookup r;
    const size_t D = t.directions.size(), F = t.footprints.size(), T = t.type_count;
    const std::vector<double> wv = direction_weights(t.directions, view_dir);
    const std::vector<double> ws = direction_weights(t.directions, sun_dir);
    size_t smaller, larger;
    double w;
    r.clamped_u = u < t.levels.back();
    level_bracket(t, u, smaller, larger, w);
    auto per_level = [&](auto&& value) { return (1 - w) * value(smaller) + w * value(larger); };
    auto over_view = [&](size_t stride_base, const std::vector<float>& a) {
        double s = 0;
        for (size_t d = 0; d < D; ++d) s += wv[d] * a[stride_base + d];
        return s;
    };
    r.area_factor = std::exp(per_level([&](size_t l) {
        double s = 0;
        for (size_t d = 0; d < D; ++d) s += wv[d] * std::log(double(t.area_factor[l * D + d]));
        return s;
    }));
    if (u >= 1) r.area_factor = 1;
    // k at footprint z: linear in log-log between footprints; beyond the
    // largest, k grows as z^2 (a pixel's area in elements); below the
    // smallest, as measured there.
    std::vector<double> log_f(F);
    for (size_t f = 0; f < F; ++f) log_f[f] = std::log(double(t.footprints[f]));
    auto k_at = [&](size_t l, const std::vector<float>& counts) {
        auto k_of = [&](size_t f) { return std::max(1e-6, over_view((l * F + f) * D, counts)); };
        double zz = std::max(z, 1e-9);
        if (zz > t.footprints.back()) return k_of(F - 1) * (zz / t.footprints.back()) * (zz / t.footprints.back());
        size_t fi;
        double fw;
        bracket(log_f, std::log(zz), fi, fw);
        if (F < 2) return k_of(0);
        return std::exp((1 - fw) * std::log(k_of(fi)) + fw * std::log(k_of(fi + 1)));
    };
    r.k_unpruned = k_at(0, t.k);
    r.k_pruned = std::exp(per_level([&](size_t l) { return std::log(k_at(l, t.k)); }));
    r.k_effective_unpruned = k_at(0, t.k_effective);
    r.k_effective_pruned = std::exp(per_level([&](size_t l) { return std::log(k_at(l, t.k_effective)); }));
    if (u >= 1) r.k_pruned = r.k_unpruned, r.k_effective_pruned = r.k_effective_unpruned;
    // A pixel's variance over its N = kmax samples: s^2 ((1 - 1/N) / k_eff + 1/N).
    const double n = std::max(1.0, kmax);
    auto variance = [&](double k_eff) { return (1 - 1 / n) / std::max(1.0, k_eff) + 1 / n; };
    r.alpha_k = std::sqrt(std::min(1.0, variance(r.k_effective_unpruned) / variance(r.k_effective_pruned)));
    r.alpha = r.alpha_k;
    // The measured detail at footprint z, like k in log-log between
    // footprints; past the largest it falls as 1 / z^2 (a pixel averages z^2
    // times more of the object's area), below the smallest it is as there.
    // Its coverage share (flat over whole) is linear in log z and log u.
    struct detail_parts {
        double whole = 0, colour = 0, flat_share = 0;  // whole 0: not measured
    };
    if (!t.detail.empty()) {
        // Over the directions that measured it (0: too few pixel pairs there).
        auto detail_at = [&](size_t l) {
            auto of = [&](size_t f) {
                double whole = 0, colour = 0, flat = 0, weight = 0;
                for (size_t d = 0; d < D; ++d) {
                    const size_t i = (l * F + f) * D + d;
                    if (!(t.detail[i] > 0)) continue;
                    whole += wv[d] * t.detail[i], colour += wv[d] * t.detail_colour[i];
                    flat += wv[d] * t.detail_flat[i], weight += wv[d];
                }
                detail_parts p;
                if (weight > 0.5)  // most of the kernel measured it
                    p.whole = whole / weight, p.colour = colour / weight, p.flat_share = flat / whole;
                return p;
            };
            const double zz = std::max(z, 1e-9);
            if (zz > t.footprints.back()) {
                detail_parts p = of(F - 1);
                const double fall = std::pow(t.footprints.back() / zz, 2);
                p.whole *= fall, p.colour *= fall;
                return p;
            }
            size_t fi;
            double fw;
            bracket(log_f, std::log(zz), fi, fw);
            if (F < 2) return of(0);
            const detail_parts a = of(fi), b = of(fi + 1);
            detail_parts p;
            if (!(a.whole > 0 && b.whole > 0)) return p;
            auto log_lerp = [](double x, double y, double at) {
                return x > 0 && y > 0 ? std::exp((1 - at) * std::log(x) + at * std::log(y)) : (1 - at) * x + at * y;
            };
            p.whole = log_lerp(a.whole, b.whole, fw), p.colour = log_lerp(a.colour, b.colour, fw);
            p.flat_share = (1 - fw) * a.flat_share + fw * b.flat_share;
            return p;
        };
        const detail_parts unpruned = detail_at(0), small = detail_at(smaller), large = detail_at(larger);
        detail_parts pruned;
        if (small.whole > 0 && large.whole > 0) {
            pruned.whole = std::exp((1 - w) * std::log(small.whole) + w * std::log(large.whole));
            pruned.colour = small.colour > 0 && large.colour > 0
                                ? std::exp((1 - w) * std::log(small.colour) + w * std::log(large.colour))
                                : (1 - w) * small.colour + w * large.colour;
            pruned.flat_share = (1 - w) * small.flat_share + w * large.flat_share;
        }
        if (u >= 1) pruned = unpruned;
        r.detail_unpruned = unpruned.whole;
        r.detail_pruned = pruned.whole;
        if (r.detail_unpruned > 0 && r.detail_pruned > 0) {
            r.detail_pruned_flat = pruned.flat_share * pruned.whole;
            r.detail_pruned_colour = pruned.colour;
            r.alpha = alpha_for_detail(r.detail_unpruned, r.detail_pruned, r.detail_pruned_flat, r.detail_pruned_colour);
            r.alpha_from_detail = true;
        }
    }
    r.albedo_unpruned.resize(T), r.albedo_pruned.resize(T);
    r.sunlit_unpruned.resize(T), r.sunlit_pruned.resize(T);
    for (size_t type = 0; type < T; ++type) {
        auto albedo_at = [&](size_t l, int c) {
            double s = 0, share = 0;
            for (size_t d = 0; d < D; ++d) {
                double h = wv[d] * t.hit_share[(l * T + type) * D + d];
                s += h * t.albedo[((l * T + type) * D + d) * 3 + c];
                share += h;
            }
            return share > 0 ? s / share : 0.0;
        };
        auto sunlit_at = [&](size_t l) {
            double s = 0, share = 0;
            for (size_t d = 0; d < D; ++d) {
                double h = wv[d] * t.hit_share[(l * T + type) * D + d];
                if (!(h > 0)) continue;
                double lit = 0;
                for (size_t j = 0; j < D; ++j) lit += ws[j] * t.sunlit[((l * T + type) * D + d) * D + j];
                s += h * lit;
                share += h;
            }
            return share > 0 ? s / share : 0.0;
        };
        r.albedo_unpruned[type] = {float(albedo_at(0, 0)), float(albedo_at(0, 1)), float(albedo_at(0, 2))};
        r.albedo_pruned[type] = {float(per_level([&](size_t l) { return albedo_at(l, 0); })),
                                 float(per_level([&](size_t l) { return albedo_at(l, 1); })),
                                 float(per_level([&](size_t l) { return albedo_at(l, 2); }))};
        r.sunlit_unpruned[type] = sunlit_at(0);
        r.sunlit_pruned[type] = per_level(sunlit_at);
        if (u >= 1) r.albedo_pruned[type] = r.albedo_unpruned[type], r.sunlit_pruned[type] = r.sunlit_unpruned[type];
    }
    return r;
}

void apply_calibration(prune_plan& plan, const calibration_table& table, const prune_params& params) {
    const double u = plan.region.u;
    if (u >= 1) return;
    const calibration_lookup look = look_up(table, u, plan.z, params.kmax, {}, {});
    if (params.area)
        for (double& f : plan.type_factor) f *= look.area_factor;
    if (params.contrast) plan.alpha = look.alpha;
    plan.k = look.k_unpruned;
    if (params.light.bake) plan.type_shading = shading_ratio(table, u, params.light);
}

std::vector<vec3f> shading_ratio(const calibration_table& table, double u, const export_light& light) {
    // The sunlit fractions depend on neither the footprint nor kmax.
    const calibration_lookup all_suns = look_up(table, u, 1, 1, {}, {});
    const bool sun = length(light.sun_dir) > 0;
    const calibration_lookup toward = sun ? look_up(table, u, 1, 1, {}, normalize(light.sun_dir)) : all_suns;
    std::vector<vec3f> ratio(table.type_count, {1, 1, 1});
    for (size_t t = 0; t < ratio.size(); ++t) {
        const double ao_unpruned = 4 * all_suns.sunlit_unpruned[t], ao_pruned = 4 * all_suns.sunlit_pruned[t];
        auto channel = [&](float sky, float sun_color) {
            const double unpruned = sun ? sky * ao_unpruned + sun_color * toward.sunlit_unpruned[t] : ao_unpruned;
            const double pruned = sun ? sky * ao_pruned + sun_color * toward.sunlit_pruned[t] : ao_pruned;
            return unpruned > 0 && pruned > 0 ? float(unpruned / pruned) : 1.0f;
        };
        ratio[t] = {channel(light.sky.x, light.sun_color.x), channel(light.sky.y, light.sun_color.y),
                    channel(light.sky.z, light.sun_color.z)};
    }
    return ratio;
}

}  // namespace sprune
