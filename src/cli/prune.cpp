// sprune prune: the kept, scaled and recoloured elements as a mesh (PLY, OBJ, glTF).
#include <cstdio>

#include "commands.h"
#include "sprune/pipeline.h"

namespace sprune::cli {

void add_prune(CLI::App& command) {
    CLI::App* c = &command;
    auto params = std::make_shared<prune_params>();
    auto view = std::make_shared<view_spec>();
    auto input = std::make_shared<std::string>();
    auto output = std::make_shared<std::string>();
    auto json = std::make_shared<bool>(false);
    c->add_option("input", *input, ".sprune file")->required();
    c->add_option("-o,--output", *output, "output mesh: .ply, .obj, .glb or .gltf, by name")->required();
    add_view_flags(*c, *view);
    add_prune_flags(*c, *params);
    c->add_flag("--no-table{false}", params->use_table,
                "ignore the file's calibration table (1/u and equation 17 with the estimated k1)");
    c->add_flag("--json", *json, "print the plan as JSON");
    c->callback([=] {
        if (view->u == 0 && view->z == 0 && view->distance == 0)
            throw error("give one of --u, --z or --distance");
        refuse_overwrite(*input, *output);
        sprune_reader file(*input);
        pruned_object pruned = prune_file(file, *view, *params);
        write_mesh(*output, to_mesh(pruned, file.info().types));
        const prune_plan& p = pruned.plan;
        warn_if_pruned_whole(*input, p.region, p.total);
        if (*json) {
            nlohmann::json j = plan_json(p);
            j["output"] = *output;
            std::printf("%s\n", j.dump(2).c_str());
        } else {
            std::printf("z %.4g: u %.4g, kept %llu of %llu, alpha %.4f, k %.4g; wrote %s\n", p.z,
                        p.region.u, (unsigned long long)p.kept, (unsigned long long)p.total,
                        p.alpha, p.k, output->c_str());
        }
    });
}

}  // namespace sprune::cli
