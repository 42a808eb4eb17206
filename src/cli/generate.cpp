// sprune generate plant: the built-in procedural plant as a PLY.
// sprune generate landscape: instances of a few prepared plants as a JSON scene.
#include <cstdio>

#include "commands.h"
#include "sprune/plant.h"
#include "sprune/landscape.h"

namespace sprune::cli {

void add_generate(CLI::App& command) {
    CLI::App* generate = &command;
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
    auto* landscape = generate->add_subcommand(
        "landscape", "a field of plant instances to the horizon, as a JSON scene for `sprune render`");
    auto land = std::make_shared<landscape_params>();
    auto scene = std::make_shared<std::string>();
    landscape->add_option("-o,--output", *scene, "output JSON scene (the .sprune files go beside it)")->required();
    landscape->add_option("--leaves", land->leaves, "leaves over all instances (TOTAL)")->capture_default_str();
    landscape->add_option("--species", land->species, "distinct plant shapes (K)")->capture_default_str();
    landscape->add_option("--seed", land->seed, "random seed")->capture_default_str();
    landscape->add_option("--leaves-per-shape", land->leaves_per_shape, "leaves of each species' plant")
        ->capture_default_str();
    landscape->add_option("--spacing", land->spacing, "metres: one plant per spacing^2 of ground")
        ->capture_default_str();
    landscape->add_option("--variation", land->variation,
                          "per-instance wind bend and element jitter (0: none, 1: production-like); makes "
                          "every instance unique, so none is instanced")
        ->capture_default_str();
    landscape->add_option("--width", land->width, "image width")->capture_default_str();
    landscape->add_option("--height", land->height, "image height")->capture_default_str();
    landscape->add_option("--spp", land->spp, "m: m x m samples per pixel")->capture_default_str();
    landscape->callback([land, scene] {
        landscape_stats stats = write_landscape(*scene, *land);
        std::printf("wrote %s: %zu instances of %llu species (%llu leaves each), %llu leaves, "
                    "distances %.1f to %.1f m, in %.2f s\n",
                    scene->c_str(), stats.layout.instances.size(),
                    (unsigned long long)stats.layout.species_used, (unsigned long long)land->leaves_per_shape,
                    (unsigned long long)stats.instance_leaves, land->near_distance, stats.layout.far_distance,
                    stats.seconds);
    });
    add_generate_field(*generate);
    add_generate_fur(*generate);
}

}  // namespace sprune::cli
