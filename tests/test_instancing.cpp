// Instancing: objects sharing a file drawn as Embree
// instances of one pruned prototype must look like their flattened copies,
// hold each prototype once, and round u up to its level; varied objects are
// never instanced, and their variation is deterministic and prefix-stable.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>

#include "cli_util.h"
#include "test_util.h"
#include "sprune/file.h"
#include "sprune/plant.h"
#include "sprune/landscape.h"
#include "sprune/render/metrics.h"
#include "sprune/pipeline.h"
#include "sprune/render/render.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

double relative_difference(const image& a, const image& b) {
    return compare_images(a, b).mean_rel_error;
}

class Instancing : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = new temp_dir("instancing");
        plant_ = *dir_ / "plant.sprune";
        write_sprune(plant_, prepare_elements(generate_plant({.leaves = 6000, .seed = 3}), {}), {});
    }
    static void TearDownTestSuite() { delete dir_; }
    static temp_dir* dir_;
    static std::string plant_;
};
temp_dir* Instancing::dir_ = nullptr;
std::string Instancing::plant_;

}  // namespace

// Unpruned, an instance is its flattened copy moved by Embree instead of by
// sprune: the same image to float rounding, the plant held once.
TEST_F(Instancing, UnprunedInstancesMatchFlattenedCopies) {
    render_scene s = row_scene(plant_, 5, 3.0);
    for (auto& o : s.objects) o.prune = false;
    s.settings.instancing = instancing_mode::off;
    render_result flat = render(s);
    s.settings.instancing = instancing_mode::automatic;
    render_result inst = render(s);
    EXPECT_EQ(flat.stats.prototypes, 0u);
    EXPECT_EQ(flat.stats.elements_stored, 5u * 6000u);
    EXPECT_EQ(inst.stats.prototypes, 1u);
    EXPECT_EQ(inst.stats.instances, 5u);
    EXPECT_EQ(inst.stats.elements_stored, 6000u);
    EXPECT_EQ(inst.stats.elements_loaded, flat.stats.elements_loaded);
    EXPECT_LT(relative_difference(flat.img, inst.img), 1e-4);
    // The whole image is not empty: the comparison saw the plants.
    EXPECT_GT(compare_images(flat.img, inst.img).mask_pixels, 500u);
    // Embree holds one plant's BVH instead of five.
    EXPECT_LT(double(inst.stats.embree_bytes), 0.4 * double(flat.stats.embree_bytes));
    EXPECT_LT(inst.stats.vertex_bytes, flat.stats.vertex_bytes / 4);
}

// Pruned at a u that is a level (u(z = h) = 0.5 = 2^(-4/4)): the prototype
// is exactly what each flattened copy keeps, and the per-hit albedo contrast
// (each instance its own alpha, from its own k) equals the per-vertex one.
TEST_F(Instancing, PrunedAtALevelMatchesFlattenedWithPerInstanceContrast) {
    render_scene s = row_scene(plant_, 4, 3.0);
    for (auto& o : s.objects) {
        o.view.z = o.params.h;
        o.kmax_given = true;  // a kmax above u k: alpha = sqrt(u) (equation 17), not 1
        o.params.kmax = 1e4;
    }
    s.settings.instancing = instancing_mode::off;
    render_result flat = render(s);
    s.settings.instancing = instancing_mode::on;
    render_result inst = render(s);
    ASSERT_EQ(inst.stats.prototypes, 1u);
    for (size_t i = 0; i < s.objects.size(); ++i) {
        EXPECT_NEAR(flat.stats.objects[i].u, 0.5, 1e-12);
        EXPECT_DOUBLE_EQ(inst.stats.objects[i].u, 0.5);
        EXPECT_NEAR(inst.stats.objects[i].alpha, flat.stats.objects[i].alpha, 1e-9);
        // Equation 17 with kmax above k and u k: alpha^2 = u k / k = u = 1/2.
        EXPECT_NEAR(inst.stats.objects[i].alpha, 0.70710678118654752, 1e-9);
    }
    EXPECT_LT(relative_difference(flat.img, inst.img), 1e-4);
    // Without the per-hit correction the image would differ: the check sees colour.
    for (auto& o : s.objects) o.contrast = contrast_mode::off;
    render_result uncorrected = render(s);
    EXPECT_GT(relative_difference(flat.img, uncorrected.img), 1e-3);
}

