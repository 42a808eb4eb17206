// The image metrics on images whose answers are known, the image files'
// round trip, and `sprune compare` end to end.
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>

#include "cli_util.h"
#include "sprune/render/image.h"
#include "sprune/render/metrics.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

// A grey image: R = G = B = value(x, y), alpha = coverage(x, y).
image grey(
    int w, int h, const std::function<float(int, int)>& value,
    const std::function<float(int, int)>& coverage = [](int, int) { return 1.0f; }) {
    image img(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = img.pixel(x, y);
            p[0] = p[1] = p[2] = value(x, y);
            p[3] = coverage(x, y);
        }
    return img;
}

// A render-like image: a disc of coloured texture (alpha 1) on black
// (alpha 0). Every channel value is a multiple of 1/256 in [1/8, 7/8], so
// the offsets of 1/16 below are exact in float.
image textured_disc(int w, int h, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> level(32, 224);
    image img(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* p = img.pixel(x, y);
            double dx = x - (w - 1) / 2.0, dy = y - (h - 1) / 2.0;
            bool inside = dx * dx + dy * dy <= 0.16 * w * h;
            for (int c = 0; c < 3; ++c) p[c] = inside ? float(level(rng)) / 256.0f : 0.0f;
            p[3] = inside ? 1.0f : 0.0f;
        }
    return img;
}

// RGB through f, alpha unchanged.
image map_rgb(const image& img, const std::function<float(float)>& f) {
    image out = img;
    for (size_t i = 0; i < out.rgba.size(); ++i)
        if (i % 4 != 3) out.rgba[i] = f(out.rgba[i]);
    return out;
}

pixel_mask mask_from_rows(const std::vector<std::string>& rows) {
    pixel_mask m(int(rows[0].size()), int(rows.size()));
    for (int y = 0; y < m.height; ++y)
        for (int x = 0; x < m.width; ++x)
            m.inside[size_t(y) * size_t(m.width) + size_t(x)] = rows[size_t(y)][size_t(x)] == '#';
    return m;
}

std::vector<std::string> rows_of(const pixel_mask& m) {
    std::vector<std::string> rows;
    for (int y = 0; y < m.height; ++y) {
        std::string r;
        for (int x = 0; x < m.width; ++x) r += m.at(x, y) ? '#' : '.';
        rows.push_back(r);
    }
    return rows;
}

// SSIM straight from Wang et al.'s definition: the 2-D window summed
// directly at each valid position, no separability. An independent check of
// ssim_index's separable filtering and its window placement.
double ssim_direct(const plane& a, const plane& b, double peak) {
    double g[11][11], total = 0;
    for (int j = 0; j < 11; ++j)
        for (int i = 0; i < 11; ++i)
            total += g[j][i] = std::exp(-((i - 5) * (i - 5) + (j - 5) * (j - 5)) / 4.5);
    double c1 = std::pow(0.01 * peak, 2), c2 = std::pow(0.03 * peak, 2), sum = 0;
    int n = 0;
    for (int y = 0; y + 11 <= a.height; ++y)
        for (int x = 0; x + 11 <= a.width; ++x, ++n) {
            double ma = 0, mb = 0;
            for (int j = 0; j < 11; ++j)
                for (int i = 0; i < 11; ++i) {
                    ma += g[j][i] / total * a.at(x + i, y + j);
                    mb += g[j][i] / total * b.at(x + i, y + j);
                }
            double va = 0, vb = 0, cov = 0;
            for (int j = 0; j < 11; ++j)
                for (int i = 0; i < 11; ++i) {
                    double w = g[j][i] / total, da = a.at(x + i, y + j) - ma,
                           db = b.at(x + i, y + j) - mb;
                    va += w * da * da;
                    vb += w * db * db;
                    cov += w * da * db;
                }
            sum +=
                (2 * ma * mb + c1) * (2 * cov + c2) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
        }
    return sum / n;
}

}  // namespace

