// The two ways to fade: by area (elements shrink across the
// transition region) and by opacity (full size, blended by their opacity).
// Both keep the expected covered area; they differ in how.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>

#include "cli_util.h"
#include "test_util.h"
#include "sprune/file.h"
#include "sprune/render/metrics.h"
#include "sprune/pipeline.h"
#include "sprune/render/render.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

// A grid of n x n small square quads in the plane y = 0, far enough apart
// that no scaling here makes them overlap: covered area is their sum.
void write_grid(const std::string& path, int n, float pitch = 0.2f, float half = 0.03f) {
    mesh m;
    for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) {
            float x = (a - 0.5f * (n - 1)) * pitch, z = (b - 0.5f * (n - 1)) * pitch;
            for (vec3f c : {vec3f{x - half, 0, z - half}, vec3f{x + half, 0, z - half}, vec3f{x + half, 0, z + half},
                            vec3f{x - half, 0, z + half}}) {
                m.face_indices.push_back(uint32_t(m.positions.size()));
                m.positions.push_back(c);
                m.colors.push_back({0.6f, 0.5f, 0.4f});
            }
            m.face_sizes.push_back(4);
        }
    write_sprune(path, prepare_elements(m, {.mode = scale_mode::uniform}), {});
}

render_scene grid_scene(const std::string& file, double u, double transition, fade_mode fade) {
    render_scene s;
    s.cam.position = {0, -10, 0};
    s.cam.look_at = {0, 0, 0};
    s.cam.width = s.cam.height = 160;
    s.settings.spp = 6;
    s.settings.threads = 2;
    s.settings.progress = false;
    render_object o;
    o.file = file;
    o.view.u = u;
    o.params.transition = transition;
    o.contrast = contrast_mode::off;
    o.visible_area = false;
    o.fade = fade;
    s.objects.push_back(o);
    return s;
}

double coverage(const image& img) { return total_alpha(img); }

}  // namespace

// u = 0.3, t = 0.1: a fifth of the kept elements are whole, the rest fade.
// Area fade shrinks them, opacity fade keeps them at 1/u and lets rays through;
// the covered area is the same in expectation (within sampling noise here).
TEST(Fade, OpacityKeepsTheCoveredAreaOfAreaFade) {
    temp_dir dir("fade-grid");
    std::string file = dir / "grid.sprune";
    write_grid(file, 30);  // 900 quads
    render_result by_area = render(grid_scene(file, 0.3, 0.1, fade_mode::area));
    render_result by_opacity = render(grid_scene(file, 0.3, 0.1, fade_mode::opacity));
    ASSERT_EQ(by_area.stats.elements_loaded, by_opacity.stats.elements_loaded);
    double a = coverage(by_area.img), o = coverage(by_opacity.img);
    ASSERT_GT(a, 500);  // the grid is in view
    EXPECT_NEAR(o / a, 1.0, 0.03) << "area " << a << ", opacity " << o;
    // Not the same picture: the fading elements are whole but partly transparent.
    EXPECT_NE(by_area.img.rgba, by_opacity.img.rgba);
    // Both keep the unpruned grid's covered area; kept whole and opaque, the
    // same elements at 1/u would cover 0.4 / 0.3 = 1.33 times it.
    double whole = coverage(render(grid_scene(file, 1, 0.1, fade_mode::area)).img);
    EXPECT_NEAR(a / whole, 1.0, 0.06);
    EXPECT_NEAR(o / whole, 1.0, 0.06);
}

// Nothing fades without a transition region, or with nothing pruned: the two
// modes are then the same render, bit for bit.
TEST(Fade, NoTransitionMeansTheSameImage) {
    temp_dir dir("fade-same");
    std::string file = dir / "grid.sprune";
    write_grid(file, 12);
    EXPECT_EQ(render(grid_scene(file, 0.3, 0, fade_mode::area)).img.rgba,
              render(grid_scene(file, 0.3, 0, fade_mode::opacity)).img.rgba);
    EXPECT_EQ(render(grid_scene(file, 1, 0.1, fade_mode::area)).img.rgba,
              render(grid_scene(file, 1, 0.1, fade_mode::opacity)).img.rgba);
}

// The opacity fade depends on the sample, not the thread: deterministic.
TEST(Fade, OpacityIsDeterministicAcrossThreadCounts) {
    temp_dir dir("fade-threads");
    std::string file = dir / "grid.sprune";
    write_grid(file, 16);
    render_scene s = grid_scene(file, 0.35, 0.1, fade_mode::opacity);
    s.settings.threads = 1;
    image one = render(s).img;
    s.settings.threads = 2;
    EXPECT_EQ(one.rgba, render(s).img.rgba);
}

TEST(Fade, ParsesAndRefusesBadCombinations) {
    EXPECT_EQ(parse_fade_mode("opacity"), fade_mode::opacity);
    EXPECT_NE(error_message([] { parse_fade_mode("blur"); }).find("fade"), std::string::npos);
    temp_dir dir("fade-bad");
    std::string file = dir / "grid.sprune";
    write_grid(file, 4);
    render_scene s = grid_scene(file, 0.5, 0.1, fade_mode::opacity);
    s.objects[0].chunks = true;
    EXPECT_NE(error_message([&] { render(s); }).find("fades by area only"), std::string::npos);
    std::ofstream(dir / "s.json") << R"({"objects": [{"file": "grid.sprune", "fade": "opacity"}]})";
    EXPECT_EQ(read_scene_json(dir / "s.json").objects[0].fade, fade_mode::opacity);
    run_result r = run_sprune("render " + file + " --u 0.5 --fade sideways -o " + dir / "x.png", dir);
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.err.find("fade"), std::string::npos) << r.err;
}

