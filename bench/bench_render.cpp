// Rays per second of the renderer on the built-in 320,000-leaf plant, unpruned
// and pruned to u = 0.1, same camera, small image. The rate
// counts primary and shadow rays of the image's pass only (not the build);
// build_s is the time to read, prune and build Embree's BVH.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <unistd.h>

#include "sprune/file.h"
#include "sprune/plant.h"
#include "sprune/pipeline.h"
#include "sprune/render/render.h"

using namespace sprune;

namespace {

// The plant's .sprune file, written once per process to the temp folder.
const std::string& plant_path() {
    static const std::string path = [] {
        std::string p = (std::filesystem::temp_directory_path() /
                         ("sprune-bench-plant-" + std::to_string(getpid()) + ".sprune"))
                            .string();
        write_sprune(p, prepare_elements(generate_plant({}), {}), {});
        return p;
    }();
    return path;
}

struct remove_at_exit {
    ~remove_at_exit() {
        std::error_code ec;
        std::filesystem::remove(std::filesystem::temp_directory_path() /
                                    ("sprune-bench-plant-" + std::to_string(getpid()) + ".sprune"),
                                ec);
    }
} cleanup;

void render_plant(benchmark::State& state, double u, compact_mode compact) {
    render_scene scene;
    vec3f centre = sprune_reader(plant_path()).info().bounds.center();
    scene.cam.look_at = centre;
    scene.cam.position = centre - vec3f{0, 4, 0};  // the plant fills most of the frame
    scene.cam.width = scene.cam.height = int(state.range(0));
    scene.settings.spp = 4;
    scene.settings.compact = compact;
    render_object object;
    object.file = plant_path();
    if (u >= 1) object.prune = false;
    else object.view.u = u;
    scene.objects.push_back(object);
    double rays_per_second = 0, build = 0, embree = 0;
    uint64_t loaded = 0;
    for (auto _ : state) {
        render_result r = render(scene);
        benchmark::DoNotOptimize(r.img.rgba.data());
        rays_per_second += r.stats.rays_per_second;
        build += r.stats.build_seconds;
        embree = double(r.stats.embree_bytes);
        loaded = r.stats.elements_loaded;
    }
    state.counters["rays_per_s"] = benchmark::Counter(rays_per_second, benchmark::Counter::kAvgIterations);
    state.counters["build_s"] = benchmark::Counter(build, benchmark::Counter::kAvgIterations);
    state.counters["embree_MiB"] = embree / (1 << 20);
    state.counters["elements"] = double(loaded);
}

void BM_RenderPlantUnpruned(benchmark::State& state) { render_plant(state, 1, compact_mode::off); }
void BM_RenderPlantPruned(benchmark::State& state) { render_plant(state, 0.1, compact_mode::off); }
void BM_RenderPlantUnprunedCompact(benchmark::State& state) { render_plant(state, 1, compact_mode::on); }

}  // namespace

BENCHMARK(BM_RenderPlantUnpruned)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderPlantPruned)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderPlantUnprunedCompact)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();