TEST(Metrics, LuminanceOfPrimaries) {
    image img(3, 1);
    img.pixel(0, 0)[0] = 1;
    img.pixel(1, 0)[1] = 1;
    img.pixel(2, 0)[2] = 2;
    img.pixel(2, 0)[3] = 0;  // alpha does not enter Y
    plane y = luminance_plane(img);
    EXPECT_DOUBLE_EQ(y.at(0, 0), 0.2126);
    EXPECT_DOUBLE_EQ(y.at(1, 0), 0.7152);
    EXPECT_DOUBLE_EQ(y.at(2, 0), 2 * 0.0722);
}

TEST(Metrics, MaskIsAlphaAboveOneHalf) {
    const float alphas[] = {0.0f, 0.25f, 0.5f, 0.50001f, 0.75f, 1.0f};
    image img = grey(
        6, 1, [](int, int) { return 0.5f; }, [&](int x, int) { return alphas[x]; });
    EXPECT_EQ(rows_of(coverage_mask(img)), std::vector<std::string>{"...###"});
    EXPECT_EQ(coverage_mask(img).count(), 3u);
}

TEST(Metrics, BoxBlurByHand) {
    plane p(3, 3);
    for (int i = 0; i < 9; ++i) p.values[size_t(i)] = i + 1;  // rows 1 2 3 / 4 5 6 / 7 8 9
    plane b = box_blur3(p);
    // Corners average 4 pixels, edges 6, the centre 9: e.g. (0,0) = (1+2+4+5)/4.
    const double expected[9] = {3, 3.5, 4, 4.5, 5, 5.5, 6, 6.5, 7};
    for (int i = 0; i < 9; ++i) EXPECT_DOUBLE_EQ(b.values[size_t(i)], expected[i]) << i;

    plane impulse(4, 3);
    impulse.at(0, 0) = 1;
    plane bi = box_blur3(impulse);
    EXPECT_DOUBLE_EQ(bi.at(0, 0), 1.0 / 4);
    EXPECT_DOUBLE_EQ(bi.at(1, 0), 1.0 / 6);
    EXPECT_DOUBLE_EQ(bi.at(0, 1), 1.0 / 6);
    EXPECT_DOUBLE_EQ(bi.at(1, 1), 1.0 / 9);
    for (int y = 0; y < 3; ++y)
        for (int x = 2; x < 4; ++x) EXPECT_EQ(bi.at(x, y), 0.0);
    EXPECT_EQ(bi.at(0, 2), 0.0);
}

TEST(Metrics, HighPassByHand) {
    // A 0/1 checkerboard: an interior 1 has 4 zero edge-neighbours and 4
    // one corner-neighbours, so its blur is 5/9 and its high pass 4/9.
    plane p(6, 6);
    for (int y = 0; y < 6; ++y)
        for (int x = 0; x < 6; ++x) p.at(x, y) = (x + y) % 2 == 0 ? 1 : 0;
    plane h = high_pass(p);
    EXPECT_NEAR(h.at(2, 2), 4.0 / 9, 1e-15);
    EXPECT_NEAR(h.at(3, 2), -4.0 / 9, 1e-15);
    // Corner (0,0) = 1 with neighbours 0, 0, 1: blur 2/4, high pass 1/2.
    EXPECT_NEAR(h.at(0, 0), 0.5, 1e-15);
    // A constant has no high pass, borders included.
    plane flat = high_pass(plane(5, 4, 0.3));
    for (double v : flat.values) EXPECT_NEAR(v, 0.0, 1e-16);
}

