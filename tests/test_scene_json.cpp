// JSON scenes written by write_scene_json read back as the same scene, and
// the landscape generator's scene (written through it) reads back as the
// scene it meant.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "sprune/file.h"
#include "sprune/landscape.h"
#include "sprune/pipeline.h"
#include "sprune/plant.h"
#include "sprune/scene_json.h"
#include "test_util.h"

namespace sprune {
namespace {

using sprune::testing::error_message;
using sprune::testing::test_dir;

void expect_same(vec3f a, vec3f b, const std::string& what) {
    EXPECT_EQ(a.x, b.x) << what;
    EXPECT_EQ(a.y, b.y) << what;
    EXPECT_EQ(a.z, b.z) << what;
}

// Every value the format has a key for, exactly.
void expect_same(const render_scene& a, const render_scene& b) {
    expect_same(a.cam.position, b.cam.position, "camera.position");
    expect_same(a.cam.look_at, b.cam.look_at, "camera.look_at");
    expect_same(a.cam.up, b.cam.up, "camera.up");
    EXPECT_EQ(a.cam.fov_deg, b.cam.fov_deg);
    EXPECT_EQ(a.cam.width, b.cam.width);
    EXPECT_EQ(a.cam.height, b.cam.height);
    expect_same(a.sun.direction, b.sun.direction, "sun.direction");
    expect_same(a.sun.color, b.sun.color, "sun.color");
    expect_same(a.sky, b.sky, "sky");
    const render_settings &s = a.settings, &t = b.settings;
    EXPECT_EQ(s.spp, t.spp);
    EXPECT_EQ(s.seed, t.seed);
    ASSERT_EQ(s.background.has_value(), t.background.has_value());
    if (s.background) expect_same(*s.background, *t.background, "image.background");
    EXPECT_EQ(s.compact, t.compact);
    EXPECT_EQ(s.prepass_divisor, t.prepass_divisor);
    EXPECT_EQ(s.memory_budget, t.memory_budget);
    EXPECT_EQ(s.instancing, t.instancing);
    EXPECT_EQ(s.u_levels, t.u_levels);
    ASSERT_EQ(a.objects.size(), b.objects.size());
    for (size_t i = 0; i < a.objects.size(); ++i) {
        SCOPED_TRACE("object " + std::to_string(i));
        const render_object &o = a.objects[i], &p = b.objects[i];
        EXPECT_EQ(o.file, p.file);
        EXPECT_EQ(o.transform, p.transform);
        EXPECT_EQ(o.prune, p.prune);
        EXPECT_EQ(o.view.u, p.view.u);
        EXPECT_EQ(o.view.z, p.view.z);
        EXPECT_EQ(o.params.h, p.params.h);
        EXPECT_EQ(o.params.transition, p.params.transition);
        EXPECT_EQ(o.kmax_given, p.kmax_given);
        if (o.kmax_given) {
            EXPECT_EQ(o.params.kmax, p.params.kmax);
        }
        EXPECT_EQ(o.params.k1, p.params.k1);
        EXPECT_EQ(o.params.area, p.params.area);
        EXPECT_EQ(o.params.exact_area, p.params.exact_area);
        EXPECT_EQ(o.contrast, p.contrast);
        EXPECT_EQ(o.visible_area, p.visible_area);
        EXPECT_EQ(o.use_table, p.use_table);
        EXPECT_EQ(o.chunks, p.chunks);
        EXPECT_EQ(o.fade, p.fade);
        EXPECT_EQ(o.variation.bend, p.variation.bend);
        EXPECT_EQ(o.variation.jitter, p.variation.jitter);
        EXPECT_EQ(o.variation.seed, p.variation.seed);
    }
}

std::string small_file(const std::string& path) {
    write_sprune(path, prepare_elements(generate_plant({.leaves = 20, .seed = 1}), {}), {});
    return path;
}

std::string slurp(const std::string& path) {
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
}

TEST(SceneJson, WrittenSceneReadsBackTheSame) {
    const std::string dir = test_dir();
    std::filesystem::create_directories(dir + "/scenes/objects");
    const std::string plant = small_file(dir + "/plant.sprune");  // outside the scene's folder
    const std::string other = small_file(dir + "/scenes/objects/other.sprune");  // inside it

    render_scene scene;
    scene.cam.position = {0.1f, -7.3f, 1.7f};
    scene.cam.look_at = {0, 1e-8f, 3e20f};
    scene.cam.up = {0, 0.1f, 1};
    scene.cam.fov_deg = 33.3;
    scene.cam.width = 17;
    scene.cam.height = 9;
    scene.sun = {{0.3f, -0.5f, 0.7f}, {1, 0.95f, 0.85f}};
    scene.sky = {0.25f, 0.3f, 1.0f / 3};
    scene.settings.spp = 3;
    scene.settings.seed = 18446744073709551615ull;
    scene.settings.background = vec3f{0.55f, 0.7f, 0.9f};
    scene.settings.compact = compact_mode::on;
    scene.settings.prepass_divisor = 2;
    scene.settings.memory_budget = uint64_t(3) << 30;
    scene.settings.instancing = instancing_mode::off;
    scene.settings.u_levels = 7;

    render_object plain;  // the defaults: only "file" is written
    plain.file = plant;
    render_object every;  // a value of its own for every key
    every.file = plant;
    every.transform = {0.8f, -0.6f, 0, 12.345678f, 0.6f, 0.8f, 0, -3.1f, 0, 0, 1.0f / 3, 0.5f};
    every.prune = false;
    every.view.u = 0.123456789;
    every.params.h = 2.5;
    every.params.transition = 0.2;
    every.params.kmax = 17;
    every.kmax_given = true;
    every.params.k1 = 0.75;
    every.params.area = false;
    every.params.exact_area = true;
    every.contrast = contrast_mode::off;
    every.visible_area = false;
    every.use_table = false;
    every.fade = fade_mode::opacity;
    every.variation = {0.3, 0.2, 99};
    render_object chunked;
    chunked.file = other;
    chunked.view.z = 7.5;
    chunked.chunks = true;
    chunked.contrast = contrast_mode::albedo;
    scene.objects = {plain, every, chunked};

    const std::string path = dir + "/scenes/scene.json";
    write_scene_json(path, scene);
    const render_scene back = read_scene_json(path);
    expect_same(scene, back);

    // A file in the scene's folder is named relative to it, one outside by
    // its absolute name; floats by their shortest decimal.
    const std::string text = slurp(path);
    EXPECT_NE(text.find("\"file\": \"objects/other.sprune\""), std::string::npos) << text;
    EXPECT_NE(text.find("\"file\": \"" + plant + "\""), std::string::npos) << text;
    EXPECT_NE(text.find("0.55"), std::string::npos) << text;
    EXPECT_EQ(text.find("0.550000"), std::string::npos) << text;
    // Written again from what was read: the same bytes.
    write_scene_json(path, back);
    EXPECT_EQ(slurp(path), text);
}

TEST(SceneJson, WriterRefusesWhatCouldNotBeRead) {
    const std::string dir = test_dir();
    render_scene scene;
    EXPECT_EQ(error_message([&] { write_scene_json(dir + "/a.json", scene); }),
              dir + "/a.json: a scene needs at least one object");
    render_object o;
    o.file = small_file(dir + "/plant.sprune");
    o.transform[3] = NAN;
    scene.objects = {o};
    EXPECT_NE(error_message([&] { write_scene_json(dir + "/a.json", scene); }).find("transform"), std::string::npos);
    EXPECT_FALSE(std::filesystem::exists(dir + "/a.json"));
}

// The landscape's JSON, read back, is the scene the generator built (each
// instance's species file, transform, keys and variation).
TEST(SceneJson, LandscapeReadsBackAsItsScene) {
    const std::string dir = test_dir();
    landscape_params p;
    p.leaves = 6000;
    p.species = 2;
    p.leaves_per_shape = 1000;
    p.seed = 5;
    p.width = 64;
    p.height = 36;
    p.spp = 2;
    for (double variation : {0.0, 1.0}) {
        p.variation = variation;
        const std::string path = dir + "/land.json";
        write_landscape(path, p);
        const render_scene expected = landscape_scene(path, p, layout_landscape(p));
        ASSERT_EQ(expected.objects.size(), 7u);  // the ground and 6 instances
        EXPECT_EQ(expected.objects[1].file, dir + "/land.species0.sprune");
        EXPECT_EQ(expected.objects[2].file, dir + "/land.species1.sprune");
        EXPECT_EQ(expected.objects[0].file, dir + "/land.ground.sprune");
        EXPECT_EQ(expected.objects[1].variation.any(), variation > 0);
        expect_same(expected, read_scene_json(path));
    }
}

}  // namespace
}  // namespace sprune
