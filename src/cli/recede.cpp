// sprune recede: the paper's Figure 7, the plant receding, measured here.
#include <unistd.h>

#include <chrono>
#include <cstdio>

#include "commands.h"
#include "sprune/lab/figure7.h"

namespace sprune::cli {

void add_recede(CLI::App& command) {
    CLI::App* c = &command;
    auto p = std::make_shared<figure7_params>();
    auto no_plot = std::make_shared<bool>(false);
    c->add_option("-o,--output", p->dir, "output folder")->capture_default_str();
    c->add_option("--frames", p->frames, "N: distances evenly spaced in log z from 1 to 100 (z = 10 added if missing)")
        ->capture_default_str();
    c->add_option("--leaves", p->leaves, "leaves of the built-in plant")->capture_default_str();
    c->add_option("--width", p->width, "image width in pixels")->capture_default_str();
    c->add_option("--height", p->height, "image height in pixels (z is measured in its pixels)")->capture_default_str();
    c->add_option("--spp", p->spp, "M: M x M samples per pixel (kmax = M * M)")->capture_default_str();
    c->add_option("--h", p->h, "z where half the leaves are pruned")->capture_default_str();
    c->add_option("--seed", p->seed, "seed of the plant and the samples")->capture_default_str();
    c->add_option("--repeats", p->repeats, "renders of each variant at each distance (the fastest is kept)")
        ->capture_default_str();
    c->add_option("--threads", p->threads, "render threads (0: all)")->capture_default_str();
    c->add_flag("--no-plot", *no_plot, "write the tables only (no gnuplot)");
    c->callback([p, no_plot] {
        auto start = std::chrono::steady_clock::now();
        p->plot = !*no_plot;
        // One line a distance, on a terminal only: a default run takes minutes.
        if (::isatty(2))
            p->progress = [](const figure7_row& row, size_t index, size_t count) {
                std::fprintf(stderr, "[%zu/%zu] z = %.3g: unpruned %.2f s, pruned %.2f s (u = %.4f)\n", index + 1,
                             count, row.z, row.unpruned.seconds(), row.pruned.seconds(), row.pruned.u);
            };
        figure7_result r = make_figure7(*p);
        double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::printf("Figure 7: %llu leaves receding from z = 1 to 100, %dx%d, %dx%d spp, h = %g; pruned renders on "
                    "the defaults, corrected by the plant's calibration table (no unpruned pre-pass); each render "
                    "in its own child process\n\n%s\n%s\n",
                    (unsigned long long)p->leaves, p->width, p->height, p->spp, p->spp, p->h, r.table.c_str(),
                    r.comparison.c_str());
        std::printf("plant generated, prepared and calibrated in %.1f s (calibration %.1f s); whole run %.1f s\n",
                    r.generate_seconds, r.calibration.seconds, wall);
        std::printf("wrote %s/figure7.csv, figure7.md, figure7.gp%s\n", p->dir.c_str(),
                    p->plot ? ", figure7.png" : "");
    });
}

}  // namespace sprune::cli
