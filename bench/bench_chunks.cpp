// prune_chunked on the built-in grass field: one object of a
// million blades, 200 m long, seen from 2 m before its near edge at 1280 x
// 720, fov 40 (h = 3, kmax 64). Prints what is read, the chunk count, what is
// kept, and the kept fraction near (first 10 m) and far (last 100 m).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <memory>

#include "sprune/chunks.h"
#include "sprune/field.h"
#include "sprune/pipeline.h"

using namespace sprune;

namespace {

sprune_reader& field_file() {
    static std::unique_ptr<sprune_reader> reader = [] {
        std::string path = (std::filesystem::temp_directory_path() / "sprune-bench-field-1M.sprune").string();
        field_params params;  // the defaults: 1,000,000 blades, 20 x 200 m
        bool usable = false;
        try {
            usable = sprune_reader(path).info().element_count == params.blades;
        } catch (const error&) {
        }
        if (!usable) {
            prepare_params prepare;
            prepare.type = "grass";
            prepare.mode = scale_mode::width;
            write_sprune(path, prepare_elements(generate_field(params), prepare), {prepare.order, prepare.seed});
        }
        return std::make_unique<sprune_reader>(path);
    }();
    return *reader;
}

void BM_PruneChunkedField(benchmark::State& state) {
    sprune_reader& file = field_file();
    const file_info& info = file.info();
    chunk_view view;
    view.camera = {0, -2, 1.2f};
    view.fov_deg = 40;
    view.height_px = 720;
    prune_params params;  // h = 3, kmax = 64
    element_prefix prefix = file.prefix(chunked_prefix_count(info, view, params));
    chunked_result result;
    for (auto _ : state) {
        result = prune_chunked(info, prefix, view, params, {});
        benchmark::DoNotOptimize(result.vertices.data());
    }
    // Kept fraction by region (pivot y), over all the field's blades there:
    // the whole file, since the prefix may be shorter.
    chunk_layout layout = form_chunks(info, prefix, view, params, {});
    element_prefix all = file.prefix(info.element_count);
    auto fraction = [&](float y_lo, float y_hi) {
        auto inside = [&](const element_record& e) { return e.pivot.y >= y_lo && e.pivot.y < y_hi; };
        double there = 0, kept = 0;
        for (const element_record& e : all.elements) there += inside(e);
        for (const chunk& c : layout.chunks)
            for (uint64_t m = c.first_member; m < c.first_member + c.kept; ++m)
                kept += inside(all.elements[layout.members[m]]);
        return there > 0 ? kept / there : 0;
    };
    state.counters["elements"] = double(info.element_count);
    state.counters["prefix"] = double(result.prefix);
    state.counters["chunks"] = double(result.chunks.size());
    state.counters["kept"] = double(result.kept);
    state.counters["near_kept"] = fraction(0, 10);
    state.counters["far_kept"] = fraction(100, 1e9f);
    state.counters["mid_kept"] = fraction(10, 100);
    state.counters["u_near"] = result.chunks.front().plan.region.u;
    double u_far = 1;
    for (const chunk& c : result.chunks) u_far = std::min(u_far, c.plan.region.u);
    state.counters["u_far"] = u_far;
}
BENCHMARK(BM_PruneChunkedField)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