// Albedo contrast's alpha follows u as equation 17 says when kmax is out of
// reach (alpha^2 = u k / k = u): sqrt(1/2), 1/2, sqrt(1/8) for u = 1/2, 1/4,
// 1/8, levels of u (2^(-i / 4)), so no rounding moves them.
TEST_F(Instancing, AlbedoAlphaIsTheSquareRootOfU) {
    struct expected {
        double u, alpha;
    };
    for (expected e : {expected{0.5, 0.70710678118654752}, expected{0.25, 0.5}, expected{0.125, 0.35355339059327376}}) {
        render_scene s = row_scene(plant_, 1, 0);
        s.cam.width = s.cam.height = 16;
        s.objects[0].view.u = e.u;
        s.objects[0].kmax_given = true;
        s.objects[0].params.kmax = 1e9;
        render_result r = render(s);
        EXPECT_DOUBLE_EQ(r.stats.objects[0].u, e.u);
        EXPECT_NEAR(r.stats.objects[0].alpha, e.alpha, 1e-12) << "u " << e.u;
    }
}

// Distances differ along a receding row: each instance's u is rounded up to
// its level, at most 2^(1/L) above what the view asks, and instances at one
// level share a prototype.
TEST_F(Instancing, UIsRoundedUpToItsLevel) {
    render_scene s = row_scene(plant_, 6, 0);
    for (size_t i = 0; i < s.objects.size(); ++i) s.objects[i].transform[7] = float(10 + 25 * i);  // y
    s.cam.position = {0, -2, 1.2f};
    s.cam.look_at = {0, 10, 1.0f};
    s.settings.u_levels = 4;
    s.settings.instancing = instancing_mode::off;
    render_result flat = render(s);
    s.settings.instancing = instancing_mode::on;
    render_result inst = render(s);
    int pruned = 0;
    for (size_t i = 0; i < s.objects.size(); ++i) {
        double asked = flat.stats.objects[i].u, got = inst.stats.objects[i].u;
        EXPECT_GE(got, asked * (1 - 1e-12)) << i;
        EXPECT_LE(got, asked * std::exp2(0.25) * (1 + 1e-12)) << i;
        double level = -4 * std::log2(got);
        EXPECT_NEAR(level, std::round(level), 1e-9) << i;
        pruned += asked < 1;
    }
    EXPECT_GE(pruned, 3);  // the row does reach where pruning starts
    EXPECT_LE(inst.stats.prototypes, s.objects.size());
    EXPECT_GE(inst.stats.prototypes, 2u);
}

// The estimate follows the layout: flattened holds every copy, instanced each
// prototype once; both within the measured render's order of magnitude.
TEST_F(Instancing, MemoryEstimateCountsPrototypesOnce) {
    render_scene s = row_scene(plant_, 6, 3.0);
    for (auto& o : s.objects) o.prune = false;
    s.settings.instancing = instancing_mode::off;
    memory_estimate flat = estimate_render_memory(s, true);
    s.settings.instancing = instancing_mode::on;
    memory_estimate inst = estimate_render_memory(s, true);
    EXPECT_EQ(flat.prototypes, 0u);
    EXPECT_EQ(inst.prototypes, 1u);
    EXPECT_EQ(inst.instances, 6u);
    EXPECT_EQ(flat.quads, 6 * inst.quads);
    EXPECT_LT(inst.vertex_bytes * 5, flat.vertex_bytes);
    render_result r = render(s);
    EXPECT_GE(double(inst.embree_bytes), 0.8 * double(r.stats.embree_bytes));
    EXPECT_LE(double(inst.embree_bytes), 3.0 * double(r.stats.embree_bytes));
}

// Variation makes each object unique: never instanced, deterministic for a
// seed, different for another, and pruning keeps a subset of the varied
// object (the jitter of element i depends on i alone).
TEST_F(Instancing, VariedObjectsAreFlattenedAndDeterministic) {
    render_scene s = row_scene(plant_, 3, 3.0);
    for (size_t i = 0; i < s.objects.size(); ++i) {
        s.objects[i].prune = false;
        s.objects[i].variation = {.bend = 0.3, .jitter = 0.5, .seed = 10 + i};
    }
    s.settings.instancing = instancing_mode::on;
    render_result a = render(s);
    render_result b = render(s);
    EXPECT_EQ(a.stats.instances, 0u);
    EXPECT_EQ(a.stats.prototypes, 0u);
    EXPECT_EQ(a.img.rgba, b.img.rgba);
    for (auto& o : s.objects) o.variation.seed += 100;
    render_result c = render(s);
    EXPECT_GT(relative_difference(a.img, c.img), 0.01);
    for (auto& o : s.objects) o.variation = {};
    render_result plain = render(s);
    EXPECT_GT(relative_difference(a.img, plain.img), 0.01);
    EXPECT_EQ(plain.stats.instances, 3u);
}

