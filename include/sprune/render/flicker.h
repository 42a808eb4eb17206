// sprune: popping, measured. For a sequence rendered
// pruned (TEST) and unpruned (REF) along the same camera path, the change
// between frames that pruning adds:
//
//   D(f)    = Y(TEST(f)) - Y(REF(f))             per pixel, luminance as in metrics.h
//   flicker = sqrt(mean over f = 1..F-1 and pixels of (D(f+1) - D(f))^2) / mean Y(REF)
//
// the mean of Y(REF) taken over every frame and pixel. A bias that holds
// still (TEST a constant amount off REF) is no flicker; an element that pops
// changes one frame by c, one that fades changes m frames by c/m each, and
// the square tells them apart: the pop's flicker is sqrt(m) times the fade's.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "sprune/render/image.h"
#include "sprune/render/metrics.h"

namespace sprune {

struct flicker_result {
    // As above; NaN unless ref_mean_y > 0.
    double flicker = 0;
    // sqrt(mean over f and pixels of (D(f+1) - D(f))^2): flicker's numerator.
    double rms_change = 0;
    double ref_mean_y = 0;  // mean Y(REF) over all frames and pixels
    // Per frame, F entries:
    //   mean_rel_error: compare_images(REF(f), TEST(f)).mean_rel_error;
    //   change: sqrt(mean over pixels of (D(f) - D(f-1))^2) / ref_mean_y,
    //           NaN for the first frame (flicker^2 is the mean of the others' squares).
    std::vector<double> mean_rel_error, change;
    int frames = 0, width = 0, height = 0;
};

// Frames added one at a time, so that a long sequence is never all in
// memory: one plane of D is kept.
struct flicker_accumulator {
    // Throws error when the images are empty or of different sizes, or of
    // another size than the first frame's, naming the frame (1-based).
    void add(const image& ref, const image& test);
    // Throws error with fewer than 2 frames.
    flicker_result result() const;

    flicker_result partial;          // mean_rel_error and change filled as frames come
    std::vector<double> previous;    // D of the last frame added
    double change_squares = 0;       // sum over frame pairs and pixels of (D(f+1) - D(f))^2
    double ref_sum = 0;              // sum of Y(REF) over frames and pixels
};

// The per-pixel statistics of a change made one frame pair at a time (the
// step a pruning plan takes at a fixed camera, sprune/lab/movie.h): with c
// = Y(AFTER) - Y(BEFORE) at every pixel of every pair added, N values in
// all, and mean_y the mean Y it is measured against (the reference's):
//   rms:  sqrt(mean of c^2) / mean_y
//   p999: the 99.9th percentile of |c| / mean_y by nearest rank: the
//         ceil(0.999 N)-th smallest of the N values
//   max:  the largest |c| / mean_y, and where (max_pair 0-based in the
//         order added, max_x and max_y its pixel; the first in that order
//         when several tie)
// and per pair the same rms and max over its pixels alone.
struct change_statistics {
    double rms = NAN, p999 = NAN, max = NAN;
    int max_pair = -1, max_x = -1, max_y = -1;
    std::vector<double> pair_rms, pair_max;
    uint64_t values = 0;  // N
};

struct change_accumulator {
    // Throws error when the planes are empty or differ in size, or from the
    // first pair's, naming the pair (1-based).
    void add(const plane& before, const plane& after);
    // NaN statistics (and empty per-pair ones) unless a pair was added and
    // mean_y > 0.
    change_statistics result(double mean_y) const;

    std::vector<float> magnitudes;  // |c|, every value added (the percentile needs them all)
    std::vector<double> pair_squares, pair_max;
    double squares = 0;
    int width = 0, height = 0;
    double max_value = -1;  // the largest |c| so far, and where (the first to reach it)
    int max_pair = -1, max_x = -1, max_y = -1;
};

// The sequences whole: ref[f] against test[f]. Throws error when the counts
// differ, there are fewer than 2 frames, or any size differs.
flicker_result measure_flicker(const std::vector<image>& ref, const std::vector<image>& test);

// Per frame, as CSV: frame (1-based), reference and test names (names[f],
// as given: the files'), mean_rel_error, change (empty where NaN). The
// names may be empty vectors (columns left empty).
std::string flicker_csv(const flicker_result& result, const std::vector<std::string>& ref_names,
                        const std::vector<std::string>& test_names);

}  // namespace sprune
