// sprune: measuring a file's calibration table (calibration_table.h) with
// the renderer's own geometry and ray tracer, once per file. No image
// library: `sprune calibrate` and `sprune prepare` use it.
#pragma once

#include <cstdint>
#include <string>

#include "sprune/calibration_table.h"

namespace sprune {

struct calibrate_params {
    // View (and sun) directions over the whole sphere; 0: the most of 42, 26,
    // 12 and 6 whose table stays within 5% of the file without it, and 6
    // where none does (a file under about 230 KB).
    int directions = 0;
    int resolution = 128;      // coverage samples per view: resolution^2 over its projected bounds
    // Shading samples per view, S x S over the same bounds: every hit
    // traces a shadow ray toward every direction. The unpruned object's
    // (reference_) are every level's reference, so they get more.
    int shading_resolution = 192;
    int reference_shading_resolution = 384;
    int k_pixels = 32;         // fully covered pixels per footprint and view whose elements are counted
    int k_samples = 16;        // their samples per axis (16 x 16: k counted up to 256)
    // Pixel pairs per footprint and view whose detail is measured, and their
    // samples per axis (a render's default 8 x 8): a pair's squared
    // difference is heavy-tailed (a few pairs straddle a lit and a shadowed
    // leaf), so many pairs of fewer samples, not a few of many.
    int detail_pixels = 128;
    int detail_samples = 8;
    double min_u = 1.0 / 256;  // the smallest level
    uint64_t min_kept = 16;    // levels keep at least this many elements
    double transition = 0.1;   // the transition half-size the levels are pruned with
    int threads = 0;           // 0: all
};

struct calibrate_report {
    double seconds = 0;
    uint64_t rays = 0;
    uint64_t builds = 0;
    // Area factors whose solution fell outside [1/64, 64] and were stored
    // clamped to it (that level and direction's coverage is then not
    // matched), of level_count - 1 levels times the directions; and the
    // largest u among them (0: none).
    uint64_t clamped_factors = 0, solved_factors = 0;
    double clamped_largest_u = 0;
};

// Measures the table of the .sprune file at path (docs/calibration.md).
// Deterministic: the same file and parameters give the same table, whatever
// the thread count. Throws error naming the file.
calibration_table calibrate(const std::string& path, const calibrate_params& params,
                            calibrate_report* report = nullptr);

}  // namespace sprune