// Jitter of element i does not depend on the prefix: with area scaling off, the
// half of the elements kept at u = 0.5 are drawn exactly where the whole
// varied object draws them, so every pixel the pruned object covers fully
// is one the whole object covers too.
TEST_F(Instancing, VariationIsTheSameForAPrefix) {
    render_scene s = row_scene(plant_, 1, 0);
    s.cam.position = {0, -6, 1.2f};
    s.cam.look_at = {0, 0, 1.0f};
    s.objects[0].variation = {.bend = 0.5, .jitter = 1.0, .seed = 5};
    s.objects[0].contrast = contrast_mode::off;
    s.objects[0].params.area = false;
    s.objects[0].params.transition = 0;
    s.objects[0].view.u = 1;
    render_result whole = render(s);
    s.objects[0].view.u = 0.5;
    render_result half = render(s);
    uint64_t covered = 0, outside = 0;
    for (int y = 0; y < whole.img.height; ++y)
        for (int x = 0; x < whole.img.width; ++x)
            if (half.img.pixel(x, y)[3] > 0) {
                ++covered;
                outside += whole.img.pixel(x, y)[3] == 0;
            }
    EXPECT_GT(covered, 200u);
    EXPECT_EQ(outside, 0u);
    // A different seed moves elements: some pruned pixels then fall outside.
    s.objects[0].variation.seed = 6;
    render_result other = render(s);
    uint64_t other_outside = 0;
    for (int y = 0; y < whole.img.height; ++y)
        for (int x = 0; x < whole.img.width; ++x)
            other_outside += other.img.pixel(x, y)[3] > 0 && whole.img.pixel(x, y)[3] == 0;
    EXPECT_GT(other_outside, 0u);
}

TEST_F(Instancing, BadSettingsAreCleanErrors) {
    render_scene s = row_scene(plant_, 2, 3.0);
    s.settings.u_levels = 0;
    EXPECT_NE(error_message([&] { render(s); }).find("u levels"), std::string::npos);
    s.settings.u_levels = 4;
    s.objects[0].variation.bend = -1;
    EXPECT_NE(error_message([&] { render(s); }).find("variation"), std::string::npos);
    EXPECT_NE(error_message([] { parse_instancing_mode("sometimes"); }).find("instancing"), std::string::npos);
}

// Determinism on the paths of this file: a landscape's
// files are byte-identical when written twice, and its renders instanced,
// varied (a BVH per object) and faded by opacity are identical with 1 and 2
// threads.
TEST_F(Instancing, LandscapesAreDeterministic) {
    temp_dir dir("instancing-determinism");
    landscape_params p;
    p.leaves = 60000;
    p.species = 2;
    p.leaves_per_shape = 3000;
    p.seed = 11;
    p.variation = 1;
    std::filesystem::create_directories(dir / "a");
    std::filesystem::create_directories(dir / "b");
    write_landscape(dir / "a/l.json", p);
    write_landscape(dir / "b/l.json", p);
    auto bytes = [](const std::string& path) {
        std::ifstream in(path, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(in), {});
    };
    for (const char* name : {"l.json", "l.species0.sprune", "l.species1.sprune", "l.ground.sprune"}) {
        std::string a = bytes(dir / (std::string("a/") + name)), b = bytes(dir / (std::string("b/") + name));
        EXPECT_FALSE(a.empty()) << name;
        EXPECT_EQ(a, b) << name;
    }
    render_scene varied = read_scene_json(dir / "a/l.json");
    render_scene plain = varied;
    for (auto& o : plain.objects) o.variation = {};
    for (render_scene* s : {&plain, &varied}) {
        s->cam.width = 96;
        s->cam.height = 54;
        s->settings.spp = 2;
        s->settings.progress = false;
        for (auto& o : s->objects) o.fade = fade_mode::opacity;
        s->settings.threads = 1;
        render_result one = render(*s);
        s->settings.threads = 2;
        render_result two = render(*s);
        EXPECT_EQ(one.img.rgba, two.img.rgba) << (s == &plain ? "instanced" : "varied");
        EXPECT_EQ(one.stats.elements_loaded, two.stats.elements_loaded);
    }
}