TEST(Metrics, ErosionByHand) {
    pixel_mask full = mask_from_rows(
        {"#######", "#######", "#######", "#######", "#######", "#######", "#######"});
    // Outside the image counts as outside: a full 7x7 keeps its central 3x3.
    EXPECT_EQ(rows_of(erode(full, 2)),
              (std::vector<std::string>{".......", ".......", "..###..", "..###..", "..###..",
                                        ".......", "......."}));
    // A hole at (2,2) removes every pixel within Chebyshev distance 2 of it.
    pixel_mask holed = mask_from_rows({"##########", "##########", "##.#######", "##########",
                                       "##########", "##########", "##########", "##########"});
    pixel_mask e = erode(holed, 2);
    EXPECT_EQ(rows_of(e),
              (std::vector<std::string>{"..........", "..........", ".....###..", ".....###..",
                                        ".....###..", "..######..", "..........", ".........."}));
    EXPECT_EQ(e.count(), 15u);
    // Radius 0 changes nothing; radius 1 on a notched shape.
    EXPECT_EQ(rows_of(erode(holed, 0)), rows_of(holed));
    pixel_mask notched = mask_from_rows({"####..", "####..", "######", "######", "######"});
    EXPECT_EQ(rows_of(erode(notched, 1)),
              (std::vector<std::string>{"......", ".##...", ".##...", ".####.", "......"}));
}

TEST(Metrics, MaskedStddevByHand) {
    plane p(4, 1);
    p.values = {1, 3, 100, -7};
    pixel_mask m = mask_from_rows({"##.."});
    EXPECT_DOUBLE_EQ(masked_stddev(p, m), 1.0);  // population: values 1 and 3
    EXPECT_TRUE(std::isnan(masked_stddev(p, pixel_mask(4, 1))));
    EXPECT_THROW(masked_stddev(p, pixel_mask(3, 1)), error);
}

TEST(Metrics, IdenticalImages) {
    image ref = textured_disc(40, 32, 1);
    image_metrics m = compare_images(ref, ref);
    EXPECT_EQ(m.mean_rel_error, 0.0);
    EXPECT_EQ(m.contrast_ratio, 1.0);
    EXPECT_EQ(m.detail_contrast_ratio, 1.0);
    EXPECT_EQ(m.rmse, 0.0);
    EXPECT_TRUE(std::isinf(m.psnr) && m.psnr > 0);
    // SSIM's numerator and denominator are then the same expression: exactly 1.
    EXPECT_EQ(m.ssim, 1.0);
    EXPECT_EQ(m.width, 40);
    EXPECT_EQ(m.height, 32);
    EXPECT_GT(m.mask_pixels, m.detail_mask_pixels);
    EXPECT_GT(m.detail_mask_pixels, 100u);
    EXPECT_EQ(m.mask_pixels, coverage_mask(ref).count());
}

// Scaling every RGB value by 1.1 scales Y, its spread and its high pass by
// 1.1. Each stored float is rounded (relative error <= 2^-24 = 6e-8), so the
// ratios hold to about 1e-7; 1e-6 leaves room for the sums.
TEST(Metrics, ScaledBy1_1) {
    image ref = textured_disc(48, 40, 2);
    image_metrics m = compare_images(ref, map_rgb(ref, [](float v) { return v * 1.1f; }));
    EXPECT_NEAR(m.mean_rel_error, 0.1, 1e-6);
    EXPECT_NEAR(m.contrast_ratio, 1.1, 1e-6);
    EXPECT_NEAR(m.detail_contrast_ratio, 1.1, 1e-6);
    EXPECT_NEAR(m.test_mean_y / m.ref_mean_y, 1.1, 1e-6);
    EXPECT_LT(m.ssim, 1.0);
    EXPECT_GT(m.ssim, 0.9);  // a 10% gain is a small luminance change
    // The difference is 0.1 Y, so rmse = 0.1 sqrt(mean Y^2) of the reference.
    plane y = luminance_plane(ref);
    double squares = 0;
    for (double v : y.values) squares += v * v;
    EXPECT_NEAR(m.rmse, 0.1 * std::sqrt(squares / double(y.values.size())), 1e-6);
}

