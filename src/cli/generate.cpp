// sprune generate plant: the built-in procedural plant as a PLY.
#include <cstdio>

#include "commands.h"
#include "sprune/generate.h"

namespace sprune::cli {

void add_generate(CLI::App& app) {
    auto* generate = app.add_subcommand("generate", "make a built-in model");
    generate->require_subcommand(1);
    auto* plant = generate->add_subcommand("plant", "a bush of leaves on branching stems (Figure 1)");
    auto params = std::make_shared<plant_params>();
    auto output = std::make_shared<std::string>();
    plant->add_option("--leaves", params->leaves, "number of leaves")->capture_default_str();
    plant->add_option("--seed", params->seed, "random seed")->capture_default_str();
    plant->add_option("--height", params->height, "plant height in world units")->capture_default_str();
    plant->add_option("--leaf-size", params->leaf_size, "leaf length relative to the default")->capture_default_str();
    plant->add_option("-o,--output", *output, "output PLY")->required();
    plant->callback([params, output] {
        mesh m = generate_plant(*params);
        write_ply(*output, m);
        std::printf("wrote %s: %zu leaves, %zu vertices\n", output->c_str(), m.face_count(),
                    m.positions.size());
    });
}

}  // namespace sprune::cli
