// Image metrics: luminance statistics, the detail (high-pass) contrast over
// an eroded mask, RMSE, PSNR and SSIM. All arithmetic in double; the images
// are small enough (a few megapixels) that direct loops suffice.
#include "sprune/render/metrics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>

namespace sprune {

namespace {

constexpr double nan_value = std::numeric_limits<double>::quiet_NaN();

void require_same_size(int w1, int h1, int w2, int h2, const char* what) {
    if (w1 != w2 || h1 != h2)
        throw error(std::string(what) + ": sizes differ (" + std::to_string(w1) + "x" +
                    std::to_string(h1) + " versus " + std::to_string(w2) + "x" +
                    std::to_string(h2) + ")");
}

// A ratio of spreads or means: NaN when the reference one is not positive.
double ratio(double test, double ref) { return ref > 0 ? test / ref : nan_value; }

// Wang et al.'s window: an 11-tap Gaussian, sigma 1.5, normalised to sum 1.
// The 2-D window is the outer product of this with itself, so it sums to 1 too.
constexpr int ssim_window = 11;
std::array<double, ssim_window> ssim_weights() {
    std::array<double, ssim_window> w{};
    const double sigma = 1.5;
    double sum = 0;
    for (int i = 0; i < ssim_window; ++i) {
        double d = i - ssim_window / 2;
        w[i] = std::exp(-d * d / (2 * sigma * sigma));
        sum += w[i];
    }
    for (double& v : w) v /= sum;
    return w;
}

// Gaussian-weighted mean over every valid window position: the output is
// (width - 10) x (height - 10). Separable: rows, then columns.
plane window_mean(const plane& p, const std::array<double, ssim_window>& w) {
    int out_w = p.width - (ssim_window - 1), out_h = p.height - (ssim_window - 1);
    plane rows(out_w, p.height);
    for (int y = 0; y < p.height; ++y)
        for (int x = 0; x < out_w; ++x) {
            double s = 0;
            for (int i = 0; i < ssim_window; ++i) s += w[i] * p.at(x + i, y);
            rows.at(x, y) = s;
        }
    plane out(out_w, out_h);
    for (int y = 0; y < out_h; ++y)
        for (int x = 0; x < out_w; ++x) {
            double s = 0;
            for (int i = 0; i < ssim_window; ++i) s += w[i] * rows.at(x, y + i);
            out.at(x, y) = s;
        }
    return out;
}

}  // namespace

uint64_t pixel_mask::count() const {
    return uint64_t(std::count_if(inside.begin(), inside.end(), [](uint8_t v) { return v != 0; }));
}

plane luminance_plane(const image& img) {
    plane y(img.width, img.height);
    for (size_t i = 0; i < y.values.size(); ++i) {
        const float* c = &img.rgba[4 * i];
        y.values[i] = 0.2126 * double(c[0]) + 0.7152 * double(c[1]) + 0.0722 * double(c[2]);
    }
    return y;
}

plane box_blur3(const plane& p) {
    plane out(p.width, p.height);
    for (int y = 0; y < p.height; ++y)
        for (int x = 0; x < p.width; ++x) {
            double sum = 0;
            int count = 0;
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx) {
                    int nx = x + dx, ny = y + dy;
                    if (nx < 0 || ny < 0 || nx >= p.width || ny >= p.height) continue;
                    sum += p.at(nx, ny);
                    ++count;
                }
            out.at(x, y) = sum / count;
        }
    return out;
}

plane high_pass(const plane& p) {
    plane blurred = box_blur3(p);
    for (size_t i = 0; i < blurred.values.size(); ++i)
        blurred.values[i] = p.values[i] - blurred.values[i];
    return blurred;
}

pixel_mask coverage_mask(const image& img, float threshold) {
    pixel_mask m(img.width, img.height);
    for (size_t i = 0; i < m.inside.size(); ++i)
        m.inside[i] = img.rgba[4 * i + 3] > threshold ? 1 : 0;
    return m;
}

pixel_mask erode(const pixel_mask& mask, int radius) {
    if (radius <= 0) return mask;
    pixel_mask out(mask.width, mask.height);
    for (int y = radius; y < mask.height - radius; ++y)
        for (int x = radius; x < mask.width - radius; ++x) {
            bool all = true;
            for (int dy = -radius; dy <= radius && all; ++dy)
                for (int dx = -radius; dx <= radius && all; ++dx) all = mask.at(x + dx, y + dy);
            out.inside[size_t(y) * size_t(mask.width) + size_t(x)] = all ? 1 : 0;
        }
    return out;
}

double mean_of(const plane& p) {
    if (p.values.empty()) return nan_value;
    double sum = 0;
    for (double v : p.values) sum += v;
    return sum / double(p.values.size());
}

