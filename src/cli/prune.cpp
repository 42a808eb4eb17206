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
    auto light = std::make_shared<std::vector<std::vector<float>>>(3);  // sun direction, sun colour, sky
    c->add_flag("--no-bake{false}", params->light.bake,
                "bake no shading into the colours (for a renderer without shadows or sky occlusion)");
    c->add_option("--sun-dir", (*light)[0], "bake the shading for a sun toward x,y,z (the file's frame)")
        ->delimiter(',')->expected(3);
    c->add_option("--sun-color", (*light)[1], "with --sun-dir: the sun's colour, r,g,b")->delimiter(',')->expected(3);
    c->add_option("--sky", (*light)[2], "with --sun-dir: the sky's colour, r,g,b")->delimiter(',')->expected(3);
    c->add_flag("--json", *json, "print the plan as JSON");
    c->callback([=] {
        if (view->u == 0 && view->z == 0 && view->distance == 0)
            throw error("give one of --u, --z or --distance");
        const bool sun = c->count("--sun-dir") > 0;
        if ((c->count("--sun-color") || c->count("--sky")) && !sun)
            throw error("--sun-color and --sky need --sun-dir (with no particular sun, the baked ratio is the "
                        "sky's occlusion, whatever the colours)");
        if (sun && !(length(triple((*light)[0], {})) > 0)) throw error("--sun-dir must not be zero");
        params->light.sun_dir = triple((*light)[0], {});
        params->light.sun_color = triple((*light)[1], params->light.sun_color);
        params->light.sky = triple((*light)[2], params->light.sky);
        validate(*params);
        refuse_overwrite(*input, *output);
        sprune_reader file(*input);
        if (sun && !file.info().calibration)
            std::fprintf(stderr, "sprune: warning: %s has no calibration table: --sun-dir bakes nothing\n",
                         input->c_str());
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
