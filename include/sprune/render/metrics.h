// sprune: image metrics. How far a pruned render (TEST) is from the unpruned
// one (REF), in the terms of the paper's two claims: area preservation (the
// mean brightness holds) and contrast preservation (the variation holds).
//
// Everything is measured on luminance, Y = 0.2126 R + 0.7152 G + 0.0722 B
// (Rec. 709), of the stored linear RGB as is. Alpha does not enter Y: a
// render's colour is the picture over its background, or, with none, the
// hits over black (image.h), so two renders with the same background
// compare what one sees. Alpha, the coverage, is used only for the object's
// mask: REF's pixels with alpha > 0.5 (an opaque PNG keeps no coverage:
// read_image gives it alpha 1, the mask the whole frame).
//
// Undefined values are NaN, never an exception: a ratio whose reference is
// zero (zero mean, zero spread, an empty mask), SSIM on an image smaller than
// its window or with a peak <= 0. JSON writes NaN as null.
#pragma once

#include <cstdint>
#include <vector>

#include "sprune/render/image.h"

namespace sprune {

// One channel of doubles, row-major, top row first.
struct plane {
    int width = 0, height = 0;
    std::vector<double> values;  // width * height

    plane() = default;
    plane(int w, int h, double fill = 0.0)
        : width(w), height(h), values(size_t(w) * size_t(h), fill) {}
    double& at(int x, int y) { return values[size_t(y) * size_t(width) + size_t(x)]; }
    double at(int x, int y) const { return values[size_t(y) * size_t(width) + size_t(x)]; }
};

// A set of pixels: inside[i] is 1 for a pixel in the set, 0 otherwise.
struct pixel_mask {
    int width = 0, height = 0;
    std::vector<uint8_t> inside;  // width * height

    pixel_mask() = default;
    pixel_mask(int w, int h) : width(w), height(h), inside(size_t(w) * size_t(h), 0) {}
    bool at(int x, int y) const { return inside[size_t(y) * size_t(width) + size_t(x)] != 0; }
    uint64_t count() const;
};

// What compare_images measures. Ratios are TEST over REF.
struct image_metrics {
    // |mean Y(TEST) - mean Y(REF)| / mean Y(REF), over the whole frame; NaN
    // unless mean Y(REF) > 0.
    double mean_rel_error = 0;
    // Population standard deviation of Y over the mask, TEST over REF. Both
    // use REF's mask, so N versus N-1 cancels. NaN when REF's is 0.
    double contrast_ratio = 0;
    // The same for the high-pass image Y - box3x3(Y), over the mask eroded by
    // 2 pixels (detail_mask).
    double detail_contrast_ratio = 0;
    // Root mean square of Y(TEST) - Y(REF) over the whole frame.
    double rmse = 0;
    // 20 log10(peak_y / rmse) in dB, peak_y = max Y of REF. +infinity when
    // rmse is 0 (JSON: null, next to rmse 0); NaN when peak_y <= 0 < rmse.
    double psnr = 0;
    // Mean SSIM (Wang et al. 2004) of Y, REF as x and TEST as y: Gaussian
    // window 11 x 11, sigma 1.5, weights normalised to sum 1; K1 = 0.01,
    // K2 = 0.03, dynamic range L = peak_y; averaged over every window
    // position wholly inside the image (no padding, no downsampling).
    double ssim = 0;

    uint64_t mask_pixels = 0;                        // REF alpha > 0.5
    uint64_t detail_mask_pixels = 0;                 // the mask eroded by 2 pixels
    double ref_mean_y = 0, test_mean_y = 0;          // whole frame
    double ref_std_y = 0, test_std_y = 0;            // over the mask
    double ref_detail_std = 0, test_detail_std = 0;  // high pass, over the eroded mask
    double peak_y = 0;                               // max Y of REF
    int width = 0, height = 0;
};

// Throws error when either image is empty (or its rgba has the wrong size)
// or the sizes differ. Never throws for the image's content.
image_metrics compare_images(const image& ref, const image& test);

// The building blocks, each exactly as compare_images uses it.

// Y = 0.2126 R + 0.7152 G + 0.0722 B of every pixel, computed in double.
plane luminance_plane(const image& img);
// Mean of the 3 x 3 neighbourhood of each pixel; at the borders, the mean of
// the neighbours inside the image (4 at a corner, 6 on an edge).
plane box_blur3(const plane& p);
// p - box_blur3(p).
plane high_pass(const plane& p);
// Pixels whose alpha > threshold.
pixel_mask coverage_mask(const image& img, float threshold = 0.5f);
// Erosion by a (2 radius + 1)^2 square: a pixel stays if every pixel within
// Chebyshev distance radius is in the mask; pixels outside the image count
// as outside the mask, so a border of width radius always goes. A radius
// <= 0 returns the mask unchanged.
pixel_mask erode(const pixel_mask& mask, int radius);

double mean_of(const plane& p);  // NaN when empty
// Population standard deviation over the mask's pixels (two-pass). NaN when
// the mask is empty. The mask must have p's size.
double masked_stddev(const plane& p, const pixel_mask& mask);
// Root mean square of a - b; same sizes required.
double rms_difference(const plane& a, const plane& b);
// Mean SSIM of a (x) and b (y) with dynamic range peak, as described for
// image_metrics::ssim. Symmetric in a and b. NaN when the images are smaller
// than 11 x 11 or peak <= 0 (or not finite). Same sizes required.
double ssim_index(const plane& a, const plane& b, double peak);

}  // namespace sprune
