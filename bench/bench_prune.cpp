// Pruning throughput from the mapped prefix of a ten-million-element file into
// an output buffer, beside a plain memcpy of the same bytes in the same run.
// The goal: at least half of memcpy's rate.
#include <benchmark/benchmark.h>

#include <cstring>
#include <filesystem>
#include <memory>
#include <vector>

#include "sprune/plant.h"
#include "sprune/pipeline.h"

using namespace sprune;

namespace {

constexpr uint64_t big_n = 10'000'000;

// Ten million single-quad leaves scattered in a box, varied in size and
// colour, already in (random) order: what prepare writes for a large object.
element_set make_big_set(uint64_t n) {
    element_set s;
    s.types.resize(1);
    s.types[0].name = "leaf";
    s.elements.resize(n);
    s.faces.resize(n);
    s.vertices.resize(4 * n);
    uint64_t state = 42;
    auto next = [&] {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        return float(state >> 40) * 0x1.0p-24f;
    };
    double total_area = 0;
    for (uint64_t i = 0; i < n; ++i) {
        vec3f p{next() * 10, next() * 10, next() * 10};
        float len = 0.02f + 0.02f * next(), w = 0.4f * len;
        vec3f c{0.1f + 0.2f * next(), 0.3f + 0.3f * next(), 0.05f};
        uint32_t v = uint32_t(4 * i);
        s.vertices[v + 0] = {p, c};
        s.vertices[v + 1] = {p + vec3f{w / 2, len / 2, 0}, c};
        s.vertices[v + 2] = {p + vec3f{0, len, 0}, c};
        s.vertices[v + 3] = {p + vec3f{-w / 2, len / 2, 0}, c};
        s.faces[i] = {{v, v + 1, v + 2, v + 3}};
        element_record& e = s.elements[i];
        e = {};
        e.pivot = p + vec3f{0, len / 2, 0};
        e.axis = {0, 1, 0};
        e.area = 0.5f * len * w;
        e.first_vertex = v;
        e.first_face = uint32_t(i);
        e.vertex_count = 4;
        e.face_count = 1;
        total_area += e.area;
    }
    s.types[0].count = n;
    s.types[0].total_area = total_area;
    s.types[0].mean_area = total_area / double(n);
    s.types[0].mean_color = {0.2f, 0.45f, 0.05f};
    return s;
}

// The bytes prune_vertices reads for a plan: the kept records and their
// vertices; but where nothing is pruned or recoloured (u = 1, alpha = 1) it
// copies the vertices alone, bit for bit, and reads no record (prune.h).
uint64_t bytes_read(const prune_plan& plan, const element_prefix& prefix) {
    const bool straight_copy = plan.region.u >= 1 && plan.alpha == 1;
    return (straight_copy ? 0 : prefix.elements.size_bytes()) + prefix.vertices.size_bytes();
}

sprune_reader& big_file() {
    static std::unique_ptr<sprune_reader> reader = [] {
        std::string path = (std::filesystem::temp_directory_path() / "sprune-bench-10M.sprune").string();
        bool usable = false;
        try {
            sprune_reader existing(path);
            usable = existing.info().element_count == big_n && existing.verify_all();
        } catch (const error&) {
        }
        if (!usable) write_sprune(path, make_big_set(big_n), {order_method::random, 42});
        return std::make_unique<sprune_reader>(path);
    }();
    return *reader;
}

void BM_Prune(benchmark::State& state) {
    sprune_reader& file = big_file();
    double u = double(state.range(0)) / 1000;
    prune_plan plan = make_plan(file.info().types, file.info().element_count, file.info().bounds,
                                {.u = u}, {});
    element_prefix prefix = file.prefix(plan.kept);  // checksums verified here, once
    std::vector<vertex> out(prefix.vertices.size());
    for (auto _ : state) {
        prune_vertices(plan, prefix.elements, prefix.vertices, prefix.normals, out, {});
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
    }
    uint64_t bytes = bytes_read(plan, prefix);
    state.SetItemsProcessed(int64_t(state.iterations() * plan.kept));
    state.SetBytesProcessed(int64_t(state.iterations() * bytes));
    state.counters["kept"] = double(plan.kept);
}

// memcpy of exactly the bytes the prune loop reads (records and vertices;
// the vertices alone at u = 1, as the loop's straight copy).
void BM_MemcpyBaseline(benchmark::State& state) {
    sprune_reader& file = big_file();
    double u = double(state.range(0)) / 1000;
    prune_plan plan = make_plan(file.info().types, file.info().element_count, file.info().bounds,
                                {.u = u}, {});
    element_prefix prefix = file.prefix(plan.kept);
    uint64_t verts = prefix.vertices.size_bytes(), records = bytes_read(plan, prefix) - verts;
    std::vector<uint8_t> out(records + verts);
    for (auto _ : state) {
        std::memcpy(out.data(), prefix.elements.data(), records);
        std::memcpy(out.data() + records, prefix.vertices.data(), verts);
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
    }
    state.SetItemsProcessed(int64_t(state.iterations() * plan.kept));
    state.SetBytesProcessed(int64_t(state.iterations() * (records + verts)));
}

// u in thousandths: 1, 0.1, 0.01.
BENCHMARK(BM_Prune)->Arg(1000)->Arg(100)->Arg(10)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MemcpyBaseline)->Arg(1000)->Arg(100)->Arg(10)->Unit(benchmark::kMillisecond)->UseRealTime();

// prepare of the built-in plant: element finding, stratified order, reorder.
void BM_PreparePlant(benchmark::State& state) {
    mesh plant = generate_plant({.leaves = uint64_t(state.range(0))});
    for (auto _ : state) {
        element_set set = prepare_elements(plant, {});
        benchmark::DoNotOptimize(set.elements.data());
    }
    state.SetItemsProcessed(int64_t(state.iterations() * state.range(0)));
}
BENCHMARK(BM_PreparePlant)->Arg(320000)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_StratifiedOrder(benchmark::State& state) {
    mesh plant = generate_plant({.leaves = uint64_t(state.range(0))});
    std::vector<vec3f> pivots(plant.face_count());
    for (size_t f = 0; f < pivots.size(); ++f) pivots[f] = plant.positions[plant.face_indices[4 * f]];
    for (auto _ : state) benchmark::DoNotOptimize(pruning_order(pivots, order_method::stratified, 1));
    state.SetItemsProcessed(int64_t(state.iterations() * state.range(0)));
}
BENCHMARK(BM_StratifiedOrder)->Arg(320000)->Arg(10'000'000)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
