// What Embree holds for one tree of 214,000 leaf quads (maple-sized): a
// minimal Embree program (the file's faces and a copy of its positions as
// shared buffers of one quad mesh, one commit) against sprune's render of
// the same unpruned tree, with Embree's quads (default and compact BVH) and
// with packed faces. Counters, per quad: Embree's peak (its memory
// monitor, the build's scratch included) and what it holds after the
// build, and the positions' or packed faces' own bytes. Run:
//   build/sprune_bench --benchmark_filter=EmbreeBytes
#include <benchmark/benchmark.h>
#include <embree3/rtcore.h>

#include <atomic>
#include <filesystem>
#include <unistd.h>
#include <vector>

#include "sprune/file.h"
#include "sprune/pipeline.h"
#include "sprune/plant.h"
#include "sprune/render/render.h"

using namespace sprune;

namespace {

constexpr uint64_t tree_leaves = 214000;

std::string tree_path() {
    return (std::filesystem::temp_directory_path() / ("sprune-bench-tree-" + std::to_string(getpid()) + ".sprune"))
        .string();
}

const std::string& tree() {
    static const std::string path = [] {
        write_sprune(tree_path(), prepare_elements(generate_plant({.leaves = tree_leaves, .seed = 7}), {}), {});
        return tree_path();
    }();
    return path;
}

struct remove_tree_at_exit {
    ~remove_tree_at_exit() {
        std::error_code ec;
        std::filesystem::remove(tree_path(), ec);
    }
} cleanup_tree;

struct monitor {
    std::atomic<int64_t> now{0}, peak{0};
    static bool on_memory(void* self, ssize_t bytes, bool) {
        auto* m = static_cast<monitor*>(self);
        const int64_t n = m->now.fetch_add(bytes) + bytes;
        int64_t p = m->peak.load();
        while (n > p && !m->peak.compare_exchange_weak(p, n)) {
        }
        return true;
    }
};

void report(benchmark::State& state, double quads, double peak, double held, double own) {
    state.counters["quads"] = quads;
    state.counters["embree_peak_B_per_quad"] = peak / quads;
    state.counters["embree_held_B_per_quad"] = held / quads;
    state.counters["own_B_per_quad"] = own / quads;
}

// The minimal loop: one quad mesh over the file's faces and a position copy.
void minimal_loop(benchmark::State& state, bool compact) {
    sprune_reader reader(tree());
    const element_prefix prefix = reader.prefix(reader.info().element_count);
    std::vector<float> positions(3 * prefix.vertices.size() + 1);  // Embree reads 16 bytes at the last
    for (size_t i = 0; i < prefix.vertices.size(); ++i) {
        positions[3 * i] = prefix.vertices[i].position.x;
        positions[3 * i + 1] = prefix.vertices[i].position.y;
        positions[3 * i + 2] = prefix.vertices[i].position.z;
    }
    double peak = 0, held = 0;
    for (auto _ : state) {
        monitor m;
        RTCDevice device = rtcNewDevice(nullptr);
        rtcSetDeviceMemoryMonitorFunction(device, &monitor::on_memory, &m);
        RTCScene scene = rtcNewScene(device);
        rtcSetSceneFlags(scene, compact ? RTC_SCENE_FLAG_COMPACT : RTC_SCENE_FLAG_NONE);
        RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_QUAD);
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT4, prefix.faces.data(), 0,
                                   sizeof(face), prefix.faces.size());
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, positions.data(), 0,
                                   3 * sizeof(float), prefix.vertices.size());
        rtcCommitGeometry(g);
        rtcAttachGeometry(scene, g);
        rtcReleaseGeometry(g);
        rtcCommitScene(scene);
        peak = double(m.peak.load());
        held = double(m.now.load());
        rtcReleaseScene(scene);
        rtcReleaseDevice(device);
    }
    report(state, double(prefix.faces.size()), peak, held, double(positions.size() * sizeof(float)));
}

// sprune's render of the whole tree, a small image: the build is the same
// whatever the image's size.
void sprune_render(benchmark::State& state, compact_mode compact, compact_mode packing) {
    render_scene scene;
    const vec3f centre = sprune_reader(tree()).info().bounds.center();
    scene.cam.look_at = centre;
    scene.cam.position = centre - vec3f{0, 30, 0};
    scene.cam.width = scene.cam.height = 32;
    scene.settings.spp = 1;
    scene.settings.compact = compact;
    scene.settings.packing = packing;
    scene.settings.progress = false;
    render_object object;
    object.file = tree();
    object.prune = false;
    scene.objects.push_back(object);
    render_stats st;
    for (auto _ : state) st = render(scene).stats;
    report(state, double(st.triangles) / 2, double(st.embree_bytes), double(st.embree_bytes_current),
           double(st.vertex_bytes));
}

void BM_EmbreeBytesMinimalLoop(benchmark::State& state) { minimal_loop(state, false); }
void BM_EmbreeBytesMinimalLoopCompact(benchmark::State& state) { minimal_loop(state, true); }
void BM_EmbreeBytesSpruneQuads(benchmark::State& state) { sprune_render(state, compact_mode::off, compact_mode::off); }
void BM_EmbreeBytesSpruneQuadsCompact(benchmark::State& state) {
    sprune_render(state, compact_mode::on, compact_mode::off);
}
void BM_EmbreeBytesSprunePacked(benchmark::State& state) { sprune_render(state, compact_mode::on, compact_mode::on); }

}  // namespace

BENCHMARK(BM_EmbreeBytesMinimalLoop)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
BENCHMARK(BM_EmbreeBytesMinimalLoopCompact)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
BENCHMARK(BM_EmbreeBytesSpruneQuads)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
BENCHMARK(BM_EmbreeBytesSpruneQuadsCompact)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
BENCHMARK(BM_EmbreeBytesSprunePacked)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
