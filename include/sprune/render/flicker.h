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

#include <string>
#include <vector>

#include "sprune/render/image.h"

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

// The sequences whole: ref[f] against test[f]. Throws error when the counts
// differ, there are fewer than 2 frames, or any size differs.
flicker_result measure_flicker(const std::vector<image>& ref, const std::vector<image>& test);

// Per frame, as CSV: frame (1-based), reference and test names (names[f],
// as given: the files'), mean_rel_error, change (empty where NaN). The
// names may be empty vectors (columns left empty).
std::string flicker_csv(const flicker_result& result, const std::vector<std::string>& ref_names,
                        const std::vector<std::string>& test_names);

}  // namespace sprune
