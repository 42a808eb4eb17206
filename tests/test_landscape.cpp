// The landscape and meadow generators: layout, files shared by instances,
// the JSON scene read back and rendered, errors, and the CLI.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <set>

#include "cli_util.h"
#include "sprune/file.h"
#include "sprune/landscape.h"
#include "sprune/meadow.h"
#include "sprune/scene_json.h"
#include "sprune/transform.h"
#include "sprune/render/render.h"
#include "test_util.h"

namespace sprune {
namespace {

using sprune::testing::error_message;
using sprune::testing::test_dir;

landscape_params tiny() {
    landscape_params p;
    p.leaves = 200000;
    p.species = 2;
    p.leaves_per_shape = 2000;  // 100 instances
    p.seed = 7;
    return p;
}

// The scale of a row-major 3x4 transform that is a rotation about z times a uniform scale.
double transform_scale(const std::array<float, 12>& m) { return std::hypot(m[0], m[4]); }

TEST(Landscape, LayoutCountsDeterminismAndRanges) {
    landscape_params p = tiny();
    landscape_layout a = layout_landscape(p), b = layout_landscape(p);
    ASSERT_EQ(a.instances.size(), 100u);
    EXPECT_EQ(a.species_used, 2u);
    EXPECT_GT(a.far_distance, p.near_distance);
    for (size_t i = 0; i < a.instances.size(); ++i) {
        const landscape_instance& x = a.instances[i];
        EXPECT_EQ(x.species, i % 2);
        EXPECT_EQ(x.x, b.instances[i].x);  // same seed, same landscape
        EXPECT_EQ(x.y, b.instances[i].y);
        EXPECT_GE(x.scale, 0.7);
        EXPECT_LE(x.scale, 1.3);
        double r = std::hypot(x.x, x.y);
        EXPECT_GE(r, p.near_distance - 1e-9);
        EXPECT_LE(r, a.far_distance + 1e-9);
        EXPECT_GT(x.y, 0);  // in front of the camera
    }
    p.seed = 8;
    EXPECT_NE(layout_landscape(p).instances[0].x, a.instances[0].x);
    // ceil(TOTAL / leaves per shape); fewer instances than species uses fewer species.
    p.leaves = 2001;
    EXPECT_EQ(layout_landscape(p).instances.size(), 2u);
    p.leaves = 1;
    p.species = 3;
    EXPECT_EQ(layout_landscape(p).species_used, 1u);
    // The species differ in form.
    landscape_params q = tiny();
    plant_params s0 = landscape_species(q, 0), s1 = landscape_species(q, 1);
    EXPECT_NE(s0.seed, s1.seed);
    EXPECT_NE(s0.height, s1.height);
}

TEST(Landscape, WritesSceneThatReadsBackAndRenders) {
    std::string dir = test_dir();
    std::string path = dir + "/scene.json";
    landscape_params p = tiny();
    landscape_stats stats = write_landscape(path, p);
    EXPECT_GE(stats.instance_leaves, p.leaves);
    EXPECT_EQ(stats.files.size(), 3u);  // 2 species and the ground
    EXPECT_FALSE(std::filesystem::exists(dir + "/scene.species2.sprune"));

    render_scene scene = read_scene_json(path);
    ASSERT_EQ(scene.objects.size(), 101u);  // the ground and 100 instances
    EXPECT_EQ(scene.cam.width, 1280);
    EXPECT_EQ(scene.cam.height, 720);
    EXPECT_EQ(scene.settings.spp, 8);
    std::set<std::string> files;
    uint64_t leaves = 0;
    for (const render_object& o : scene.objects) {
        files.insert(o.file);
        EXPECT_EQ(o.contrast, contrast_mode::albedo);
        EXPECT_FALSE(o.visible_area);
        for (float v : o.transform) EXPECT_TRUE(std::isfinite(v));
        if (o.file.ends_with(".ground.sprune")) {
            EXPECT_FALSE(o.prune);
            continue;
        }
        EXPECT_TRUE(o.prune);
        double s = transform_scale(o.transform);
        EXPECT_GE(s, 0.7 - 1e-5);
        EXPECT_LE(s, 1.3 + 1e-5);
        EXPECT_NEAR(o.transform[10], s, 1e-5);
        sprune_reader file(o.file);
        leaves += file.info().element_count;
    }
    EXPECT_EQ(files.size(), 3u);  // instances share their species' file
    EXPECT_GE(leaves, p.leaves);

    scene.cam.width = 64;
    scene.cam.height = 36;
    scene.settings.spp = 2;
    scene.settings.progress = false;
    render_result r = render(scene);
    ASSERT_EQ(r.img.width, 64);
    ASSERT_EQ(r.img.height, 36);
    double coverage = 0;
    for (int i = 0; i < 64 * 36; ++i) coverage += r.img.rgba[4 * size_t(i) + 3];
    coverage /= 64 * 36;
    EXPECT_GT(coverage, 0.2);  // the ground and the plants
    EXPECT_LT(coverage, 1.0);  // the sky above the horizon
    ASSERT_EQ(r.stats.objects.size(), scene.objects.size());
    // The farthest instance is pruned; the ground never is.
    size_t far = 0;
    double far_distance = 0;
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        if (!scene.objects[i].prune) {
            EXPECT_EQ(r.stats.objects[i].u, 1);
            continue;
        }
        if (r.stats.objects[i].distance > far_distance) far_distance = r.stats.objects[i].distance, far = i;
    }
    EXPECT_LT(r.stats.objects[far].u, 1);
    EXPECT_LT(r.stats.elements_loaded, r.stats.elements_total);
}

// The small landscape renders instanced (instances of a species share
// prototypes) and, with --variation, flattened: every instance varied with a
// seed of its own, the placement unchanged.
TEST(Landscape, InstancedAndVaried) {
    std::string dir = test_dir();
    landscape_params p = tiny();
    write_landscape(dir + "/plain.json", p);
    p.variation = 1;
    write_landscape(dir + "/varied.json", p);
    render_scene plain = read_scene_json(dir + "/plain.json");
    render_scene varied = read_scene_json(dir + "/varied.json");
    ASSERT_EQ(plain.objects.size(), varied.objects.size());
    std::set<uint64_t> seeds;
    for (size_t i = 0; i < plain.objects.size(); ++i) {
        EXPECT_EQ(plain.objects[i].transform, varied.objects[i].transform);
        EXPECT_FALSE(plain.objects[i].variation.any());
        if (!varied.objects[i].prune) continue;  // the ground
        EXPECT_TRUE(varied.objects[i].variation.any());
        EXPECT_GT(varied.objects[i].variation.bend, 0.0);
        EXPECT_NEAR(varied.objects[i].variation.jitter, 0.5, 1e-12);
        seeds.insert(varied.objects[i].variation.seed);
    }
    EXPECT_EQ(seeds.size(), 100u);  // one seed each
    for (render_scene* s : {&plain, &varied}) {
        s->cam.width = 64;
        s->cam.height = 36;
        s->settings.spp = 2;
        s->settings.progress = false;
    }
    render_result a = render(plain), b = render(varied);
    EXPECT_EQ(a.stats.instances, 100u);
    EXPECT_LE(a.stats.prototypes, 2u * 12u);  // a species' instances share its levels' prototypes
    EXPECT_LT(a.stats.elements_stored, a.stats.elements_loaded / 2);
    EXPECT_EQ(b.stats.instances, 0u);
    EXPECT_EQ(b.stats.elements_stored, b.stats.elements_loaded);
    EXPECT_NE(a.img.rgba, b.img.rgba);
    p.variation = -1;
    EXPECT_NE(error_message([&] { layout_landscape(p); }).find("variation"), std::string::npos);
}

TEST(Landscape, BadInputIsOneLineError) {
    std::string dir = test_dir();
    landscape_params p = tiny();
    p.leaves = 0;
    std::string m = error_message([&] { write_landscape(dir + "/a.json", p); });
    EXPECT_NE(m.find("--leaves"), std::string::npos) << m;
    p = tiny();
    p.species = 0;
    m = error_message([&] { write_landscape(dir + "/a.json", p); });
    EXPECT_NE(m.find("--species"), std::string::npos) << m;
    m = error_message([&] { write_landscape(dir + "/missing/a.json", tiny()); });
    EXPECT_NE(m.find("does not exist"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    EXPECT_TRUE(std::filesystem::is_empty(dir));  // nothing written
}

TEST(CliLandscape, GeneratesAndRefusesBadInput) {
    sprune::testing::temp_dir dir("cli-landscape");
    auto ok = sprune::testing::run_sprune(
        "generate landscape -o " + (dir / "land.json") + " --leaves 20000 --species 2 --leaves-per-shape 1000 --seed 3",
        dir);
    ASSERT_EQ(ok.code, 0) << ok.err;
    EXPECT_NE(ok.out.find("20 instances"), std::string::npos) << ok.out;
    EXPECT_EQ(read_scene_json(dir / "land.json").objects.size(), 21u);
    EXPECT_TRUE(std::filesystem::exists(dir / "land.species1.sprune"));
    EXPECT_TRUE(std::filesystem::exists(dir / "land.ground.sprune"));

    for (std::string bad : {"--leaves 0", "--species 0 --leaves 10"}) {
        auto r = sprune::testing::run_sprune("generate landscape -o " + (dir / "b.json") + " " + bad, dir);
        EXPECT_NE(r.code, 0) << bad;
        EXPECT_FALSE(r.err.empty()) << bad;
        EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;  // one line
    }
    auto missing = sprune::testing::run_sprune(
        "generate landscape -o " + (dir / "no/such/dir/c.json") + " --leaves 10", dir);
    EXPECT_NE(missing.code, 0);
    EXPECT_NE(missing.err.find("does not exist"), std::string::npos) << missing.err;
}

// The meadow: ceil(blades / patch blades) distinct grid cells, nearest
// first, every one reaching into the wedge; each instance's transform puts
// the patch's centre on its cell's and keeps it a quarter turn of the file.
TEST(Meadow, LayoutAndScene) {
    meadow_params p;
    p.blades = 1000001;
    p.patch_blades = 10000;
    p.patch = 2;
    const std::vector<meadow_patch> a = layout_meadow(p);
    ASSERT_EQ(a.size(), 101u);
    std::set<std::pair<double, double>> cells;
    const double slope = std::tan(p.wedge_half_angle_deg * 3.14159265358979 / 180);
    int turns[4] = {0, 0, 0, 0};
    for (size_t i = 0; i < a.size(); ++i) {
        EXPECT_TRUE(cells.insert({a[i].x, a[i].y}).second) << i;
        if (i > 0) {
            EXPECT_GE(std::hypot(a[i].x, a[i].y), std::hypot(a[i - 1].x, a[i - 1].y)) << i;
        }
        EXPECT_GT(a[i].y, 0);
        // The cell's near corner toward the axis lies inside the wedge.
        EXPECT_LE(std::fabs(a[i].x) - 0.5 * p.patch, (a[i].y + 0.5 * p.patch) * slope + 1e-9) << i;
        ASSERT_GE(a[i].quarter_turns, 0);
        ASSERT_LE(a[i].quarter_turns, 3);
        ++turns[a[i].quarter_turns];
    }
    for (int t : turns) EXPECT_GT(t, 10);  // the turns are drawn, not all alike
    // No cell the wedge reaches into is left out nearer than the farthest taken.
    const double farthest = std::hypot(a.back().x, a.back().y);
    for (int j = 0; (double(j) + 0.5) * p.patch < farthest; ++j)
        for (int i = -60; i <= 60; ++i) {
            const double x = i * p.patch, y = (double(j) + 0.5) * p.patch;
            const bool reached = std::fabs(x) - 0.5 * p.patch <= (y + 0.5 * p.patch) * slope;
            if (reached && std::hypot(x, y) < farthest - 1e-9) {
                EXPECT_TRUE(cells.count({x, y})) << i << ", " << j;
            }
        }
    EXPECT_EQ(layout_meadow(p).back().quarter_turns, a.back().quarter_turns);
    p.seed = 2;
    std::vector<meadow_patch> b = layout_meadow(p);
    int same = 0;
    for (size_t i = 0; i < a.size(); ++i) same += a[i].quarter_turns == b[i].quarter_turns;
    EXPECT_LT(same, 60);

    const render_scene scene = meadow_scene("/m/scene.json", p, a);
    ASSERT_EQ(scene.objects.size(), a.size());
    for (size_t i = 0; i < a.size(); ++i) {
        const render_object& o = scene.objects[i];
        EXPECT_EQ(o.file, "/m/scene.patch.sprune");
        EXPECT_EQ(o.contrast, contrast_mode::albedo);
        EXPECT_FALSE(o.visible_area);
        const affine xf{o.transform};
        const vec3f centre = xf.apply(vec3f{0, float(0.5 * p.patch), 0});
        EXPECT_NEAR(centre.x, a[i].x, 1e-5) << i;
        EXPECT_NEAR(centre.y, a[i].y, 1e-5) << i;
        EXPECT_NEAR(centre.z, 0, 1e-6) << i;
        EXPECT_NEAR(xf.determinant(), 1.0, 1e-6) << i;
    }

    for (auto bad : {meadow_params{.blades = 0}, meadow_params{.patch_blades = 0}, meadow_params{.patch = -1},
                     meadow_params{.blades = 2000000, .patch_blades = 1}})
        EXPECT_THROW(layout_meadow(bad), error);
}

// A small meadow written, read back and rendered: every patch an instance
// of the one patch file, one prototype per u level, and the nearest patches
// kept whole.
TEST(Meadow, WritesSceneThatRendersAsInstances) {
    const std::string dir = test_dir();
    meadow_params p;
    p.blades = 120000;
    p.patch_blades = 2000;
    p.patch = 2;  // 500 blades a square metre, out to about 18 m
    p.width = 96;
    p.height = 54;
    p.spp = 2;
    const meadow_stats stats = write_meadow(dir + "/scene.json", p);
    EXPECT_EQ(stats.patches.size(), 60u);
    EXPECT_EQ(stats.blades, 120000u);
    EXPECT_EQ(sprune_reader(stats.patch_file).info().element_count, 2000u);
    render_scene scene = read_scene_json(dir + "/scene.json");
    ASSERT_EQ(scene.objects.size(), 60u);
    scene.settings.progress = false;
    const render_result r = render(scene);
    EXPECT_EQ(r.stats.instances, 60u);
    EXPECT_GE(r.stats.prototypes, 2u);
    EXPECT_LT(r.stats.prototypes, 20u);
    EXPECT_EQ(r.stats.elements_total, 120000u);
    EXPECT_LT(r.stats.elements_loaded, 120000u);
    EXPECT_LT(r.stats.elements_stored, r.stats.elements_loaded);
    EXPECT_EQ(r.stats.objects.front().u, 1.0);
    // The image's bottom row looks at the grass 4 m out, through 0.7 m of
    // blades (0.3 m tall, at 23 degrees): 500 / m^2 x 0.7 m x 1 cm, 3.5
    // blades a ray on average; most of it is covered.
    double bottom = 0;
    for (int x = 0; x < p.width; ++x) bottom += r.img.pixel(x, p.height - 1)[3];
    EXPECT_GT(bottom, 0.8 * p.width);
}

TEST(CliMeadow, GeneratesAndRefusesBadInput) {
    sprune::testing::temp_dir dir("cli-meadow");
    auto ok = sprune::testing::run_sprune(
        "generate meadow -o " + (dir / "m.json") + " --blades 20000 --patch-blades 1000 --patch 1", dir);
    ASSERT_EQ(ok.code, 0) << ok.err;
    EXPECT_NE(ok.out.find("20 patches of 1000 blades"), std::string::npos) << ok.out;
    EXPECT_EQ(read_scene_json(dir / "m.json").objects.size(), 20u);
    EXPECT_TRUE(std::filesystem::exists(dir / "m.patch.sprune"));
    for (std::string bad : {"--blades 0", "--patch 0", "--patch-blades 0"}) {
        auto r = sprune::testing::run_sprune("generate meadow -o " + (dir / "b.json") + " " + bad, dir);
        EXPECT_NE(r.code, 0) << bad;
        EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;  // one line
    }
    auto missing = sprune::testing::run_sprune("generate meadow -o " + (dir / "no/such/dir/c.json"), dir);
    EXPECT_NE(missing.code, 0);
    EXPECT_NE(missing.err.find("does not exist"), std::string::npos) << missing.err;
}

}  // namespace
}  // namespace sprune