// Adding 1/16 to RGB adds 1/16 to Y (the weights sum to 1), leaves every
// spread alone and shifts the mean by 1/16. The values are multiples of
// 1/256, so the additions are exact and only double rounding remains.
TEST(Metrics, ConstantOffset) {
    image ref = textured_disc(48, 40, 3);
    const double offset = 1.0 / 16;
    image_metrics m = compare_images(ref, map_rgb(ref, [&](float v) { return v + float(offset); }));
    EXPECT_NEAR(m.contrast_ratio, 1.0, 1e-12);
    EXPECT_NEAR(m.detail_contrast_ratio, 1.0, 1e-12);
    EXPECT_NEAR(m.mean_rel_error, offset / m.ref_mean_y, 1e-12);
    EXPECT_NEAR(m.rmse, offset, 1e-12);
    EXPECT_NEAR(m.psnr, 20 * std::log10(m.peak_y / offset), 1e-9);
}

// A checkerboard against its flat mean: the same mean, no contrast, no detail.
TEST(Metrics, CheckerboardAgainstItsMean) {
    image ref = grey(16, 12, [](int x, int y) { return (x + y) % 2 ? 0.75f : 0.25f; });
    image flat = grey(16, 12, [](int, int) { return 0.5f; });
    image_metrics m = compare_images(ref, flat);
    EXPECT_EQ(m.mean_rel_error, 0.0);
    EXPECT_EQ(m.contrast_ratio, 0.0);
    EXPECT_EQ(m.detail_contrast_ratio, 0.0);
    EXPECT_EQ(m.mask_pixels, 16u * 12u);
    EXPECT_EQ(m.detail_mask_pixels, 12u * 8u);
    EXPECT_NEAR(m.ref_std_y, 0.25, 1e-12);
    EXPECT_NEAR(m.rmse, 0.25, 1e-12);
    EXPECT_NEAR(m.psnr, 20 * std::log10(0.75 / 0.25), 1e-9);
}

TEST(Metrics, SsimAgainstNoisyCopies) {
    image ref = textured_disc(40, 36, 4);
    plane a = luminance_plane(ref);
    std::mt19937 rng(9);
    std::normal_distribution<double> noise(0, 1);
    double previous = 1.0;
    for (double sigma : {0.01, 0.05, 0.2}) {
        plane b = a;
        for (double& v : b.values) v += sigma * noise(rng);
        double ab = ssim_index(a, b, 1.0), ba = ssim_index(b, a, 1.0);
        EXPECT_LT(ab, previous) << sigma;  // more noise, less similar
        EXPECT_GT(ab, -1.0);
        EXPECT_EQ(ab, ba);  // symmetric to the bit, by how the formula is written
        // Same as the direct 2-D definition; both sum ~30 x 26 windows of
        // 121 terms in double, so they agree to far better than 1e-12.
        EXPECT_NEAR(ab, ssim_direct(a, b, 1.0), 1e-12) << sigma;
        previous = ab;
    }
}

// Two constants c1, c2: no variance, so SSIM = (2 c1 c2 + C1) / (c1^2 + c2^2 + C1).
TEST(Metrics, SsimOfConstants) {
    plane a(14, 12, 0.2), b(14, 12, 0.6);
    double peak = 1.0, c1 = 1e-4;
    double expected = (2 * 0.2 * 0.6 + c1) / (0.2 * 0.2 + 0.6 * 0.6 + c1);
    // The window weights sum to 1 up to rounding, so the means are exact to ~1e-16.
    EXPECT_NEAR(ssim_index(a, b, peak), expected, 1e-12);
    EXPECT_TRUE(
        std::isnan(ssim_index(plane(10, 20, 1), plane(10, 20, 1), 1)));  // narrower than the window
    EXPECT_TRUE(std::isnan(ssim_index(a, b, 0)));
    EXPECT_TRUE(std::isnan(ssim_index(a, b, NAN)));
}

