// sprune plot curves: the paper's Figures 3, 4 and 6 from the library's functions.
#include <cstdio>

#include "commands.h"
#include "sprune/lab/plots.h"

namespace sprune::cli {

void add_plot(CLI::App& command) {
    CLI::App* plot = &command;
    plot->require_subcommand(1);
    auto* curves = plot->add_subcommand(
        "curves", "the paper's Figure 3 (u against z), 4 (s against x) and 6 (alpha against z), as CSV and PNG");
    auto p = std::make_shared<curves_params>();
    auto no_plot = std::make_shared<bool>(false);
    curves->add_option("-o,--output", p->dir, "output folder (created if needed)")->required();
    curves->add_option("--h", p->h, "Figures 3 and 6: the values of h")->capture_default_str();
    curves->add_option("--u", p->u, "Figure 4: the values of u")->capture_default_str();
    curves->add_option("--transition,-t", p->transition, "Figure 4b: the transition half-size t")
        ->capture_default_str();
    curves->add_option("--k1", p->k1, "Figure 6: elements per pixel at z = 1")->capture_default_str();
    curves->add_option("--kmax", p->kmax, "Figure 6: most elements a pixel sees")->capture_default_str();
    curves->add_option("--samples", p->samples, "points per curve of z")->capture_default_str();
    curves->add_flag("--no-plot", *no_plot, "write the CSVs and gnuplot scripts only");
    curves->callback([p, no_plot] {
        p->plot = !*no_plot;
        std::vector<std::string> written = write_curves(*p);
        std::printf("wrote %zu files in %s:", written.size(), p->dir.c_str());
        for (const std::string& file : written) std::printf(" %s", file.c_str());
        std::printf("\n");
    });
}

}  // namespace sprune::cli
