// Opens a .sprune file, prunes it to a fraction u and renders the pruned
// object: a program outside sprune, built against the installed package
// (tests/install/run.cmake checks what it prints; docs/api.md shows it).
//
//   prune_example FILE.sprune U
#include <sprune/pipeline.h>
#include <sprune/render/render.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: prune_example FILE.sprune U\n");
        return 2;
    }
    try {
        // Opening maps the file and checks its header and tables; the
        // elements are read (and their checksums verified) only as a prefix
        // of them is asked for.
        sprune::sprune_reader file(argv[1]);
        const sprune::file_info& info = file.info();
        std::printf("elements %llu\n", static_cast<unsigned long long>(info.element_count));

        // Keep the fraction u: the first ceil((u + t) n) elements, their area
        // scaled and their colours pulled toward their type's mean.
        sprune::view_spec view;
        view.u = std::stod(argv[2]);
        const sprune::prune_params params;  // h = 3, t = 0.1, area and contrast on
        const sprune::pruned_object pruned = sprune::prune_file(file, view, params);
        std::printf("kept %llu\n", static_cast<unsigned long long>(pruned.plan.kept));
        std::printf("alpha %.17g\n", pruned.plan.alpha);

        // Render the same pruned object (sprune::render): 64 x 64 pixels,
        // 2 x 2 samples, the camera in front of the object's bounds.
        sprune::render_scene scene;
        const sprune::vec3f center = info.bounds.center();
        const sprune::vec3f extent = info.bounds.extent();
        const float size = std::max({extent.x, extent.y, extent.z});
        scene.cam.look_at = center;
        scene.cam.position = center + sprune::vec3f{0, -2.5f * size, 0};
        scene.cam.width = scene.cam.height = 64;
        scene.settings.spp = 2;
        scene.settings.progress = false;
        sprune::render_object object;
        object.file = argv[1];
        object.view = view;
        object.params = params;
        object.contrast = sprune::contrast_mode::albedo;  // no calibration pre-pass
        object.visible_area = false;
        scene.objects.push_back(object);
        const sprune::render_result result = sprune::render(scene);
        int covered = 0;
        for (size_t i = 3; i < result.img.rgba.size(); i += 4) covered += result.img.rgba[i] > 0;
        std::printf("rendered %dx%d: %llu elements loaded, %d pixels covered\n", result.img.width,
                    result.img.height,
                    static_cast<unsigned long long>(result.stats.elements_loaded), covered);
    } catch (const std::exception& e) {  // sprune::error, and std::stod's
        std::fprintf(stderr, "prune_example: %s\n", e.what());
        return 1;
    }
    return 0;
}
