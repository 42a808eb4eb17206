// A meadow: one prepared patch of grass strands, a grid of its instances, one JSON scene.
#include "sprune/meadow.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <tuple>

#include "sprune/field.h"
#include "sprune/landscape.h"
#include "sprune/pipeline.h"
#include "sprune/random.h"
#include "sprune/scene_json.h"

namespace sprune {

namespace {

constexpr uint64_t max_patches = 1000000;  // the JSON scene stays a few hundred MB at most

// ceil(blades / patch blades): the patches laid out.
uint64_t patch_count(const meadow_params& p) { return p.blades / p.patch_blades + (p.blades % p.patch_blades != 0); }

void check_params(const meadow_params& p) {
    if (p.blades == 0) throw error("meadow: --blades must be at least 1");
    if (p.patch_blades == 0 || p.patch_blades > 200000000)
        throw error("meadow: --patch-blades must be 1 to 200000000");
    if (!(std::isfinite(p.patch) && p.patch > 0)) throw error("meadow: --patch must be a positive number");
    if (!(p.wedge_half_angle_deg > 0 && p.wedge_half_angle_deg < 90))
        throw error("meadow: wedge half-angle must lie in (0, 90) degrees");
    if (!(std::isfinite(p.camera_height) && p.camera_height > 0))
        throw error("meadow: camera height must be a positive number");
    if (p.width < 1 || p.height < 1 || p.spp < 1) throw error("meadow: image width, height and spp must be at least 1");
    const uint64_t patches = patch_count(p);
    if (patches > max_patches)
        throw error("meadow: " + std::to_string(patches) + " patches (blades / patch blades) is over " +
                    std::to_string(max_patches) + "; raise --patch-blades");
}

std::string patch_file(const std::string& stem) { return stem + ".patch.sprune"; }

}  // namespace

std::vector<meadow_patch> layout_meadow(const meadow_params& params) {
    check_params(params);
    const uint64_t count = patch_count(params);
    const double half = params.wedge_half_angle_deg * std::numbers::pi / 180, slope = std::tan(half);
    // The wedge's radius that holds count cells, and cells to 1.5 times it
    // and a few more (every cell the wedge reaches into), nearest first.
    const double reach = std::sqrt(double(count) / half) * 1.5 + 4;
    const int64_t rows = int64_t(std::ceil(reach));
    struct cell {
        double distance;
        int64_t j, i;
    };
    std::vector<cell> cells;
    for (int64_t j = 0; j < rows; ++j) {
        const double y = double(j) + 0.5;
        const int64_t across = int64_t(std::floor((y + 0.5) * slope + 0.5));  // cells the wedge reaches into
        for (int64_t i = -across; i <= across; ++i) cells.push_back({std::hypot(double(i), y), j, i});
    }
    std::sort(cells.begin(), cells.end(), [](const cell& a, const cell& b) {
        return std::tie(a.distance, a.j, a.i) < std::tie(b.distance, b.j, b.i);
    });
    if (cells.size() < count) throw error("meadow: internal: too few cells");
    cells.resize(count);
    splitmix64 rng{params.seed ^ 0xbb67ae8584caa73bull};
    std::vector<meadow_patch> out;
    out.reserve(count);
    for (const cell& c : cells) {
        meadow_patch& p = out.emplace_back();
        p.x = double(c.i) * params.patch;
        p.y = (double(c.j) + 0.5) * params.patch;
        p.quarter_turns = int(rng.next() >> 62);
    }
    return out;
}

render_scene meadow_scene(const std::string& scene_path, const meadow_params& params,
                          const std::vector<meadow_patch>& patches) {
    const std::filesystem::path scene_file(scene_path), folder = scene_file.parent_path();
    render_scene scene = ground_view(params.camera_height, params.width, params.height, params.spp, params.seed);
    const std::string file = (folder / patch_file(scene_file.stem().string())).string();
    // The patch file spans x in [-patch / 2, patch / 2], y in [0, patch]:
    // turned about its centre (0, patch / 2), then moved to the patch's.
    const double half = 0.5 * params.patch;
    for (const meadow_patch& p : patches) {
        const double angle = 0.5 * std::numbers::pi * p.quarter_turns;
        const double c = std::round(std::cos(angle)), s = std::round(std::sin(angle));
        render_object o;
        o.file = file;
        o.transform = {float(c), float(-s), 0, float(p.x + s * half), float(s), float(c), 0, float(p.y - c * half),
                       0, 0, 1, 0};
        // Albedo contrast without visible area: no table or pre-pass is
        // needed per patch, so patches share one prototype per u level.
        o.contrast = contrast_mode::albedo;
        o.visible_area = false;
        scene.objects.push_back(std::move(o));
    }
    return scene;
}

meadow_stats write_meadow(const std::string& scene_path, const meadow_params& params) {
    const auto start = std::chrono::steady_clock::now();
    namespace fs = std::filesystem;
    const fs::path scene(scene_path);
    const fs::path folder = scene.parent_path().empty() ? fs::path(".") : scene.parent_path();
    std::error_code ec;
    if (!fs::is_directory(folder, ec)) throw error(scene_path + ": folder '" + folder.string() + "' does not exist");
    meadow_stats stats;
    stats.patches = layout_meadow(params);

    field_params field;
    field.blades = params.patch_blades;
    field.width = field.length = params.patch;
    field.seed = params.seed;
    prepare_params prepare;
    prepare.seed = params.seed;
    prepare.strand_type = "grass";
    prepare.mode = scale_mode::width;  // blades are thinned, not shortened
    const element_set set = prepare_strands(generate_field_strands(field), prepare);
    stats.patch_file = (folder / patch_file(scene.stem().string())).string();
    write_sprune(stats.patch_file, set, {prepare.order, prepare.seed});
    write_scene_json(scene_path, meadow_scene(scene_path, params, stats.patches));
    stats.blades = uint64_t(stats.patches.size()) * params.patch_blades;
    stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return stats;
}

}  // namespace sprune
