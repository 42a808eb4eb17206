// sprune figure2: the paper's Figure 2, reproduced and measured.
#include <cstdio>

#include "commands.h"
#include "sprune/lab/figure2.h"

namespace sprune::cli {

void add_figure2(CLI::App& command) {
    CLI::App* c = &command;
    auto p = std::make_shared<figure2_params>();
    c->add_option("-o,--output", p->dir, "output folder")->capture_default_str();
    c->add_option("--leaves", p->leaves, "leaves of the built-in plant")->capture_default_str();
    c->add_option("--u", p->u, "fraction of leaves kept in the distant view")->capture_default_str();
    c->add_option("--z", p->z, "scaled distance of the distant view")->capture_default_str();
    c->add_option("--height", p->height, "distant view size in pixels")->capture_default_str();
    c->add_option("--closeup", p->closeup, "close-up size in pixels")->capture_default_str();
    c->add_option("--spp", p->spp, "M: M x M samples per pixel (kmax = M * M)")->capture_default_str();
    c->add_option("--seed", p->seed, "seed of the plant and the samples")->capture_default_str();
    c->callback([p] {
        figure2_result r = make_figure2(*p);
        std::printf("Figure 2: %llu leaves, u = %g at z = %g (h = %.4g, distance %.4g), %dx%d spp; the plant "
                    "calibrated in %.1f s (%llu builds, %.3g M rays)\n\n%s\n",
                    (unsigned long long)p->leaves, p->u, p->z, r.h, r.distance, p->spp, p->spp,
                    r.calibration.seconds, (unsigned long long)r.calibration.builds,
                    double(r.calibration.rays) * 1e-6, r.markdown.c_str());
        std::printf("wrote %s/figure2.png (the picture), figure2.md and figure2.json (the table), and "
                    "the images as EXR\n", p->dir.c_str());
    });
}

}  // namespace sprune::cli
