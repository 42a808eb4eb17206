// Internal to the renderer: the calibration math of render() (render.cpp),
// measured on the pre-passes' images: coverage, the pixel noise of
// luminance, the visible-area factor and the shaded contrast's alpha.
#pragma once

#include "sprune/calibration_table.h"
#include "sprune/render/image.h"

namespace sprune::render_detail {

// The mean coverage (alpha) of an image's pixels; 0 for an empty image.
double coverage_of(const image& img);

// A pixel's luminance holds the background for its missed samples: the
// hits alone give Y - Y_background (1 - alpha).
double hit_sum(const float* px, double background_y);
// The mean luminance of the hit samples over the whole image (0: no hits).
double mean_hit_luminance(const image& img, double background_y);

// The pixel noise of the test image as a function of alpha: with shaded
// correction a pixel of coverage a and mean hit luminance y becomes
//   Y' = a (m_ref + alpha (y - m_test)),
// so a pair's difference is A + alpha B, and the noise is
//   (E[A^2] + 2 alpha E[AB] + alpha^2 E[B^2]) / 2.
struct noise_curve {
    double aa = 0, ab = 0, bb = 0;
    double pairs = 0;  // 0: nothing measured (no fully covered neighbours)
    double at(double alpha) const { return 0.5 * (aa + 2 * alpha * ab + alpha * alpha * bb); }
};

// The pixel noise of luminance: half the mean squared difference of
// adjacent pixels (sparse passes: their pairs (2i, 2i + 1); dense, full ones:
// every horizontal and vertical neighbour pair), over the pairs the reference
// covers fully (inside the object: at its silhouette, coverage noise that
// alpha cannot reach dominates). Differences of neighbours cancel the object's
// smooth structure (lit and shadowed sides), which pruning does not
// change, and keep the pixel-to-pixel variance that sampling fewer
// elements adds, from their colours and from their coverage alike.
noise_curve pixel_noise(const image& ref, const image& test, double background_y, bool dense);

// The visible-area factor f: if pruned elements overlapped like independent
// ones, a pixel's coverage C_p with a further area factor f would be
// 1 - (1 - C_p)^f (Poisson); f solves sum(1 - (1 - C_p)^f) = sum(C_u) over
// the pruned (trial) and unpruned (reference) pre-passes' pixels, each of
// `samples` samples; a pixel all of whose samples hit counts as 1 - 1/(2
// samples) covered in both. 1 where either covers nothing; in [1e-3, 1e3].
double solve_area_factor(const image& reference, const image& trial, int samples);

// A table lookup's mean shaded colours per type under this sky and sun,
// m = albedo (sky + sun sunlit), unpruned and pruned, and whether the
// table's views saw the type (both albedos' luminance > 0): the shift
// m_u - m_p a render moves a type's hits by.
struct table_means {
    std::vector<vec3f> unpruned, pruned;
    std::vector<uint8_t> known;
};
table_means shaded_means(const calibration_lookup& look, vec3f sky, vec3f sun_color);

// The further step in the area factor that puts coverage at target, by a
// secant in log coverage against log factor through coverage `before` at
// one factor and `after` at `factor` times it, within [1 / bound, bound];
// 1 where the coverage did not grow with the factor (a slope under 0.05) or
// any of them is not > 0.
double secant_step(double target, double before, double after, double factor, double bound);

// The alpha in [0, 1] that brings the pruned image's pixel noise (now) to
// the target (the unpruned one's at alpha 1): 1 where it is already at or
// under it, and the closest (the curve's minimum) where coverage noise
// alone exceeds it.
double solve_alpha(const noise_curve& now, double target);

}  // namespace sprune::render_detail
