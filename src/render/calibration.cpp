// The calibration math of render()'s pre-passes (calibration.h).
#include "calibration.h"

#include "sprune/calibration_table.h"

#include <algorithm>
#include <cmath>

namespace sprune::render_detail {

double coverage_of(const image& img) {
    double sum = 0;
    for (size_t p = 3; p < img.rgba.size(); p += 4) sum += img.rgba[p];
    return img.rgba.empty() ? 0.0 : sum / double(img.rgba.size() / 4);
}

double hit_sum(const float* px, double background_y) {
    return luminance({px[0], px[1], px[2]}) - background_y * (1 - px[3]);
}

double mean_hit_luminance(const image& img, double background_y) {
    double y = 0, a = 0;
    for (size_t p = 0; p + 3 < img.rgba.size(); p += 4) y += hit_sum(&img.rgba[p], background_y), a += img.rgba[p + 3];
    return a > 0 ? y / a : 0.0;
}

noise_curve pixel_noise(const image& ref, const image& test, double background_y, bool dense) {
    double m_ref = mean_hit_luminance(ref, background_y), m_test = mean_hit_luminance(test, background_y);
    noise_curve c;
    double n = 0;
    auto parts = [&](const float* px, double& a_part, double& b_part) {
        double a = px[3], y = a > 0 ? hit_sum(px, background_y) / a : 0.0;
        a_part = a * m_ref;
        b_part = a * (y - m_test);
    };
    auto pair = [&](int x0, int y0, int x1, int y1) {
        if (ref.pixel(x0, y0)[3] < 1 || ref.pixel(x1, y1)[3] < 1) return;
        double a0, b0, a1, b1;
        parts(test.pixel(x0, y0), a0, b0);
        parts(test.pixel(x1, y1), a1, b1);
        double da = a0 - a1, db = b0 - b1;
        c.aa += da * da, c.ab += da * db, c.bb += db * db;
        n += 1;
    };
    for (int y = 0; y < ref.height; ++y)
        for (int x = 0; x + 1 < ref.width; x += dense ? 1 : 2) {
            pair(x, y, x + 1, y);
            if (dense && y + 1 < ref.height) pair(x, y, x, y + 1);
        }
    if (n > 0) c.aa /= n, c.ab /= n, c.bb /= n;
    c.pairs = n;
    return c;
}

double solve_area_factor(const image& reference, const image& trial, int samples) {
    // A pixel every one of its N samples hit is covered by more than the
    // samples can tell: taken as 1 - 1/(2N), half a sample short, in both
    // images. As 1 it would not move with f at all, and where such pixels
    // alone held more than the target the solve ran to the bracket's floor
    // (elements shrunk to nothing, the image left black).
    const double most = 1 - 0.5 / std::max(1, samples);
    auto coverage = [&](float c) { return std::min(double(c), most); };
    double target = 0;
    for (size_t p = 3; p < reference.rgba.size(); p += 4) target += coverage(reference.rgba[p]);
    auto covered = [&](double f) {
        double sum = 0;
        for (size_t p = 3; p < trial.rgba.size(); p += 4) sum += 1 - std::pow(1 - coverage(trial.rgba[p]), f);
        return sum;
    };
    if (!(target > 0 && covered(1) > 0)) return 1;
    // covered(f) increases with f: bisection on a wide bracket, or
    // the bracket's end where the target lies beyond it.
    double lo = 1e-3, hi = 1e3;
    if (covered(lo) >= target) return lo;
    if (covered(hi) <= target) return hi;
    for (int i = 0; i < 80; ++i) {
        double mid = std::sqrt(lo * hi);
        (covered(mid) < target ? lo : hi) = mid;
    }
    return std::sqrt(lo * hi);
}

table_means shaded_means(const calibration_lookup& look, vec3f sky, vec3f sun_color) {
    table_means m;
    for (size_t t = 0; t < look.albedo_unpruned.size(); ++t) {
        m.unpruned.push_back(mul(look.albedo_unpruned[t], sky + sun_color * float(look.sunlit_unpruned[t])));
        m.pruned.push_back(mul(look.albedo_pruned[t], sky + sun_color * float(look.sunlit_pruned[t])));
        m.known.push_back(luminance(look.albedo_unpruned[t]) > 0 && luminance(look.albedo_pruned[t]) > 0);
    }
    return m;
}

double secant_step(double target, double before, double after, double factor, double bound) {
    if (!(target > 0 && before > 0 && after > 0 && factor > 0) || factor == 1) return 1;
    const double slope = std::log(after / before) / std::log(factor);
    if (!(slope > 0.05)) return 1;
    return std::clamp(std::exp(std::log(target / after) / slope), 1 / bound, bound);
}

double solve_alpha(const noise_curve& now, double target) {
    // now.at(alpha) = flat + (whole - flat - colour) alpha + colour alpha^2.
    return alpha_for_detail(target, now.at(1), 0.5 * now.aa, 0.5 * now.bb);
}

}  // namespace sprune::render_detail
