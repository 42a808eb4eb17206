// sprune: the receding plant as a movie. The built-in
// plant moves away from z = 1 to z = 50, rendered unpruned and pruned three
// ways (t = 0, abrupt; t = 0.1 fading by area; t = 0.1 fading by opacity),
// and the popping each pruned variant adds is measured against the unpruned
// one (sprune/render/flicker.h).
//
// The distances are evenly spaced in log z. u(z) = z^(-log_h 2) (equation
// 1), so d(ln u) = -log_h 2 d(ln z): a constant step in log z prunes the same
// fraction of what is kept at every frame, and shrinks the plant's image by
// the same ratio, where a linear step would prune half the plant in the
// first few frames (z from 1 to 3 is 4% of the range 1 to 50) and next to
// nothing per frame at the end.
//
// Every frame of every variant renders with the same sample seed. The
// sample positions are then fixed in the image, so the change in TEST - REF
// from one frame to the next is what changed in the geometry (the camera,
// the kept set, the sizes and opacities), not fresh sample noise: with a
// seed per frame both renders' noise would change at every pixel of every
// frame, the same floor for every variant, and it would swamp the pops the
// measure is there to see.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "sprune/render/calibrate.h"
#include "sprune/render/flicker.h"
#include "sprune/render/render.h"

namespace sprune {

// One way of rendering the plant.
struct movie_variant {
    std::string name;         // the folder's and the table's name
    bool prune = true;        // false: every leaf, no correction (the reference)
    double transition = 0.1;  // t, the transition region's half-size (prune_params::transition)
    fade_mode fade = fade_mode::area;
};
// unpruned; abrupt (t = 0); area (t = 0.1 by area); opacity (t = 0.1 by
// opacity). The first is the reference the others are measured against.
std::vector<movie_variant> default_movie_variants();

struct movie_params {
    std::string dir = "out/movie";  // written: plant.sprune, VARIANT/frame.%04d.png, flicker.csv, movie.md, strip.png
    uint64_t leaves = 320000;       // of the built-in plant, >= 1
    uint64_t seed = 1;              // of the plant and of the samples (the same in every frame)
    int frames = 120;               // F >= 2 distances, evenly spaced in log z from z_near to z_far
    double z_near = 1, z_far = 50;  // 1 <= z_near < z_far
    int width = 320, height = 240;  // pixels, >= 1 (z is measured in pixels of the height)
    int spp = 4;                    // m: m x m samples per pixel; kmax = m^2
    double h = 3;                   // z where half the leaves are pruned
    int threads = 0;                // render threads, 0: all
    // The first must be unpruned: the reference. Empty: default_movie_variants().
    std::vector<movie_variant> variants;
    bool write_frames = true;  // VARIANT/frame.%04d.png (the strip and the movies need them)
    bool video = true;         // VARIANT.mp4 where ffmpeg is in PATH (skipped, not an error, where it is not)
    double fps = 24;
    int strip_frames = 6;      // strip.png: this many frames of the strip variant side by side, 0: none
    std::string strip_variant = "area";
    bool progress = false;     // a line a frame on standard error
    // Also split each pruned variant's flicker in two (one more render per
    // frame and variant): see movie_variant_result::motion_floor. Not with
    // a fixed camera, whose flicker is the step change alone.
    bool decompose = false;
    // > 0: a fixed camera, at this z in every frame, while the frames' plans
    // still run from z_near to z_far (what pruning adds, with no camera
    // motion: movie_variant_result::step); the unpruned reference, the same
    // in every frame, is rendered once. 0: the camera recedes with the plan.
    double camera_z = 0;
    // > 0: motion blur, the shutter open for this fraction of a frame: frame
    // f's rays see the camera between its distance and the way to frame f + 1's
    // that fraction along (in log z, as the frames are spaced; the last frame
    // steps on as far). The plans stay each frame's own. Not with a fixed camera.
    double shutter = 0;
    // Sample seeds per frame for the per-frame error. A frame of a hundred
    // pixels at 4 x 4 samples averages too few samples for one render's
    // mean to say much: two unpruned renders with other sample seeds differ
    // by up to 0.04 there. With more than 1, every frame is also rendered,
    // unpruned and pruned, with the sample seeds seed + 1 .. seed + seeds - 1
    // (the plant is the same), and each pruned variant's bias is measured:
    // the mean over the seeds of its signed relative error against the
    // unpruned render of the same seed (movie_variant_result::bias). The
    // frames written and the flicker are the first seed's. Not with a fixed
    // camera.
    int seeds = 1;
};
// Throws error naming the parameter if any is out of range.
void validate(const movie_params& params);

// The distances: z_near (z_far / z_near)^(i / (frames - 1)), i = 0 ..
// frames - 1, exact at both ends. Throws error if frames < 2.
std::vector<double> movie_distances(int frames, double z_near, double z_far);

struct movie_variant_result {
    movie_variant variant;
    flicker_result flicker;  // against the reference; empty (frames 0) for the reference itself
    double max_error = 0, median_error = 0;  // of the per-frame mean_rel_error
    // With movie_params::seeds > 1 (empty without), per frame: the mean over
    // the seeds of (mean Y(TEST) - mean Y(REF)) / mean Y(REF), each TEST
    // against the REF rendered with its seed.
    std::vector<double> bias;
    std::vector<double> u;                   // per frame, the plan's u (1 for the reference)
    // With movie_params::decompose (NaN and empty without), for frame pairs
    // f-1, f and TEST'(f) the frame rendered from f's camera with f-1's plan
    // (u, sizes, contrast: nothing pruned or grown since f-1), both over the
    // reference's mean Y as flicker is:
    //   motion_floor: RMS of (Y(TEST'(f)) - Y(REF(f))) - D(f-1): the change
    //                 the camera's motion alone adds, TEST - REF's pattern
    //                 moving with the leaves; no fade can lower it;
    //   step:         the statistics (change_statistics: RMS, 99.9th
    //                 percentile, maximum and where) of Y(TEST(f)) -
    //                 Y(TEST'(f)), the step change: what the plan's step
    //                 from u(f-1) to u(f) changes at a fixed camera, the
    //                 pops (t = 0) or fades (t > 0) and the kept leaves'
    //                 growth.
    // The two add up to D(f) - D(f-1), so flicker <= motion_floor + step.rms.
    // With a fixed camera (movie_params::camera_z) TEST'(f) is TEST(f-1)
    // itself: step is measured without the extra render, step.rms is the
    // flicker, and motion_floor stays NaN.
    double motion_floor = NAN;
    change_statistics step;
    std::string video;                       // the movie written, empty if none
};

struct movie_result {
    std::vector<double> z;                      // per frame
    std::vector<double> reference_pixels;       // per frame, the pixels the unpruned plant covers (its alpha's sum)
    std::vector<movie_variant_result> variants;  // as params.variants, the reference first
    double plant_pixels = 0;                    // the plant's height in pixels at z = 1 (its bounds)
    calibrate_report calibration;               // measuring the plant's table, before the first frame
    double wall_seconds = 0;
    std::string csv;       // flicker.csv: frame, z, unpruned_pixels, and per pruned variant u, mean_rel_error, change
    std::string markdown;  // movie.md
    std::string table;     // the table alone
    std::string video_note;  // why no movies were written, empty when they were (or not asked for)
};

// The per-frame goal: each frame's mean_rel_error at most limit wherever the
// unpruned plant covers at least min_pixels pixels. Over those frames of
// variant v (one of r's): how many there are, how many exceed limit, and
// the largest error and its frame (0-based; max 0 when there are none).
inline constexpr double movie_covered_pixels = 100, movie_frame_error_goal = 0.03;
struct covered_frames_error {
    size_t frames = 0, over = 0, worst_frame = 0;
    double max = 0;
};
covered_frames_error movie_covered_error(const movie_result& r, const movie_variant_result& v,
                                         double min_pixels = movie_covered_pixels,
                                         double limit = movie_frame_error_goal);
// The same goal on the bias over the seeds (its magnitude); frames 0 where
// v has no bias (one seed).
covered_frames_error movie_covered_bias(const movie_result& r, const movie_variant_result& v,
                                        double min_pixels = movie_covered_pixels,
                                        double limit = movie_frame_error_goal);

// Generates, prepares and calibrates the plant (dir/plant.sprune), renders every frame
// of every variant, measures each pruned variant's flicker against the
// reference (frames are added one at a time: none is kept in memory but the
// strip's), and writes what params ask. Throws error for bad parameters, an
// unusable folder, or a failed render, image write or ffmpeg run.
movie_result make_recede_movie(const movie_params& params);

// The plan's step alone, measured at its stated size: the plant at a fixed
// camera (camera_z) while the frames' plans run from u = u_first down to
// u_last, evenly in log u (so in log z: the movie's z_near and z_far are
// pruning_distance(u_first, h) and pruning_distance(u_last, h), prune.h,
// and what movie holds there is not read), 40 frames, 128 x 128, 8 x 8
// samples.
movie_params sweep_movie_defaults();
struct sweep_params {
    movie_params movie = sweep_movie_defaults();
    double u_first = 0.5, u_last = 0.05;  // 0 < u_last < u_first <= 1
    double camera_z = 3;                  // > 0, finite
};
// Throws error naming the parameter if any is out of range.
void validate(const sweep_params& params);
// make_recede_movie with the movie's distances and camera set as above.
movie_result make_sweep_movie(const sweep_params& params);

}  // namespace sprune
