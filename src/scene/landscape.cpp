// A landscape: a few prepared plant shapes, many placed instances, one JSON scene.
#include "sprune/landscape.h"
#include "sprune/random.h"
#include "sprune/text_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <cstring>

#include "sprune/pipeline.h"
#include "sprune/scene_json.h"

namespace sprune {

namespace {

constexpr uint64_t max_instances = 10000000;  // the JSON scene stays a few GB at most

// SplitMix64 (random.h): a seed gives the same landscape with any standard library.
struct landscape_rng {
    splitmix64 bits;
    uint64_t next() { return bits.next(); }
    double uniform() { return bits.next_double(); }  // [0, 1)
    double range(double a, double b) { return a + (b - a) * uniform(); }
};

void check_params(const landscape_params& p) {
    if (p.leaves == 0) throw error("landscape: --leaves must be at least 1");
    if (!(p.variation >= 0 && p.variation <= 10)) throw error("landscape: --variation must be in [0, 10]");
    if (p.species == 0) throw error("landscape: --species must be at least 1");
    if (p.leaves_per_shape == 0) throw error("landscape: --leaves-per-shape must be at least 1");
    auto positive = [](double v) { return std::isfinite(v) && v > 0; };
    if (!positive(p.spacing)) throw error("landscape: spacing must be a positive number");
    if (!positive(p.near_distance)) throw error("landscape: near distance must be a positive number");
    if (!positive(p.camera_height)) throw error("landscape: camera height must be a positive number");
    if (!(p.wedge_half_angle_deg > 0 && p.wedge_half_angle_deg < 90))
        throw error("landscape: wedge half-angle must lie in (0, 90) degrees");
    if (p.width < 1 || p.height < 1 || p.spp < 1)
        throw error("landscape: image width, height and spp must be at least 1");
    uint64_t instances = p.leaves / p.leaves_per_shape + (p.leaves % p.leaves_per_shape != 0);
    if (instances > max_instances)
        throw error("landscape: " + std::to_string(instances) + " instances (leaves / leaves per shape) is over " +
                    std::to_string(max_instances) + "; raise --leaves-per-shape");
}

// The ground: one quad reaching well past the last instance, earth-coloured.
mesh ground_quad(double extent) {
    float x = float(extent), y = float(extent);
    mesh m;
    m.positions = {{-x, -10, 0}, {x, -10, 0}, {x, y, 0}, {-x, y, 0}};
    m.colors.assign(4, vec3f{0.12f, 0.10f, 0.05f});
    m.face_sizes = {4};
    m.face_indices = {0, 1, 2, 3};
    return m;
}

// The files beside a scene of this stem: each species', and the ground's.
std::string species_file(const std::string& stem, uint64_t species) {
    return stem + ".species" + std::to_string(species) + ".sprune";
}
std::string ground_file(const std::string& stem) { return stem + ".ground.sprune"; }

}  // namespace

render_scene ground_view(double camera_height, int width, int height, int spp, uint64_t seed) {
    render_scene scene;
    // Standing at the near edge of the field, looking along +y and 3 degrees
    // down: the horizon lies a little above the image's middle.
    const double look = 100, pitch = 3 * std::numbers::pi / 180;
    scene.cam.position = {0, 0, float(camera_height)};
    scene.cam.look_at = {0, float(look), float(camera_height - look * std::tan(pitch))};
    scene.cam.up = {0, 0, 1};
    scene.cam.fov_deg = 40;
    scene.cam.width = width;
    scene.cam.height = height;
    scene.settings.spp = spp;
    scene.settings.seed = seed;
    scene.settings.background = vec3f{0.55f, 0.7f, 0.9f};
    scene.sun.direction = {0.3f, -0.5f, 0.8f};
    scene.sun.color = {1, 0.95f, 0.85f};
    scene.sky = {0.25f, 0.3f, 0.4f};
    return scene;
}

render_scene landscape_scene(const std::string& scene_path, const landscape_params& params,
                             const landscape_layout& layout) {
    const std::filesystem::path scene_file(scene_path), folder = scene_file.parent_path();
    const std::string stem = scene_file.stem().string();
    render_scene scene = ground_view(params.camera_height, params.width, params.height, params.spp, params.seed);

    // Per-object pruning keys. Albedo contrast without visible area: the
    // calibrated defaults (shaded contrast, visible area) cost an unpruned
    // pre-pass of every object, and their calibration is one per image, not
    // per instance, so a scene of thousands of instances turns them off.
    auto object = [&folder](const std::string& file, const std::array<float, 12>& m) {
        render_object o;
        o.file = (folder / file).string();
        o.transform = m;
        o.params.h = 3;
        o.contrast = contrast_mode::albedo;
        o.visible_area = false;
        return o;
    };
    if (params.ground) {
        scene.objects.push_back(object(ground_file(stem), {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0}));
        scene.objects.back().prune = false;
    }
    for (const landscape_instance& inst : layout.instances) {
        const double c = inst.scale * std::cos(inst.rotation), s = inst.scale * std::sin(inst.rotation);
        render_object o = object(species_file(stem, inst.species),
                                 {float(c), float(-s), 0, float(inst.x), float(s), float(c), 0, float(inst.y), 0, 0,
                                  float(inst.scale), 0});
        if (params.variation > 0) o.variation = {inst.bend, 0.5 * params.variation, inst.variation_seed};
        scene.objects.push_back(std::move(o));
    }
    return scene;
}

plant_params landscape_species(const landscape_params& params, uint64_t species) {
    landscape_rng r{{params.seed * 0x9e3779b97f4a7c15ull + species * 0xd1b54a32d192ed03ull + 1}};
    plant_params plant;
    plant.leaves = params.leaves_per_shape;
    plant.seed = r.next();
    // Species 0 is the default bush; the others spread from low shrubs to small trees.
    plant.height = species == 0 ? 2.0 : r.range(1.0, 3.5);
    plant.leaf_size = species == 0 ? 1.0 : r.range(0.7, 1.5);
    return plant;
}

landscape_layout layout_landscape(const landscape_params& params) {
    check_params(params);
    landscape_layout layout;
    uint64_t count = params.leaves / params.leaves_per_shape + (params.leaves % params.leaves_per_shape != 0);
    layout.species_used = std::min(params.species, count);
    double half = params.wedge_half_angle_deg * std::numbers::pi / 180;
    double near2 = params.near_distance * params.near_distance;
    // Uniform density over the annular sector: area = half * (far^2 - near^2).
    double area = double(count) * params.spacing * params.spacing;
    layout.far_distance = std::sqrt(area / half + near2);
    double far2 = layout.far_distance * layout.far_distance;
    landscape_rng r{{params.seed ^ 0x6a09e667f3bcc909ull}};
    layout.instances.resize(count);
    for (uint64_t i = 0; i < count; ++i) {
        landscape_instance& inst = layout.instances[i];
        inst.species = i % params.species;
        double radius = std::sqrt(near2 + r.uniform() * (far2 - near2));
        double bearing = r.range(-half, half);  // from +y
        inst.x = radius * std::sin(bearing);
        inst.y = radius * std::cos(bearing);
        inst.rotation = r.range(0, 2 * std::numbers::pi);
        inst.scale = r.range(0.7, 1.3);
        // Drawn whether or not variation is on, so that the placement is the same.
        inst.bend = params.variation * 0.2 * r.range(0.5, 1.5);
        inst.variation_seed = splitmix64_mix(params.seed * splitmix64_increment + i);
    }
    return layout;
}

landscape_stats write_landscape(const std::string& scene_path, const landscape_params& params) {
    auto start = std::chrono::steady_clock::now();
    namespace fs = std::filesystem;
    fs::path scene(scene_path);
    fs::path folder = scene.parent_path().empty() ? fs::path(".") : scene.parent_path();
    std::error_code ec;
    if (!fs::is_directory(folder, ec))
        throw error(scene_path + ": folder '" + folder.string() + "' does not exist");

    landscape_stats stats;
    stats.layout = layout_landscape(params);
    const landscape_layout& layout = stats.layout;
    std::string stem = scene.stem().string();

    // Each species once: generated, put in pruning order, written.
    std::vector<std::string> names;
    std::vector<uint64_t> species_leaves;
    for (uint64_t s = 0; s < layout.species_used; ++s) {
        plant_params plant = landscape_species(params, s);
        prepare_params prepare;
        prepare.seed = plant.seed;
        element_set set = prepare_elements(generate_plant(plant), prepare);
        names.push_back(species_file(stem, s));
        species_leaves.push_back(set.elements.size());
        write_sprune((folder / names.back()).string(), set, {prepare.order, prepare.seed});
        stats.files.push_back((folder / names.back()).string());
    }
    std::string ground_name = ground_file(stem);
    if (params.ground) {
        prepare_params prepare;
        prepare.type = "ground";
        prepare.mode = scale_mode::uniform;
        element_set set = prepare_elements(ground_quad(std::max(2000.0, 4 * layout.far_distance)), prepare);
        write_sprune((folder / ground_name).string(), set, {prepare.order, prepare.seed});
        stats.files.push_back((folder / ground_name).string());
    }

    write_scene_json(scene_path, landscape_scene(scene_path, params, layout));
    for (const landscape_instance& inst : layout.instances) stats.instance_leaves += species_leaves[inst.species];
    stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return stats;
}

}  // namespace sprune
