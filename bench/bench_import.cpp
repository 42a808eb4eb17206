// Import speed: read_ply and find_elements on a generated binary PLY of
// 1,000,000 quads (250,000 leaves of 2 x 2 quads each).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "sprune/elements.h"
#include "sprune/mesh.h"

namespace {

constexpr int leaf_count = 250'000;  // 4 quads each: 1,000,000 faces

// A 3 x 3 grid of vertices per leaf, leaves scattered on a 500 x 500 grid.
sprune::mesh make_leaves() {
    sprune::mesh m;
    m.positions.reserve(size_t(leaf_count) * 9);
    m.colors.reserve(size_t(leaf_count) * 9);
    m.face_sizes.reserve(size_t(leaf_count) * 4);
    m.face_indices.reserve(size_t(leaf_count) * 16);
    for (int leaf = 0; leaf < leaf_count; ++leaf) {
        const float x0 = float(leaf % 500), y0 = float(leaf / 500);
        const uint32_t base = static_cast<uint32_t>(m.positions.size());
        for (int j = 0; j < 3; ++j)
            for (int i = 0; i < 3; ++i) {
                m.positions.push_back(
                    {x0 + 0.1f * float(j), y0 + 0.4f * float(i), 0.05f * float(i * j)});
                m.colors.push_back({0.1f, 0.3f + 0.1f * float(i), 0.1f});
            }
        for (uint32_t j = 0; j < 2; ++j)
            for (uint32_t i = 0; i < 2; ++i) {
                const uint32_t corner = base + j * 3 + i;
                m.face_sizes.push_back(4);
                m.face_indices.insert(m.face_indices.end(),
                                      {corner, corner + 1, corner + 4, corner + 3});
            }
    }
    return m;
}

// Written once, on first use, and removed at exit. The name is kept in a
// buffer that outlives static destruction, for the atexit handler.
char leaves_file[64];

const char* leaves_path() {
    static const bool written = [] {
        std::snprintf(leaves_file, sizeof leaves_file, "/tmp/sprune-bench-import-%d.ply",
                      int(::getpid()));
        sprune::write_ply(leaves_file, make_leaves());
        std::atexit([] { std::remove(leaves_file); });
        return true;
    }();
    (void)written;
    return leaves_file;
}

void BM_read_ply_1M_quads(benchmark::State& state) {
    const std::string path = leaves_path();
    size_t faces = 0;
    for (auto _ : state) {
        sprune::mesh m = sprune::read_ply(path);
        faces = m.face_count();
        benchmark::DoNotOptimize(m.positions.data());
    }
    state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(faces));
}
BENCHMARK(BM_read_ply_1M_quads)->Unit(benchmark::kMillisecond);

void BM_find_elements_1M_quads(benchmark::State& state) {
    const sprune::mesh m = sprune::read_ply(leaves_path());
    for (auto _ : state) {
        sprune::element_set set = sprune::find_elements(m, {});
        benchmark::DoNotOptimize(set.elements.data());
    }
    state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(m.face_count()));
}
BENCHMARK(BM_find_elements_1M_quads)->Unit(benchmark::kMillisecond);

void BM_find_elements_welded_1M_quads(benchmark::State& state) {
    const sprune::mesh m = sprune::read_ply(leaves_path());
    sprune::find_params params;
    params.weld = 1e-4;
    for (auto _ : state) {
        sprune::element_set set = sprune::find_elements(m, params);
        benchmark::DoNotOptimize(set.elements.data());
    }
    state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(m.face_count()));
}
BENCHMARK(BM_find_elements_welded_1M_quads)->Unit(benchmark::kMillisecond);

}  // namespace
