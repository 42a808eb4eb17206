// sprune demo: the main job on a built-in default. Generates the plant,
// prepares it, prunes it at several distances and prints what was kept.
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "commands.h"
#include "sprune/plant.h"
#include "sprune/pipeline.h"

namespace sprune::cli {

void add_demo(CLI::App& command) {
    CLI::App* c = &command;
    auto dir = std::make_shared<std::string>("out/demo");
    auto plant = std::make_shared<plant_params>();
    auto params = std::make_shared<prune_params>();
    c->add_option("-o,--output", *dir, "output folder")->capture_default_str();
    c->add_option("--leaves", plant->leaves, "leaves of the plant")->capture_default_str();
    add_prune_flags(*c, *params);
    c->callback([=] {
        namespace fs = std::filesystem;
        std::error_code ec;
        fs::create_directories(*dir, ec);
        if (ec) throw error(*dir + ": cannot create folder: " + ec.message());
        std::string ply = *dir + "/plant.ply", sp = *dir + "/plant.sprune";
        auto start = std::chrono::steady_clock::now();
        write_ply(ply, generate_plant(*plant));
        prepare_stats s = prepare_file(ply, sp, {});
        double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::printf("plant: %llu leaves found as elements, prepared in %.2f s -> %s\n",
                    (unsigned long long)s.elements, seconds, sp.c_str());
        sprune_reader file(sp);
        std::printf("%8s %8s %10s %10s %8s %10s  %s\n", "z", "u", "kept", "total", "alpha", "k",
                    "output");
        for (double z : {1.0, 2.0, 3.0, 10.0, 30.0, 100.0}) {
            view_spec view;
            view.z = z;
            pruned_object pruned = prune_file(file, view, *params);
            char name[64];
            std::snprintf(name, sizeof name, "/pruned_z%g.ply", z);
            write_ply(*dir + name, to_mesh(pruned.prefix.faces, pruned.vertices, pruned.normals));
            const prune_plan& p = pruned.plan;
            std::printf("%8.3g %8.4f %10llu %10llu %8.4f %10.4g  %s%s\n", p.z, p.region.u,
                        (unsigned long long)p.kept, (unsigned long long)p.total, p.alpha, p.k,
                        dir->c_str(), name);
        }
    });
}

}  // namespace sprune::cli
