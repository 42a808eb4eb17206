// sprune generate field: the grass field, prepared straight into a .sprune file.
// sprune generate meadow: instances of a patch of grass strands as a JSON scene.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "commands.h"
#include "sprune/field.h"
#include "sprune/meadow.h"
#include "sprune/pipeline.h"

namespace sprune::cli {

void add_generate_field(CLI::App& generate) {
    auto* field = generate.add_subcommand(
        "field", "a strip of grass reaching from the camera to the horizon, one object (.sprune)");
    auto params = std::make_shared<field_params>();
    auto output = std::make_shared<std::string>();
    field->add_option("-o,--output", *output, "output .sprune file")->required();
    field->add_option("--blades", params->blades, "number of blades")->capture_default_str();
    field->add_option("--width", params->width, "metres across x, centred on x = 0")->capture_default_str();
    field->add_option("--length", params->length, "metres along +y from y = 0")->capture_default_str();
    field->add_option("--seed", params->seed, "random seed (of the blades and of the order)")
        ->capture_default_str();
    auto curves = std::make_shared<bool>(false);
    field->add_flag("--curves", *curves, "blades as strands (polylines of 3 points with widths), not polygons");
    field->callback([params, output, curves] {
        auto start = std::chrono::steady_clock::now();
        prepare_params prepare;
        prepare.seed = params->seed;
        prepare.type = "grass";
        prepare.strand_type = "grass";
        prepare.mode = scale_mode::width;  // blades are thinned, not shortened
        element_set set = *curves ? prepare_strands(generate_field_strands(*params), prepare)
                                  : prepare_elements(generate_field(*params), prepare);
        write_sprune(*output, set, {prepare.order, prepare.seed});
        double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::printf("wrote %s: %zu blades%s, %zu vertices, %g x %g m, in %.2f s\n", output->c_str(),
                    set.elements.size(), *curves ? " as strands" : "", set.vertices.size(), params->width,
                    params->length, seconds);
    });

    auto* meadow = generate.add_subcommand(
        "meadow", "a meadow of grass strands: instances of one patch to the horizon, as a JSON scene");
    auto grass = std::make_shared<meadow_params>();
    auto scene = std::make_shared<std::string>();
    meadow->add_option("-o,--output", *scene, "output JSON scene (the patch's .sprune file goes beside it)")
        ->required();
    meadow->add_option("--blades", grass->blades, "blades over all instances (TOTAL)")->capture_default_str();
    meadow->add_option("--patch-blades", grass->patch_blades, "blades of the patch")->capture_default_str();
    meadow->add_option("--patch", grass->patch, "metres a side of the patch")->capture_default_str();
    meadow->add_option("--seed", grass->seed, "random seed")->capture_default_str();
    meadow->add_option("--width", grass->width, "image width")->capture_default_str();
    meadow->add_option("--height", grass->height, "image height")->capture_default_str();
    meadow->add_option("--spp", grass->spp, "m: m x m samples per pixel")->capture_default_str();
    meadow->callback([grass, scene] {
        const meadow_stats stats = write_meadow(*scene, *grass);
        double far = 0;
        for (const meadow_patch& p : stats.patches) far = std::max(far, std::hypot(p.x, p.y));
        std::printf("wrote %s: %zu patches of %llu blades (%g m a side), %llu blades, to %.1f m, in %.2f s\n",
                    scene->c_str(), stats.patches.size(), (unsigned long long)grass->patch_blades, grass->patch,
                    (unsigned long long)stats.blades, far, stats.seconds);
    });
}

}  // namespace sprune::cli
