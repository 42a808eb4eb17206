// sprune: plots drawn by gnuplot from the library's own numbers: the
// paper's curves and a sequence's flicker. Each
// plot is a CSV of the values, a gnuplot script beside it that reads it
// (`gnuplot NAME.gp` in its folder redraws NAME.png), and the PNG.
#pragma once

#include <string>
#include <vector>

#include "sprune/render/flicker.h"

namespace sprune {

// The paper's Figures 3, 4 and 6, computed with prune.h's functions:
//   figure3: u = unpruned_fraction(z, h) against z in [1, 100], log z, one
//            curve per h;
//   figure4: s = area_scale(make_transition(u, t), x) against x in [0, 1],
//            for each u, abruptly (t = 0, panel a) and gradually (t =
//            transition, panel b: the paper's orange u = 0.3 and yellow
//            u = 0.5 lines with t = 0.1);
//   figure6: alpha = contrast_alpha(u(z, h), z, k1, kmax) against z in
//            [1, 100], log z, one curve per h.
struct curves_params {
    std::string dir = "out/curves";   // written: figureN.csv, figureN.gp and (plot) figureN.png
    std::vector<double> h = {2, 3, 5, 10};  // Figures 3 and 6; each > 1
    std::vector<double> u = {0.3, 0.5};     // Figure 4; each in (0, 1]
    double transition = 0.1;                // Figure 4b; (0, 0.5]
    double k1 = 1, kmax = 121;              // Figure 6 (the paper's); > 0, >= 1
    int samples = 201;                      // points per curve of z (evenly in log z), >= 2
    bool plot = true;                       // run gnuplot (throws error if it is missing)
};
// Throws error naming the parameter if any is out of range.
void validate(const curves_params& params);

// The z of Figures 3 and 6: 100^(i / (samples - 1)), exactly 1 and 100 at
// the ends and 10 in the middle (odd samples).
std::vector<double> curve_distances(int samples);
// The x of Figure 4: i / 1000 for i = 0 .. 1000, plus, for each u, the
// largest double below u (abrupt pruning steps down at u, and the plot
// should draw the step upright); increasing.
std::vector<double> curve_positions(const std::vector<double>& u);

// Writes the CSVs and scripts (and PNGs) into params.dir, created if
// needed; returns the paths written. The CSV columns: z (or x), then one
// per curve named by its parameters ("u_h3", "s_t0_u0.3", "s_t0.1_u0.3",
// "alpha_h3"); numbers with 17 significant digits, so that they read back
// as the exact doubles computed.
std::vector<std::string> write_curves(const curves_params& params);

// The flicker of a sequence as a plot: per frame, mean_rel_error and the
// frame-to-frame change, the flicker in the title. Writes the script (the
// data inside it) as png's name with .gp, then runs gnuplot. Throws error
// when gnuplot is missing or fails.
void plot_flicker(const flicker_result& result, const std::string& png, const std::string& title);

}  // namespace sprune
