// sprune: the paper's figures, reproduced and measured.
#pragma once

#include <string>
#include <vector>

#include "sprune/render/calibrate.h"
#include "sprune/render/metrics.h"
#include "sprune/render/render.h"

namespace sprune {

// Figure 2: the built-in plant from a distance at which a fraction u of its
// leaves survive, rendered (a) unpruned, (b) pruned with no correction, (c)
// with area correction, (d) with area and contrast correction, each with a
// close-up of the same pruned geometry; plus (d) with its corrections
// measured by the unpruned pre-passes, and the intermediate steps of the
// method, measured against (a). The plant is written calibrated (sprune
// calibrate), so that (c) and (d) are the renderer's defaults: their
// corrections come from the file's table, with no unpruned geometry built.
struct figure2_params {
    std::string dir = "out/figure2";  // written: images, figure2.png, figure2.md, figure2.json
    uint64_t leaves = 320000;
    uint64_t seed = 1;
    double u = 0.1;       // fraction kept in the distant view
    double z = 3.5;       // its scaled distance; h is chosen so that u(z) = u (h = 1.458)
    int height = 96;      // distant view, square, pixels
    int closeup = 256;    // close-ups, square, pixels
    double closeup_z = 0.35;  // the close-ups' scaled distance
    int spp = 8;          // m: m x m samples, kmax = m^2 = 64
    int prepass_divisor = 1;  // calibration pre-passes (see render_settings)
    bool write_files = true;  // false: measure only (tests)
};

struct figure2_row {
    std::string id, label;     // "a", "b", "c", "d", "dm" ((d) measured), and the steps "c1", "d1", "d2"
    std::string area, contrast;  // how the image was made
    std::string calibration;     // where its corrections came from: object_render_stats::calibration
    image_metrics metrics;     // against (a); unset for (a) itself
    uint64_t kept = 0, total = 0;
    double alpha = 1, area_factor = 1, u = 1;
    double seconds = 0;        // build, pre-passes and render
    uint64_t embree_bytes = 0, peak_rss_bytes = 0;
};

struct figure2_result {
    double h = 0, distance = 0;
    calibrate_report calibration;   // measuring the plant's table
    std::vector<figure2_row> rows;  // a, b, c, d, dm, then the steps
    std::string markdown;           // the table
};

figure2_result make_figure2(const figure2_params& params);

}  // namespace sprune