double masked_stddev(const plane& p, const pixel_mask& mask) {
    require_same_size(p.width, p.height, mask.width, mask.height, "masked_stddev");
    double sum = 0;
    uint64_t n = 0;
    for (size_t i = 0; i < p.values.size(); ++i)
        if (mask.inside[i]) {
            sum += p.values[i];
            ++n;
        }
    if (n == 0) return nan_value;
    double mean = sum / double(n), squares = 0;
    for (size_t i = 0; i < p.values.size(); ++i)
        if (mask.inside[i]) squares += (p.values[i] - mean) * (p.values[i] - mean);
    return std::sqrt(squares / double(n));
}

double rms_difference(const plane& a, const plane& b) {
    require_same_size(a.width, a.height, b.width, b.height, "rms_difference");
    if (a.values.empty()) return nan_value;
    double squares = 0;
    for (size_t i = 0; i < a.values.size(); ++i)
        squares += (a.values[i] - b.values[i]) * (a.values[i] - b.values[i]);
    return std::sqrt(squares / double(a.values.size()));
}

double ssim_index(const plane& a, const plane& b, double peak) {
    require_same_size(a.width, a.height, b.width, b.height, "ssim_index");
    if (a.width < ssim_window || a.height < ssim_window || !(peak > 0) || !std::isfinite(peak))
        return nan_value;
    const double c1 = (0.01 * peak) * (0.01 * peak), c2 = (0.03 * peak) * (0.03 * peak);
    auto w = ssim_weights();
    plane aa(a.width, a.height), bb(a.width, a.height), ab(a.width, a.height);
    for (size_t i = 0; i < a.values.size(); ++i) {
        aa.values[i] = a.values[i] * a.values[i];
        bb.values[i] = b.values[i] * b.values[i];
        ab.values[i] = a.values[i] * b.values[i];
    }
    plane mu_a = window_mean(a, w), mu_b = window_mean(b, w);
    plane e_aa = window_mean(aa, w), e_bb = window_mean(bb, w), e_ab = window_mean(ab, w);
    double sum = 0;
    for (size_t i = 0; i < mu_a.values.size(); ++i) {
        double ma = mu_a.values[i], mb = mu_b.values[i];
        double var_a = e_aa.values[i] - ma * ma, var_b = e_bb.values[i] - mb * mb;
        double cov = e_ab.values[i] - ma * mb;
        // Written so that swapping a and b gives the same bits.
        double num = (2 * (ma * mb) + c1) * (2 * cov + c2);
        double den = (ma * ma + mb * mb + c1) * (var_a + var_b + c2);
        sum += num / den;
    }
    return sum / double(mu_a.values.size());
}

image_metrics compare_images(const image& ref, const image& test) {
    auto check = [](const image& img, const char* which) {
        if (img.width <= 0 || img.height <= 0) throw error(std::string(which) + " image is empty");
        if (img.rgba.size() != size_t(4) * size_t(img.width) * size_t(img.height))
            throw error(std::string(which) + " image: pixel data does not match its size");
    };
    check(ref, "reference");
    check(test, "test");
    if (ref.width != test.width || ref.height != test.height)
        throw error("image sizes differ: reference " + std::to_string(ref.width) + "x" +
                    std::to_string(ref.height) + ", test " + std::to_string(test.width) + "x" +
                    std::to_string(test.height));

    image_metrics m;
    m.width = ref.width;
    m.height = ref.height;
    plane y_ref = luminance_plane(ref), y_test = luminance_plane(test);

    m.ref_mean_y = mean_of(y_ref);
    m.test_mean_y = mean_of(y_test);
    m.mean_rel_error =
        m.ref_mean_y > 0 ? std::fabs(m.test_mean_y - m.ref_mean_y) / m.ref_mean_y : nan_value;

    pixel_mask mask = coverage_mask(ref);
    m.mask_pixels = mask.count();
    m.ref_std_y = masked_stddev(y_ref, mask);
    m.test_std_y = masked_stddev(y_test, mask);
    m.contrast_ratio = ratio(m.test_std_y, m.ref_std_y);

    pixel_mask detail_mask = erode(mask, 2);
    m.detail_mask_pixels = detail_mask.count();
    m.ref_detail_std = masked_stddev(high_pass(y_ref), detail_mask);
    m.test_detail_std = masked_stddev(high_pass(y_test), detail_mask);
    m.detail_contrast_ratio = ratio(m.test_detail_std, m.ref_detail_std);

    // fmax skips NaN pixels; with NaN in the images the other metrics are NaN anyway.
    m.peak_y = -std::numeric_limits<double>::infinity();
    for (double v : y_ref.values) m.peak_y = std::fmax(m.peak_y, v);
    m.rmse = rms_difference(y_ref, y_test);
    if (m.rmse == 0)
        m.psnr = std::numeric_limits<double>::infinity();
    else if (m.peak_y > 0)
        m.psnr = 20 * std::log10(m.peak_y / m.rmse);
    else
        m.psnr = nan_value;
    m.ssim = ssim_index(y_ref, y_test, m.peak_y);
    return m;
}

}  // namespace sprune
