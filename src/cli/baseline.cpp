// sprune baseline: a scene unpruned and flattened, unpruned and instanced, and pruned.
#include <unistd.h>

#include <cstdio>

#include "commands.h"
#include "sprune/lab/baseline.h"

namespace sprune::cli {

void add_baseline(CLI::App& command) {
    CLI::App* c = &command;
    auto p = std::make_shared<baseline_params>();
    auto budget = std::make_shared<std::string>();
    c->add_option("scene", p->scene, "JSON scene (e.g. from `sprune generate landscape`)")->required();
    c->add_option("-o,--output", p->dir, "output folder (created; its parent must exist)")->capture_default_str();
    c->add_option("--seeds", p->seeds, "N: renders of each variant, seeds S .. S + N - 1 (noise needs 2)")
        ->capture_default_str();
    c->add_option("--seed", p->seed, "S: the first sample seed")->capture_default_str();
    c->add_option("--width", p->width, "image width (0: the scene's)")->capture_default_str();
    c->add_option("--height", p->height, "image height (0: the scene's)")->capture_default_str();
    c->add_option("--spp", p->spp, "M: M x M samples per pixel (0: the scene's)")->capture_default_str();
    c->add_option("--threads", p->threads, "render threads (0: all)")->capture_default_str();
    c->add_option("--memory-budget", *budget,
                  "bytes a render may need, e.g. 8G (default: 80% of physical memory); a variant estimated "
                  "over it is reported, not rendered");
    c->callback([p, budget, c] {
        if (c->count("--memory-budget")) p->memory_budget = parse_byte_size(*budget);
        // One line a variant, on a terminal only: a large scene takes minutes.
        if (::isatty(2))
            p->progress = [](const baseline_variant& v, size_t index) {
                std::fprintf(stderr, "[%zu/3] %s: %s\n", index + 1, to_string(v.kind),
                             v.rendered() ? "rendered" : v.reason.c_str());
            };
        baseline_result r = run_baseline(*p);
        std::printf("%s\n%s\nwrote %s/baseline.csv, baseline.md and the first seed's PNGs\n", r.table.c_str(),
                    r.summary.c_str(), p->dir.c_str());
    });
}

}  // namespace sprune::cli
