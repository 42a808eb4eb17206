// sprune: the paper's Figure 7, measured on this machine: the built-in plant
// receding from z = 1 to z = 100, rendered unpruned and pruned at each
// distance, with the ratios pruned / unpruned of time and memory beside u(z).
//
// Every render runs in a child process of its own (fork, render, send the
// measurements back through a pipe, _exit), and so does the plant's
// generation: the peak resident set (getrusage's ru_maxrss, read by the
// parent from wait4) is a per-process high-water mark, so one process that
// rendered both variants would report the larger one for both. A forked
// child starts with the parent's resident pages, which stay small because
// the parent only plans and writes tables; that shared floor is part of
// every row's peak RSS. The parent never renders, so the children never
// inherit a running thread pool (TBB's workers do not survive fork): call
// make_figure7 from a process that has not rendered yet (`sprune recede`
// does; the tests run it through the command line for this reason).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "sprune/render/calibrate.h"
#include "sprune/render/render.h"

namespace sprune {

struct figure7_row;

struct figure7_params {
    std::string dir = "out/figure7";  // written: plant.sprune, figure7.csv, figure7.md, figure7.png
    uint64_t leaves = 320000;         // of the built-in plant, >= 1
    uint64_t seed = 1;                // of the plant and of the samples
    int frames = 16;  // N >= 2 distances evenly spaced in log z from 1 to 100 (z = 10 added if not among them)
    int width = 320, height = 240;    // pixels, >= 1
    int spp = 4;                      // m: m x m samples per pixel; kmax = m^2
    double h = 3;                     // z where half the elements are pruned (the paper's Appendix)
    int threads = 0;                  // render threads, 0: all
    int repeats = 3;  // renders of each variant at each distance, >= 1: the fastest one's times are
                      // kept (the machine is shared), and the largest memory of any
    bool plot = true;                 // run gnuplot for figure7.png (throws error if it is missing)
    // Called after each distance's two renders (row, its index, the row count); may be empty.
    std::function<void(const figure7_row&, size_t, size_t)> progress;
};
// Throws error naming the parameter if any is out of range.
void validate(const figure7_params& params);

// The distances: frames values 100^(i / (frames - 1)), i = 0 .. frames - 1,
// exact at 1, 10 (when 2 i = frames - 1) and 100, plus 10 itself when it is
// not among them; increasing. Throws error if frames < 2.
std::vector<double> figure7_distances(int frames);

// Where the plant is and how big its elements are: what placing the camera
// at a scaled distance needs.
struct figure7_view {
    std::string file;         // the plant's .sprune file
    vec3f centre;             // its bounds centre
    double element_size = 1;  // sqrt(total area / n), world units
    int width = 320, height = 240, spp = 4, threads = 0;
    double h = 3;
    uint64_t seed = 1;
};
figure7_view make_figure7_view(const std::string& file, const figure7_params& params);

// The receding plant's file: the built-in plant of this many leaves, its
// shape and its order both seeded by seed (Figure 7 and the movie share it),
// with its calibration table measured (sprune calibrate's defaults). Returns
// the calibration's report.
calibrate_report write_receding_plant(const std::string& file, uint64_t leaves, uint64_t seed);

// The scene of one render: the camera on the -y side of the plant's centre at
// distance = z height element_size / (2 tan(fov / 2)), fov 40 degrees, which
// is scaled distance z. Unpruned: prune = false (u = 1, no correction).
// Pruned: this z forced, h, kmax = spp^2, and the renderer's defaults
// (visible area, shaded contrast), which take their corrections from the
// file's calibration table; a file without one would have them measured by
// unpruned pre-passes, whose cost would hide what the figure measures.
render_scene figure7_scene(const figure7_view& view, double z, bool pruned);

// One render, measured in its own process.
struct figure7_measure {
    double u = 1;                      // fraction unpruned (plan)
    uint64_t kept = 0, total = 0;      // elements loaded, in the object
    double build_seconds = 0, prepass_seconds = 0, render_seconds = 0;  // render_stats
    uint64_t embree_bytes = 0;         // Embree's peak: geometry and BVH
    uint64_t peak_rss_bytes = 0;       // the child process's peak resident set (wait4)
    double coverage = 0;               // mean alpha of the image
    // Where the corrections came from (object_render_stats::calibration:
    // table, measured, formula or none), kept as plain bytes for the pipe.
    char calibration[16] = {};
    double seconds() const { return build_seconds + prepass_seconds + render_seconds; }
    void set_calibration(const std::string& source);
};

struct figure7_row {
    double z = 1;
    figure7_measure unpruned, pruned;
    double time_ratio() const;    // pruned / unpruned
    double embree_ratio() const;
    double rss_ratio() const;
};

struct figure7_result {
    figure7_view view;
    std::vector<figure7_row> rows;  // by increasing z
    double generate_seconds = 0;    // generating, preparing and calibrating the plant (its own child)
    calibrate_report calibration;   // the calibration alone
    double wall_seconds = 0;        // the whole run
    std::string csv;                // figure7.csv's text
    std::string markdown;           // figure7.md's text: settings, the table, the paper's numbers
    std::string table;              // the table alone
    std::string comparison;         // the ratios at z = 10 and 100 beside the paper's
};

// Generates, prepares and calibrates the plant (dir/plant.sprune), renders both variants
// at every distance, writes dir/figure7.csv and dir/figure7.md atomically,
// then (params.plot) dir/figure7.png with gnuplot. Throws error for bad
// parameters, an unusable folder, a failed or killed child (with its z and
// variant), or a missing or failing gnuplot (the tables are written first).
figure7_result make_figure7(const figure7_params& params);

}  // namespace sprune