// A reference without contrast or brightness gives undefined ratios, not a crash.
TEST(Metrics, UndefinedRatiosAreNaN) {
    image flat = grey(20, 20, [](int, int) { return 0.5f; });
    image_metrics m = compare_images(flat, textured_disc(20, 20, 5));
    EXPECT_TRUE(std::isnan(m.contrast_ratio));
    EXPECT_TRUE(std::isnan(m.detail_contrast_ratio));
    EXPECT_FALSE(std::isnan(m.mean_rel_error));

    image black = grey(
        20, 20, [](int, int) { return 0.0f; }, [](int, int) { return 0.0f; });
    m = compare_images(black, textured_disc(20, 20, 6));
    EXPECT_TRUE(std::isnan(m.mean_rel_error));
    EXPECT_TRUE(std::isnan(m.contrast_ratio));  // empty mask
    EXPECT_EQ(m.mask_pixels, 0u);
    EXPECT_TRUE(std::isnan(m.psnr));  // peak 0, rmse > 0
    EXPECT_TRUE(std::isnan(m.ssim));
    m = compare_images(black, black);
    EXPECT_TRUE(std::isinf(m.psnr));  // identical, even at peak 0
    EXPECT_EQ(m.rmse, 0.0);

    // Too small for a 5x5 erosion or an 11x11 window, still no crash.
    image tiny = textured_disc(4, 4, 7);
    m = compare_images(tiny, tiny);
    EXPECT_EQ(m.detail_mask_pixels, 0u);
    EXPECT_TRUE(std::isnan(m.detail_contrast_ratio));
    EXPECT_TRUE(std::isnan(m.ssim));
}

TEST(Metrics, BadSizesThrow) {
    EXPECT_THROW(compare_images(image(4, 4), image(4, 5)), error);
    EXPECT_THROW(compare_images(image(), image()), error);
    EXPECT_THROW(compare_images(image(4, 4), image()), error);
    image broken(4, 4);
    broken.rgba.resize(3);
    EXPECT_THROW(compare_images(broken, image(4, 4)), error);
}

// Transparent or opaque, an EXR gives back what was written: an opaque one's
// coverage travels in a channel that is not alpha, so that readers show the
// picture opaque and the metrics still find the object's mask.
TEST(ImageIo, ExrRoundTripIsExact) {
    temp_dir dir("metrics-exr");
    image img(7, 5);
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> value(-0.5f, 40.0f);
    for (float& v : img.rgba) v = value(rng);
    std::string path = dir / "a.exr";
    for (bool opaque : {false, true}) {
        img.opaque = opaque;
        write_image(path, img);
        image back = read_image(path);
        ASSERT_EQ(back.width, 7);
        ASSERT_EQ(back.height, 5);
        EXPECT_EQ(back.opaque, opaque);
        EXPECT_EQ(back.rgba, img.rgba);  // 32-bit float, lossless compression
        auto in = OIIO::ImageInput::open(path);
        ASSERT_TRUE(in);
        EXPECT_EQ(in->spec().alpha_channel, opaque ? -1 : 3);
        EXPECT_EQ(in->spec().channel_name(3), opaque ? "coverage" : "A");
    }
}