// The opacity fade blends a fading element by its opacity in every sample
// (alpha compositing), rather than keeping it in a drawn share of the
// samples: a pixel wholly inside a fading quad has the quad's opacity as its
// coverage, not a multiple of 1 / samples, and the coverage is the same
// whatever the sample seed.
TEST(Fade, OpacityBlendsFadingElementsInEverySample) {
    temp_dir dir("fade-blend");
    std::string file = dir / "grid.sprune";
    const int n = 20;
    const float pitch = 0.3f;
    write_grid(file, n, pitch, 0.06f);  // 400 quads, 0.12 across: apart even at 1/u
    render_scene s = grid_scene(file, 0.3, 0.1, fade_mode::opacity);
    s.cam.position = {0, -6, 0};
    s.cam.fov_deg = 60;
    s.cam.width = s.cam.height = 400;
    const int samples = s.settings.spp * s.settings.spp;
    const image one = render(s).img;
    s.settings.seed = 2;
    const image two = render(s).img;
    // Pixels per world unit at the grid's plane (y = 0, 6 from the camera).
    const double per_unit = s.cam.height / (2 * 6 * std::tan(30 * std::numbers::pi / 180));
    int whole = 0, fading = 0, off_the_sample_grid = 0;
    for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b) {
            const double x = (a - 0.5 * (n - 1)) * pitch, z = (b - 0.5 * (n - 1)) * pitch;
            const int px = int(std::floor(s.cam.width / 2.0 + x * per_unit));
            const int py = int(std::floor(s.cam.height / 2.0 - z * per_unit));
            const float alpha = one.pixel(px, py)[3];
            EXPECT_FLOAT_EQ(alpha, two.pixel(px, py)[3]) << "quad " << a << ", " << b;
            if (alpha >= 1) ++whole;
            if (alpha > 0 && alpha < 1) {
                ++fading;
                const double in_samples = alpha * samples;
                if (std::fabs(in_samples - std::round(in_samples)) > 0.01) ++off_the_sample_grid;
            }
        }
    std::printf("whole %d, fading %d, off the sample grid %d\n", whole, fading, off_the_sample_grid);
    EXPECT_GT(whole, 50);
    EXPECT_GT(fading, 50);
    // Drawn per sample, every one of these would be k / samples.
    EXPECT_GE(off_the_sample_grid, fading * 9 / 10) << off_the_sample_grid << " of " << fading;
}

// The opacity fade under a calibration table, which measured the area fade:
// the render carries the table's corrections over by pre-passes of the
// pruned plant faded both ways, no unpruned geometry built
// (docs/calibration.md). At u = 0.1 every kept leaf fades; from two views,
// the opacity-faded image covers what the area-faded one covers, and its
// mean luminance is the area-faded one's within 1% (taking the table's
// corrections unchanged, the first view's covers 3.8% more and its mean
// is 2.3% off).
TEST(Fade, OpacityUnderATableTakesTheAreaFadesCorrections) {
    temp_dir dir("fade-table");
    const std::string file = coarse_calibrated_plant(dir.path.string(), 5000);
    const vec3f centre = sprune_reader(file).info().bounds.center();
    for (vec3f from : {vec3f{0, -4, 0.5f}, vec3f{2.5f, 2.5f, 2}}) {
        SCOPED_TRACE(::testing::Message() << "from " << from.x << ", " << from.y << ", " << from.z);
        render_scene s = view_of(file, centre + from, centre, 128, 6);
        s.objects[0].view.u = 0.1;
        const render_result area = render(s);
        s.objects[0].fade = fade_mode::opacity;
        const render_result opacity = render(s);
        EXPECT_NEAR(coverage(opacity.img) / coverage(area.img), 1.0, 0.02);
        EXPECT_LE(compare_images(area.img, opacity.img).mean_rel_error, 0.01);
        EXPECT_LE(double(opacity.stats.embree_bytes), 1.1 * double(area.stats.embree_bytes));
        const object_render_stats& st = opacity.stats.objects[0];
        EXPECT_EQ(st.calibration, "table");
        ASSERT_GT(st.fade_coverage[0], 0);
        EXPECT_NEAR(st.fade_coverage[2] / st.fade_coverage[0], 1.0, 0.01);
        EXPECT_EQ(area.stats.objects[0].fade_coverage[0], 0.0) << "the area fade measures nothing";
    }
    // Two flattened objects (the second varied, so neither is an instance):
    // a tile cannot measure the other object's share of the frame, and says so.
    render_scene two = view_of(file, centre + vec3f{0, -4, 0.5f}, centre, 64, 2);
    two.objects[0].view.u = 0.1;
    two.objects[0].fade = fade_mode::opacity;
    two.objects.push_back(two.objects[0]);
    two.objects[1].variation.jitter = 0.1;
    two.objects[1].transform[3] = 0.5f;
    EXPECT_GT(render(two).stats.objects[1].fade_coverage[0], 0.0);
    two.settings.tile = {0, 0, 32, 32};
    EXPECT_THROW(render(two), error);
}
