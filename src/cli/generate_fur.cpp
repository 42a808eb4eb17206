// sprune generate fur: the fur ball, prepared straight into a .sprune file.
#include <chrono>
#include <cstdio>

#include "commands.h"
#include "sprune/fur.h"
#include "sprune/pipeline.h"

namespace sprune::cli {

void add_generate_fur(CLI::App& generate) {
    auto* fur = generate.add_subcommand("fur", "a ball of fur: strands grown on a sphere, clumped and curled, two colours (.sprune)");
    auto params = std::make_shared<fur_params>();
    auto output = std::make_shared<std::string>();
    auto curve = std::make_shared<std::string>(to_string(params->curve));
    fur->add_option("-o,--output", *output, "output .sprune file")->required();
    fur->add_option("--strands", params->strands, "number of strands")->capture_default_str();
    fur->add_option("--seed", params->seed, "random seed (of the strands and of the order)")->capture_default_str();
    fur->add_option("--radius", params->radius, "the body's radius")->capture_default_str();
    fur->add_option("--length", params->length, "mean strand length, in radii")->capture_default_str();
    fur->add_option("--width", params->width, "root width (0: half the roots' mean spacing)")->capture_default_str();
    fur->add_option("--points", params->points, "control points a strand")->capture_default_str();
    fur->add_option("--curve", *curve, "linear (polylines) or bspline")->capture_default_str();
    fur->add_option("--clumping", params->clumping, "[0, 1]: how far tips are drawn to their clump's")->capture_default_str();
    fur->add_option("--curl", params->curl, "the curl's radius at the tip, in strand lengths")->capture_default_str();
    fur->callback([params, output, curve] {
        auto start = std::chrono::steady_clock::now();
        params->curve = parse_element_kind(*curve);
        prepare_params prepare;
        prepare.seed = params->seed;
        prepare.strand_type = "fur";
        element_set set = prepare_strands(generate_fur(*params), prepare);
        write_sprune(*output, set, {prepare.order, prepare.seed});
        double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::printf("wrote %s: %zu strands, %zu control points, in %.2f s\n", output->c_str(), set.elements.size(),
                    set.vertices.size(), seconds);
    });
}

}  // namespace sprune::cli