// PNG's alpha is unassociated: the file holds the sRGB code of colour over
// alpha (read here as stored, without OpenImageIO's association), and an
// opaque image is RGB, its coverage dropped.
TEST(ImageIo, PngHoldsUnassociatedColour) {
    temp_dir dir("metrics-png-bytes");
    image img(2, 1);
    float* edge = img.pixel(0, 0);  // associated 0.2 at coverage 0.5, stored as alpha 128
    edge[0] = edge[1] = edge[2] = 0.2f, edge[3] = 0.5f;
    float* inside = img.pixel(1, 0);
    inside[0] = 0.3f, inside[1] = 0.6f, inside[2] = 0.9f, inside[3] = 1;
    const std::string path = dir / "a.png";
    for (bool opaque : {false, true}) {
        img.opaque = opaque;
        write_image(path, img);
        OIIO::ImageSpec config;
        config.attribute("oiio:UnassociatedAlpha", 1);
        auto in = OIIO::ImageInput::open(path, &config);
        ASSERT_TRUE(in);
        const int channels = in->spec().nchannels;
        ASSERT_EQ(channels, opaque ? 3 : 4);
        EXPECT_EQ(in->spec().alpha_channel, opaque ? -1 : 3);
        std::vector<uint8_t> bytes(size_t(2 * channels));
        ASSERT_TRUE(in->read_image(0, 0, 0, channels, OIIO::TypeDesc::UINT8, bytes.data()));
        const uint8_t edge_code = linear_to_srgb8(opaque ? 0.2f : 0.2f * 255 / 128);
        for (int c = 0; c < 3; ++c) {
            EXPECT_EQ(bytes[size_t(c)], edge_code) << c;
            EXPECT_EQ(bytes[size_t(channels + c)], linear_to_srgb8(inside[c])) << c;
        }
        if (!opaque) {
            EXPECT_EQ(bytes[3], 128);
            EXPECT_EQ(bytes[7], 255);
        }
        const image back = read_image(path);
        EXPECT_EQ(back.opaque, opaque);
        EXPECT_EQ(back.pixel(0, 0)[3], opaque ? 1.0f : 128 / 255.0f);
    }
}

// PNG stores 8-bit sRGB: each channel comes back within half a code of the
// sRGB encoding of what was written (plus float slack), alpha within half a
// code linearly. Where 0 < alpha < 1 the colour is associated: unassociated
// by the stored alpha on writing, associated again on reading, so it comes
// back within half a code of its unassociated value, times alpha.
TEST(ImageIo, PngRoundTripWithinQuantisation) {
    temp_dir dir("metrics-png");
    image img(9, 6);
    std::mt19937 rng(12);
    std::uniform_real_distribution<float> value(0.0f, 1.0f);
    for (size_t i = 0; i < img.rgba.size(); ++i) img.rgba[i] = i % 4 == 3 ? 1.0f : value(rng);
    for (int x = 0; x < 9; ++x) {  // the top row: every kind of coverage, its colour associated
        float* p = img.pixel(x, 0);
        p[3] = x / 8.0f;
        for (int c = 0; c < 3; ++c) p[c] *= p[3];
    }
    std::string path = dir / "a.png";
    write_image(path, img);
    image back = read_image(path);
    ASSERT_EQ(back.width, 9);
    ASSERT_EQ(back.height, 6);
    const float half_code = 0.5f / 255.0f + 1e-5f;
    for (size_t p = 0; p < img.rgba.size(); p += 4) {
        const float stored_alpha = back.rgba[p + 3];
        EXPECT_NEAR(stored_alpha, img.rgba[p + 3], half_code) << p;
        for (size_t c = p; c < p + 3; ++c) {
            if (stored_alpha == 0)
                EXPECT_EQ(back.rgba[c], 0.0f) << c;
            else
                EXPECT_NEAR(linear_to_srgb(back.rgba[c] / stored_alpha), linear_to_srgb(img.rgba[c] / stored_alpha),
                            half_code) << c;
        }
    }
}

