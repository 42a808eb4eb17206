// The calibration math of the renderer's pre-passes (src/render/calibration.h)
// on synthetic images and noise curves: the coverage, the pixel noise, and
// the solves for the visible-area factor and the shaded contrast's alpha.
#include <gtest/gtest.h>

#include <cmath>

#include "../src/render/calibration.h"

namespace sprune::render_detail {
namespace {

// A w x h image whose every pixel is colour c over background bg at coverage a
// (colour premultiplied, misses showing the background, as the renderer writes).
image uniform_image(int w, int h, vec3f c, vec3f bg, float a) {
    image img(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float* px = img.pixel(x, y);
            px[0] = a * c.x + (1 - a) * bg.x;
            px[1] = a * c.y + (1 - a) * bg.y;
            px[2] = a * c.z + (1 - a) * bg.z;
            px[3] = a;
        }
    return img;
}

// sum(1 - (1 - C_p)^f) over the image's pixels: its coverage with area factor f.
// The model's coverage of an image of `samples` samples a pixel with a
// further area factor f, a pixel every sample hit taken as half a sample short.
double covered_with(const image& img, double f, int samples = 16) {
    double sum = 0;
    for (size_t p = 3; p < img.rgba.size(); p += 4)
        sum += 1 - std::pow(1 - std::min(double(img.rgba[p]), 1 - 0.5 / samples), f);
    return sum;
}

TEST(Calibration, CoverageOfKnownImage) {
    image img(2, 2);
    const float alphas[4] = {0, 0.5f, 1, 0.25f};
    for (int p = 0; p < 4; ++p) img.pixel(p % 2, p / 2)[3] = alphas[p];
    EXPECT_DOUBLE_EQ(coverage_of(img), 1.75 / 4);
    EXPECT_EQ(coverage_of(image()), 0.0);
}

TEST(Calibration, HitLuminanceLeavesOutTheBackground) {
    const vec3f c{0.2f, 0.6f, 0.1f}, bg{0.55f, 0.7f, 0.9f};
    const double bg_y = luminance(bg);
    image img = uniform_image(3, 2, c, bg, 0.25f);
    EXPECT_NEAR(hit_sum(img.pixel(0, 0), bg_y), 0.25 * luminance(c), 1e-6);
    EXPECT_NEAR(mean_hit_luminance(img, bg_y), luminance(c), 1e-6);
    EXPECT_EQ(mean_hit_luminance(uniform_image(3, 2, c, bg, 0), bg_y), 0.0);  // no hits
}

TEST(Calibration, PixelNoiseOfConstantCoveredImageIsZero) {
    const vec3f bg{0.55f, 0.7f, 0.9f};
    image img = uniform_image(8, 6, {0.3f, 0.5f, 0.2f}, bg, 1);
    for (bool dense : {false, true}) {
        noise_curve c = pixel_noise(img, img, luminance(bg), dense);
        EXPECT_EQ(c.aa, 0.0);
        EXPECT_EQ(c.ab, 0.0);
        EXPECT_EQ(c.bb, 0.0);
        EXPECT_EQ(c.at(0.5), 0.0);
        // Sparse: the pairs (2i, 2i + 1) of each row; dense: every horizontal
        // and vertical neighbour pair (the last column's vertical ones aside).
        EXPECT_EQ(c.pairs, dense ? 7 * 6 + 7 * 5 : 4 * 6);
    }
}

TEST(Calibration, PixelNoiseSkipsPairsTheReferenceDoesNotCover) {
    const vec3f bg{0, 0, 0};
    image ref = uniform_image(4, 2, {0.5f, 0.5f, 0.5f}, bg, 1);
    ref.pixel(1, 0)[3] = 0.5f;  // breaks the first pair of row 0
    image test = ref;
    test.pixel(2, 1)[0] = test.pixel(2, 1)[1] = test.pixel(2, 1)[2] = 1;  // a bright pixel in a counted pair
    noise_curve c = pixel_noise(ref, test, 0, false);
    EXPECT_EQ(c.pairs, 3);
    EXPECT_GT(c.bb, 0);
    EXPECT_GT(c.at(1), c.at(0));
}

TEST(Calibration, AreaFactorReproducesTargetCoverage) {
    // The unpruned pre-pass covers more than the pruned one: f > 1 restores it.
    image reference(16, 8), trial(16, 8);
    double target = 0;
    for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 16; ++x) {
            float c = float((x * 7 + y * 3) % 11) / 10;
            reference.pixel(x, y)[3] = c;
            trial.pixel(x, y)[3] = c * 0.6f;
            target += std::min(double(c), 1 - 0.5 / 16);
        }
    double f = solve_area_factor(reference, trial, 16);
    EXPECT_GT(f, 1);
    EXPECT_NEAR(covered_with(trial, f), target, 1e-9 * target);
    // And the other way: less coverage wanted than the trial has.
    double g = solve_area_factor(trial, reference, 16);
    EXPECT_LT(g, 1);
    EXPECT_NEAR(covered_with(reference, g), covered_with(trial, 1), 1e-9 * target);
}

// Uniform images have the model's closed form: every pixel of the trial at
// coverage c must reach the reference's r, 1 - (1 - c)^f = r, so
// f = ln(1 - r) / ln(1 - c). The values are exact in float (the images'
// type), so the only error is the bisection's: 80 halvings of a bracket
// 10^6 wide in log, far under the 1e-12 allowed.
TEST(Calibration, AreaFactorMatchesTheClosedFormInsideTheBracket) {
    struct coverages {
        float trial, reference;
    };
    for (coverages c : {coverages{0.25f, 0.75f}, coverages{0.75f, 0.25f}, coverages{0.5f, 0.875f},
                        coverages{0.125f, 0.0625f}}) {
        SCOPED_TRACE(testing::Message() << "trial " << c.trial << ", reference " << c.reference);
        image trial = uniform_image(4, 4, {1, 1, 1}, {0, 0, 0}, c.trial);
        image reference = uniform_image(4, 4, {1, 1, 1}, {0, 0, 0}, c.reference);
        const double expected = std::log(1 - double(c.reference)) / std::log(1 - double(c.trial));
        const double f = solve_area_factor(reference, trial, 16);
        EXPECT_NEAR(f, expected, 1e-12 * expected);
        // Strictly inside the bracket [1e-3, 1e3]: an answer at its end is a clamp, not a solution.
        EXPECT_GT(f, 1e-3);
        EXPECT_LT(f, 1e3);
    }
    // ln(0.25) / ln(0.75) = 4.8188...: the first case, written out.
    EXPECT_NEAR(solve_area_factor(uniform_image(4, 4, {1, 1, 1}, {0, 0, 0}, 0.75f),
                                  uniform_image(4, 4, {1, 1, 1}, {0, 0, 0}, 0.25f), 16),
                4.818841679306, 1e-9);
}

// Where no finite factor in the bracket reaches the target, the solver
// clamps to the bracket's end (the caller sees a factor of 1e3 or 1e-3, not a
// solution); where either image covers nothing, it leaves the area alone.
TEST(Calibration, AreaFactorClampsAtTheBracketOrOne) {
    image full = uniform_image(4, 4, {1, 1, 1}, {0, 0, 0}, 1);
    image faint = uniform_image(4, 4, {1, 1, 1}, {0, 0, 0}, 1e-6f);
    image empty(4, 4);
    EXPECT_EQ(solve_area_factor(full, faint, 16), 1e3);   // out of reach above
    EXPECT_EQ(solve_area_factor(faint, full, 16), 1e-3);  // the full pixels alone hold more than the faint target, even at the floor
    EXPECT_EQ(solve_area_factor(empty, faint, 16), 1);    // nothing to match
    EXPECT_EQ(solve_area_factor(full, empty, 16), 1);     // nothing to scale
}

// Pixels every sample hit still answer to f: where they alone hold more
// coverage than the target (a small object whose survivors, enlarged, cover
// whole pixels), the factor is a solution inside the bracket, not its floor.
TEST(Calibration, AreaFactorMovesFullyCoveredPixels) {
    image trial(4, 4);
    for (int i = 0; i < 16; ++i) trial.rgba[4 * size_t(i) + 3] = i < 8 ? 1.0f : 0.25f;  // 10 pixels' worth
    const image reference = uniform_image(4, 4, {1, 1, 1}, {0, 0, 0}, 7.5f / 16);   // 7.5: under the 8 full
    const double f = solve_area_factor(reference, trial, 16);
    EXPECT_GT(f, 0.05);
    EXPECT_LT(f, 1);
    EXPECT_NEAR(covered_with(trial, f), covered_with(reference, 1), 1e-9);
}

TEST(Calibration, AlphaBringsNoiseToTarget) {
    noise_curve now{.aa = 0.1, .ab = 0.05, .bb = 1, .pairs = 10};  // at(0) = 0.05, at(1) = 0.6
    const double target = 0.3;
    double alpha = solve_alpha(now, target);
    EXPECT_GT(alpha, 0);
    EXPECT_LT(alpha, 1);
    EXPECT_NEAR(now.at(alpha), target, 1e-12);
}

TEST(Calibration, AlphaOneWhenNoiseIsUnderTarget) {
    noise_curve now{.aa = 0.1, .ab = 0.05, .bb = 1, .pairs = 10};
    EXPECT_EQ(solve_alpha(now, now.at(1)), 1);
    EXPECT_EQ(solve_alpha(now, 2), 1);
}

TEST(Calibration, AlphaAtCurveMinimumWhenCoverageNoiseExceedsTarget) {
    // at(0) = 0.5 > target: no crossing; the convex curve's minimum -ab / bb.
    noise_curve inside{.aa = 1, .ab = -0.3, .bb = 1, .pairs = 10};
    EXPECT_DOUBLE_EQ(solve_alpha(inside, 0.2), 0.3);
    // The minimum clamped to [0, 1].
    noise_curve below{.aa = 1, .ab = 0.5, .bb = 1, .pairs = 10};
    EXPECT_EQ(solve_alpha(below, 0.2), 0.0);
    noise_curve above{.aa = 5, .ab = -2, .bb = 1, .pairs = 10};  // minimum at 2, at(1) = 1
    EXPECT_EQ(solve_alpha(above, 0.2), 1.0);
    noise_curve flat{.aa = 1, .ab = 0.2, .bb = 0, .pairs = 10};  // no alpha term: 0
    EXPECT_EQ(solve_alpha(flat, 0.2), 0.0);
}

}  // namespace
}  // namespace sprune::render_detail