TEST(CompareCli, JsonOfTwoExrs) {
    temp_dir dir("metrics-cli");
    image ref = textured_disc(32, 30, 21);
    write_image(dir / "ref.exr", ref);
    write_image(dir / "test.exr", map_rgb(ref, [](float v) { return v * 1.1f; }));
    run_result r =
        run_sprune("compare " + (dir / "ref.exr") + " " + (dir / "test.exr") + " --json", dir);
    ASSERT_EQ(r.code, 0) << r.err;
    auto j = nlohmann::json::parse(r.out);
    for (const char* key :
         {"mean_rel_error", "contrast_ratio", "detail_contrast_ratio", "rmse", "psnr", "ssim",
          "mask_pixels", "detail_mask_pixels", "ref_mean_y", "test_mean_y"})
        EXPECT_TRUE(j.contains(key)) << key;
    image_metrics m = compare_images(ref, map_rgb(ref, [](float v) { return v * 1.1f; }));
    EXPECT_NEAR(j["mean_rel_error"].get<double>(), 0.1, 1e-6);
    EXPECT_NEAR(j["contrast_ratio"].get<double>(), 1.1, 1e-6);
    EXPECT_NEAR(j["detail_contrast_ratio"].get<double>(), 1.1, 1e-6);
    // JSON carries doubles to the last bit: the same numbers as the library's.
    EXPECT_EQ(j["rmse"].get<double>(), m.rmse);
    EXPECT_EQ(j["psnr"].get<double>(), m.psnr);
    EXPECT_EQ(j["ssim"].get<double>(), m.ssim);
    EXPECT_EQ(j["mask_pixels"].get<uint64_t>(), m.mask_pixels);
    EXPECT_EQ(j["detail_mask_pixels"].get<uint64_t>(), m.detail_mask_pixels);

    // Identical images: psnr is infinite, written as null next to rmse 0.
    r = run_sprune("compare " + (dir / "ref.exr") + " " + (dir / "ref.exr") + " --json", dir);
    ASSERT_EQ(r.code, 0) << r.err;
    j = nlohmann::json::parse(r.out);
    EXPECT_TRUE(j["psnr"].is_null());
    EXPECT_EQ(j["rmse"].get<double>(), 0.0);
    EXPECT_EQ(j["ssim"].get<double>(), 1.0);

    // Text: one metric per line.
    r = run_sprune("compare " + (dir / "ref.exr") + " " + (dir / "test.exr"), dir);
    ASSERT_EQ(r.code, 0) << r.err;
    for (const char* line : {"\nmean_rel_error ", "\ncontrast_ratio ", "\ndetail_contrast_ratio ",
                             "\nrmse ", "\npsnr ", "\nssim ", "\nmask_pixels "})
        EXPECT_NE(r.out.find(line), std::string::npos) << line << "\n" << r.out;
}

TEST(CompareCli, UndefinedRatiosAreNullAndSaid) {
    temp_dir dir("metrics-cli-nan");
    write_image(dir / "flat.exr", grey(16, 16, [](int, int) { return 0.5f; }));
    write_image(dir / "test.exr", textured_disc(16, 16, 22));
    run_result r =
        run_sprune("compare " + (dir / "flat.exr") + " " + (dir / "test.exr") + " --json", dir);
    ASSERT_EQ(r.code, 0) << r.err;
    auto j = nlohmann::json::parse(r.out);
    EXPECT_TRUE(j["contrast_ratio"].is_null());
    EXPECT_TRUE(j["detail_contrast_ratio"].is_null());
    EXPECT_TRUE(j["mean_rel_error"].is_number());
    r = run_sprune("compare " + (dir / "flat.exr") + " " + (dir / "test.exr"), dir);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(
        r.out.find("contrast_ratio         n/a (reference luminance has no spread over the mask)"),
        std::string::npos)
        << r.out;
}

TEST(CompareCli, MissingFileAndSizeMismatch) {
    temp_dir dir("metrics-cli-err");
    write_image(dir / "a.exr", textured_disc(16, 16, 23));
    write_image(dir / "b.exr", textured_disc(16, 12, 24));
    std::string missing = dir / "missing.exr";
    run_result r = run_sprune("compare " + (dir / "a.exr") + " " + missing, dir);
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.err.rfind("sprune: error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(missing), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;

    // A file that exists but is not an image: still one line, naming it.
    std::string junk = dir / "junk.exr";
    { std::ofstream(junk) << "not an image\n"; }
    r = run_sprune("compare " + junk + " " + (dir / "a.exr"), dir);
    EXPECT_EQ(r.code, 1);
    EXPECT_EQ(r.err.rfind("sprune: error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(junk), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;

    r = run_sprune("compare " + (dir / "a.exr") + " " + (dir / "b.exr"), dir);
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("sizes differ"), std::string::npos) << r.err;
}
