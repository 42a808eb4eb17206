// The renderer: closed-form images (a lit quad, a shadow), determinism across
// thread counts, the Figure 2 switches, stats, the k estimate against counted
// elements, and every bad input a clean sprune::error.
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "cli_util.h"
#include "test_util.h"
#include "sprune/file.h"
#include "sprune/plant.h"
#include "sprune/pipeline.h"
#include "sprune/render/progress.h"
#include "sprune/render/render.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

struct quad {
    vec3f corners[4];
    vec3f color;
};

// A .sprune file of the given quads (each its own element).
void write_quads(const std::string& path, const std::vector<quad>& quads) {
    mesh m;
    for (const quad& q : quads) {
        for (vec3f c : q.corners) {
            m.face_indices.push_back(uint32_t(m.positions.size()));
            m.positions.push_back(c);
            m.colors.push_back(q.color);
        }
        m.face_sizes.push_back(4);
    }
    write_sprune(path, prepare_elements(m, {}), {});
}

// A quad in the plane y = const, spanning [x0, x1] x [z0, z1].
quad quad_y(float y, float x0, float x1, float z0, float z1, vec3f color) {
    return {{{x0, y, z0}, {x1, y, z0}, {x1, y, z1}, {x0, y, z1}}, color};
}

// The camera of the closed-form tests: at (0, -5, 0) looking +y, up +z, so a
// point (x, 0, z) projects to pixel x = W/2 (1 + x / (5 tan_half aspect)).
render_scene facing_scene(const std::string& file, int width, int height, int spp) {
    render_scene s;
    s.cam.position = {0, -5, 0};
    s.cam.look_at = {0, 0, 0};
    s.cam.up = {0, 0, 1};
    s.cam.fov_deg = 40;
    s.cam.width = width;
    s.cam.height = height;
    s.settings.spp = spp;
    s.settings.threads = 2;
    render_object o;
    o.file = file;
    s.objects.push_back(o);
    return s;
}

// Film coordinate (pixels) of world x or z on the plane y = plane_y.
double film_x(const render_scene& s, double x, double plane_y = 0) {
    double tan_half = std::tan(s.cam.fov_deg * M_PI / 360);
    double aspect = double(s.cam.width) / s.cam.height;
    return s.cam.width / 2.0 * (1 + x / ((plane_y + 5) * tan_half * aspect));
}
double film_y(const render_scene& s, double z, double plane_y = 0) {
    double tan_half = std::tan(s.cam.fov_deg * M_PI / 360);
    return s.cam.height / 2.0 * (1 - z / ((plane_y + 5) * tan_half));
}

std::string plant_file(temp_dir& dir, uint64_t leaves) {
    std::string path = dir / "plant.sprune";
    write_sprune(path, prepare_elements(generate_plant({.leaves = leaves, .seed = 1}), {}), {});
    return path;
}

void expect_error(const std::function<void()>& f, const std::string& needle) {
    try {
        f();
        ADD_FAILURE() << "no error; expected one mentioning '" << needle << "'";
    } catch (const error& e) {
        EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
}

}  // namespace

// A quad facing the camera, lit along the view direction, nothing in the way:
// every covered pixel is albedo * (sun * 1 + sky), the rest background; edge
// pixels are covered by whole strata of the m x m grid.
TEST(Render, LitQuadIsExact) {
    temp_dir dir("render-quad");
    const vec3f albedo{0.5f, 0.25f, 0.125f};
    write_quads(dir / "quad.sprune", {quad_y(0, -1, 1, -1.2f, 0.7f, albedo)});
    render_scene s = facing_scene(dir / "quad.sprune", 40, 32, 4);
    s.sun = {{0, -1, 0}, {1, 1, 1}};  // toward the camera: cos = 1 on the quad
    s.sky = {0.25f, 0.25f, 0.25f};
    s.settings.trace_every_pixel = true;  // every sample's ray counted below
    render_result r = render(s);
    ASSERT_EQ(r.img.width, 40);
    ASSERT_EQ(r.img.height, 32);

    const double x0 = film_x(s, -1), x1 = film_x(s, 1), y0 = film_y(s, 0.7), y1 = film_y(s, -1.2);
    const int m = s.settings.spp;
    int inside = 0, outside = 0, edges = 0;
    for (int y = 0; y < 32; ++y) {
        for (int x = 0; x < 40; ++x) {
            const float* p = r.img.pixel(x, y);
            // The pixel's coverage of the quad's rectangle on the film, per axis.
            double cx = std::clamp(std::min(x + 1.0, x1) - std::max(double(x), x0), 0.0, 1.0);
            double cy = std::clamp(std::min(y + 1.0, y1) - std::max(double(y), y0), 0.0, 1.0);
            if (cx == 1 && cy == 1) {
                ++inside;
                // The normal of an axis-aligned quad and the sun are exact, so cos = 1
                // exactly; the colour is interpolated from equal corners, whose weights
                // sum to 1 within a few ulps: 1e-6 relative covers them.
                EXPECT_EQ(p[3], 1.0f);
                EXPECT_NEAR(p[0], 0.5 * 1.25, 1e-6);
                EXPECT_NEAR(p[1], 0.25 * 1.25, 1e-6);
                EXPECT_NEAR(p[2], 0.125 * 1.25, 1e-6);
            } else if (cx == 0 || cy == 0) {
                ++outside;
                EXPECT_EQ(p[3], 0.0f);
                EXPECT_EQ(p[0], 0.0f);
            } else if (cy == 1 || cx == 1) {
                // Along one edge: the strata on the quad's side of the edge hit, those
                // beyond miss, one column (or row) of m strata can go either way.
                ++edges;
                double c = cx * cy;
                EXPECT_GE(p[3], std::floor(c * m) / m - 1e-6) << x << "," << y;
                EXPECT_LE(p[3], std::ceil(c * m) / m + 1e-6) << x << "," << y;
                EXPECT_NEAR(p[0], p[3] * 0.5 * 1.25, 1e-6);
            }
        }
    }
    EXPECT_GT(inside, 100);
    EXPECT_GT(outside, 100);
    EXPECT_GT(edges, 20);
    // Stats of the one-quad scene.
    EXPECT_EQ(r.stats.elements_total, 1u);
    EXPECT_EQ(r.stats.triangles, 2u);
    // Primary rays: one per sample; shadow rays: one per lit hit sample.
    uint64_t hit_samples = 0;
    for (int i = 0; i < 40 * 32; ++i) hit_samples += uint64_t(std::lround(r.img.rgba[4 * size_t(i) + 3] * 16));
    EXPECT_EQ(r.stats.rays, uint64_t(40 * 32 * 16) + hit_samples);
}

// A quad over a sky-blue background, and the same quad with none, each
// written as PNG and EXR and composited over that background by oiiotool, a
// standard reader of both formats' alpha: no pixel may be brighter, in any
// channel, than both the object and the background. An edge pixel mixes the
// two; one that counted the background twice (colour holding the sky, alpha
// the coverage), or whose PNG colour was divided by alpha in sRGB, is a
// white fringe.
TEST(Render, SilhouettesHaveNoFringeOverTheBackground) {
    if (!have_program("oiiotool")) GTEST_SKIP() << "oiiotool is not installed (scripts/install-deps installs it)";
    temp_dir dir("render-fringe");
    write_quads(dir / "quad.sprune", {quad_y(0, -0.77f, 0.63f, -0.71f, 0.58f, {0.1f, 0.45f, 0.05f})});
    const vec3f sky_blue{0.55f, 0.7f, 0.9f};
    image behind(16, 16);
    for (size_t p = 0; p < behind.rgba.size(); p += 4)
        behind.rgba[p] = sky_blue.x, behind.rgba[p + 1] = sky_blue.y, behind.rgba[p + 2] = sky_blue.z, behind.rgba[p + 3] = 1;
    for (bool drawn : {true, false}) {
        render_scene s = facing_scene(dir / "quad.sprune", 16, 16, 4);
        s.sun = {{0, -1, 0}, {1, 1, 1}};
        s.sky = {0, 0, 0};
        if (drawn) s.settings.background = sky_blue;
        const image img = render(s).img;
        int edges = 0;
        for (size_t p = 3; p < img.rgba.size(); p += 4) edges += img.rgba[p] > 0 && img.rgba[p] < 1;
        ASSERT_GT(edges, 10);
        const int centre_x = int((film_x(s, -0.77) + film_x(s, 0.63)) / 2);
        const int centre_y = int((film_y(s, 0.58) + film_y(s, -0.71)) / 2);
        ASSERT_EQ(img.pixel(centre_x, centre_y)[3], 1.0f);
        for (std::string ext : {".png", ".exr"}) {
            const std::string fg = dir / ("fg" + ext), bg = dir / ("bg" + ext), over = dir / "over.exr";
            write_image(fg, img);
            write_image(bg, behind);
            // A file without alpha is opaque: over anything, it is itself.
            auto in = OIIO::ImageInput::open(fg);
            ASSERT_TRUE(in) << fg;
            const std::string opaque = in->spec().alpha_channel < 0 ? " --ch R,G,B,A=1" : "";
            run_result r = run_program("", "oiiotool", fg + opaque + " " + bg + " --over -o " + over, dir);
            ASSERT_EQ(r.code, 0) << r.err;
            // Values as oiiotool reads and composites them: PNG's sRGB codes, EXR's linear.
            std::vector<float> sky(16 * 4);  // the first row of bg, RGBA
            auto behind_in = OIIO::ImageInput::open(bg);
            ASSERT_TRUE(behind_in && behind_in->spec().nchannels == 4) << bg;
            ASSERT_TRUE(behind_in->read_scanline(0, 0, OIIO::TypeDesc::FLOAT, sky.data())) << bg;
            const image composite = read_image(over);
            const float* object = composite.pixel(centre_x, centre_y);
            const float slack = ext == ".png" ? 2.0f / 255 : 1e-5f;  // 8-bit codes: a rounding each side
            for (int c = 0; c < 3; ++c) EXPECT_NEAR(composite.pixel(0, 0)[c], sky[c], slack) << ext << " the sky";
            for (int y = 0; y < 16; ++y)
                for (int x = 0; x < 16; ++x)
                    for (int c = 0; c < 3; ++c)
                        EXPECT_LE(composite.pixel(x, y)[c], std::max(object[c], sky[c]) + slack)
                            << ext << (drawn ? " with" : " without") << " a background, pixel " << x << "," << y
                            << " channel " << c << " (coverage " << img.pixel(x, y)[3] << ")";
        }
    }
}

// An occluder between the sun and a receiver: the receiver's shadowed pixels
// get only the sky term, its lit ones sun * cos + sky.
TEST(Render, ShadowLeavesOnlySky) {
    temp_dir dir("render-shadow");
    const vec3f receiver{0.5f, 0.5f, 0.5f}, occluder{1, 0, 0};
    // Sun toward +x, -y: a point (x, 0, z) is shadowed by the occluder at
    // y = -0.5, x in [0, 1] if x + 0.5 is in [0, 1].
    write_quads(dir / "scene.sprune",
                {quad_y(0, -2, 2, -2, 2, receiver), quad_y(-0.5f, 0, 1, -0.5f, 0.5f, occluder)});
    render_scene s = facing_scene(dir / "scene.sprune", 48, 48, 2);
    s.objects[0].prune = false;  // two elements only: nothing to prune
    s.sun = {{1, -1, 0}, {1, 1, 1}};
    s.sky = {0.2f, 0.2f, 0.2f};
    render_result r = render(s);
    const double cosine = std::sqrt(0.5);
    int shadowed = 0, lit = 0;
    for (int y = 0; y < 48; ++y) {
        for (int x = 0; x < 48; ++x) {
            // The receiver points the pixel sees, as a box: [wx0, wx1] x [wz0, wz1].
            double tan_half = std::tan(20 * M_PI / 180);
            double wx0 = (2.0 * x / 48 - 1) * 5 * tan_half, wx1 = (2.0 * (x + 1) / 48 - 1) * 5 * tan_half;
            double wz1 = (1 - 2.0 * y / 48) * 5 * tan_half, wz0 = (1 - 2.0 * (y + 1) / 48) * 5 * tan_half;
            // The occluder hides x in [0, 1.11] (its projection); keep clear of it and
            // of the shadow's edges by a margin: classification must be certain.
            bool in_shadow = wx0 > -0.45 && wx1 < -0.05 && wz0 > -0.45 && wz1 < 0.45;
            bool in_sun = wx1 < -0.6 && wx0 > -1.8 && std::fabs(wz0) < 1.8 && std::fabs(wz1) < 1.8;
            const float* p = r.img.pixel(x, y);
            // Colours are sums of 4 equal samples of products of exact inputs
            // (cos = sqrt(0.5) in float): 1e-6 absolute covers the rounding.
            if (in_shadow) {
                ++shadowed;
                EXPECT_NEAR(p[0], 0.5 * 0.2, 1e-6) << x << "," << y;
                EXPECT_NEAR(p[1], 0.5 * 0.2, 1e-6);
                EXPECT_EQ(p[3], 1.0f);
            } else if (in_sun) {
                ++lit;
                EXPECT_NEAR(p[0], 0.5 * (cosine + 0.2), 1e-6) << x << "," << y;
                EXPECT_EQ(p[3], 1.0f);
            }
        }
    }
    EXPECT_GT(shadowed, 10);
    EXPECT_GT(lit, 50);
}

// Same inputs and seed, 1 or 2 threads: the same image, bit for bit; and the
// same again from a second run. A pruned plant in shaded contrast exercises
// the pre-pass's sums as well.
TEST(Render, DeterministicAcrossThreadCounts) {
    temp_dir dir("render-threads");
    std::string plant = plant_file(dir, 20000);
    for (contrast_mode mode : {contrast_mode::albedo, contrast_mode::shaded}) {
        render_scene s;
        s.cam.position = {0, -6, 1.2f};
        s.cam.look_at = {0, 0, 1.2f};
        s.cam.width = 64;
        s.cam.height = 48;
        s.settings.spp = 3;
        render_object o;
        o.file = plant;
        o.view.u = 0.3;
        o.contrast = mode;
        s.objects.push_back(o);
        s.settings.threads = 1;
        render_result one = render(s);
        s.settings.threads = 2;
        render_result two = render(s);
        render_result again = render(s);
        EXPECT_EQ(one.img.rgba, two.img.rgba) << to_string(mode);
        EXPECT_EQ(two.img.rgba, again.img.rgba) << to_string(mode);
        double coverage = 0;
        for (size_t i = 3; i < one.img.rgba.size(); i += 4) coverage += one.img.rgba[i];
        EXPECT_GT(coverage, 50) << "the plant should be in view";
        s.settings.seed = 2;
        EXPECT_NE(render(s).img.rgba, two.img.rgba) << "the seed should matter";
    }
}

// Pixels outside the scene's bounds projected onto the film are the
// background without their rays being traced: the same image bit for bit as
// tracing every pixel, in views where the window is small, cut by the frame's
// edge, or absent (a corner of the bounds behind the camera), for a flattened
// object, for instances, for the pre-passes (the file has no table: its
// corrections are measured, on sparse pixels) and over a background colour.
TEST(Render, PixelsWhoseRaysMissAreTheBackgroundUntraced) {
    temp_dir dir("render-window");
    std::string plant = plant_file(dir, 20000);
    const vec3f c = sprune_reader(plant).info().bounds.center();
    struct view_case {
        const char* name;
        vec3f position, look_at;
        bool instances, measured, background;
        double traced_at_most;  // of every sample's ray
    };
    const view_case cases[] = {
        {"far", {c.x, c.y - 40, c.z}, c, false, false, false, 0.25},
        {"far, measured", {c.x, c.y - 40, c.z}, c, false, true, true, 0.25},
        {"far, instances", {c.x, c.y - 40, c.z}, c, true, false, true, 0.25},
        {"at the frame's edge", {c.x + 2.5f, c.y - 6, c.z}, {c.x + 2.5f, c.y, c.z}, false, false, false, 0.9},
        {"inside the bounds", {c.x, c.y - 0.2f, c.z}, {c.x, c.y + 1, c.z}, false, false, false, 1},
    };
    for (const view_case& v : cases) {
        SCOPED_TRACE(v.name);
        render_scene s;
        s.cam.position = v.position;
        s.cam.look_at = v.look_at;
        s.cam.width = 64;
        s.cam.height = 48;
        s.settings.spp = 3;
        s.settings.threads = 2;
        if (v.background) s.settings.background = vec3f{0.3f, 0.5f, 0.7f};
        s.settings.instancing = v.instances ? instancing_mode::on : instancing_mode::off;
        s.settings.prepass_divisor = 2;
        render_object o;
        o.file = plant;
        if (!v.measured) {  // the formula's corrections: no pre-passes
            o.contrast = contrast_mode::albedo;
            o.visible_area = false;
        }
        s.objects.push_back(o);
        if (v.instances) {
            s.objects.push_back(o);
            s.objects.back().transform = {1, 0, 0, 0.4f, 0, 1, 0, 0, 0, 0, 1, 0};
        }
        s.settings.trace_every_pixel = true;
        const render_result all = render(s);
        s.settings.trace_every_pixel = false;
        const render_result windowed = render(s);
        EXPECT_EQ(windowed.img.rgba, all.img.rgba);
        double coverage = 0;
        for (size_t i = 3; i < all.img.rgba.size(); i += 4) coverage += all.img.rgba[i];
        EXPECT_GT(coverage, 2) << "the plant should be in view";
        const double every = 64.0 * 48 * 9;
        EXPECT_LE(windowed.stats.rays, all.stats.rays);
        EXPECT_GE(all.stats.rays, uint64_t(every));
        // Primary rays only: the shadow rays are the same in both.
        const double traced = every - double(all.stats.rays - windowed.stats.rays);
        // (With pre-passes the totals hold their rays too: the bound is the
        // image pass's only where there are none.)
        if (!v.measured) {
            EXPECT_LE(traced, v.traced_at_most * every);
        }
        if (v.traced_at_most == 1) {
            EXPECT_EQ(windowed.stats.rays, all.stats.rays);
        }
    }
}

// --prune off is u = 1: the same image bit for bit, through the library and the CLI.
TEST(Render, PruneOffEqualsUOne) {
    temp_dir dir("render-pruneoff");
    std::string plant = plant_file(dir, 5000);
    render_scene s;
    s.cam.position = {0, -30, 1.2f};  // far: the plan would prune a lot
    s.cam.look_at = {0, 0, 1.2f};
    s.cam.width = s.cam.height = 48;
    s.settings.spp = 2;
    render_object o;
    o.file = plant;
    s.objects.push_back(o);
    render_result pruned = render(s);
    ASSERT_LT(pruned.stats.objects[0].u, 0.5);
    s.objects[0].prune = false;
    render_result off = render(s);
    s.objects[0].prune = true;
    s.objects[0].view.u = 1;
    render_result one = render(s);
    EXPECT_EQ(off.img.rgba, one.img.rgba);
    EXPECT_NE(off.img.rgba, pruned.img.rgba);
    EXPECT_EQ(off.stats.elements_loaded, 5000u);
    // The view's z and k are reported even with pruning off.
    EXPECT_DOUBLE_EQ(off.stats.objects[0].z, pruned.stats.objects[0].z);

    // Through the CLI: --prune off along the default view, against a JSON scene
    // with the same camera and u = 1.
    ASSERT_EQ(run_sprune("render " + plant + " --distance 30 --height 48 --spp 2 --prune off -o " +
                             dir / "off.exr", dir).code, 0);
    vec3f c = sprune_reader(plant).info().bounds.center();
    std::ofstream(dir / "u1.json") << nlohmann::json{
        {"camera", {{"position", {c.x, c.y - 30, c.z}}, {"look_at", {c.x, c.y, c.z}}}},
        {"image", {{"width", 48}, {"height", 48}, {"spp", 2}}},
        {"objects", {{{"file", "plant.sprune"}, {"u", 1}}}}}.dump();
    run_result u1 = run_sprune("render " + dir / "u1.json -o " + dir / "u1.exr", dir);
    ASSERT_EQ(u1.code, 0) << u1.err;
    EXPECT_EQ(read_image(dir / "off.exr").rgba, read_image(dir / "u1.exr").rgba);
}

// The stats file carries every key it documents, with sane values.
TEST(Render, StatsKeysPresent) {
    temp_dir dir("render-stats");
    std::string plant = plant_file(dir, 3000);
    run_result r = run_sprune("render " + plant + " --distance 12 --height 40 --width 50 --spp 2 --contrast shaded"
                              " --count-elements --stats " + dir / "stats.json -o " + dir / "out.png",
                              dir);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("Mrays/s"), std::string::npos) << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << "one summary line: " << r.out;
    auto j = nlohmann::json::parse(slurp(dir / "stats.json"));
    for (const char* key : {"elements_total", "elements_loaded", "u", "alpha", "k", "z", "triangles",
                            "build_seconds", "render_seconds", "peak_rss_bytes", "embree_bytes",
                            "rays_per_second", "counted_k", "effective_k", "kmax", "objects"})
        EXPECT_TRUE(j.contains(key)) << key;
    EXPECT_EQ(j["elements_total"], 3000);
    EXPECT_LE(j["elements_loaded"].get<uint64_t>(), 3000u);
    EXPECT_EQ(j["kmax"], 4);  // --kmax not given: spp * spp
    EXPECT_GT(j["rays_per_second"].get<double>(), 0);
    EXPECT_GT(j["embree_bytes"].get<uint64_t>(), 0u);
    EXPECT_GT(j["peak_rss_bytes"].get<uint64_t>(), 0u);
    EXPECT_EQ(j["width"], 50);
    EXPECT_TRUE(j["objects"][0].contains("mean_shaded"));
    image img = read_image(dir / "out.png");
    EXPECT_EQ(img.width, 50);
    EXPECT_EQ(img.height, 40);
}

// A 40,000-leaf plant 6 units away, 96 x 96, 8 x 8 samples, pruned to
// u = 0.1 (hard enough that the calibrated alpha is well below 1), the
// calibration pre-passes shooting every pixel.
static render_scene calibrated_plant_scene(const std::string& plant) {
    render_scene s;
    s.cam.position = {0, -6, 1.2f};
    s.cam.look_at = {0, 0, 1.2f};
    s.cam.width = s.cam.height = 96;
    s.settings.spp = 8;
    s.settings.prepass_divisor = 1;
    render_object o;
    o.file = plant;
    o.view.u = 0.1;
    s.objects.push_back(o);
    return s;
}

// The visible-area factor the coverage model asks of a calibrated scene,
// solved here, apart from the renderer's solver: the object rendered
// unpruned (prune off) and pruned with 1/u alone (visible area off), both
// through render() at the pre-passes' samples (at least 4 x 4), and the
// pixels the pre-passes shoot picked from the full frames (every pixel at
// divisor 1; else a pair (x, x + 1) every `divisor` pixels, x = divisor i +
// divisor / 2, on rows divisor j + divisor / 2: render_pass.h). A pixel's
// samples depend on the seed and its full-frame index alone, so these are
// the pre-passes' own coverages. The model: a pruned pixel of coverage C
// covers 1 - (1 - C)^f with a further factor f; f makes the pruned pixels'
// sum the unpruned one's, a pixel every sample hit taken as half a sample
// short in both. Bisection on ln f over [1e-6, 1e6].
static double expected_area_factor(render_scene s, int stride) {
    s.settings.spp = std::max(s.settings.spp, 4);
    const int width = s.cam.width, height = s.cam.height;
    for (render_object& o : s.objects) {
        o.contrast = contrast_mode::off;
        o.visible_area = false;
    }
    const image trial = render(s).img;
    for (render_object& o : s.objects) o.prune = false;
    const image reference = render(s).img;
    std::vector<double> pruned;
    double target = 0;
    // A pixel all of whose samples hit: half a sample short (calibration.h).
    const double most = 1 - 0.5 / (s.settings.spp * s.settings.spp);
    auto take = [&](int x, int y) {
        target += std::min(double(reference.pixel(x, y)[3]), most);
        pruned.push_back(std::min(double(trial.pixel(x, y)[3]), most));
    };
    if (stride == 1) {
        for (int y = 0; y < height; ++y)
            for (int x = 0; x < width; ++x) take(x, y);
    } else {
        for (int j = 0; j < std::max(1, height / stride); ++j)
            for (int i = 0; i < std::max(1, width / stride); ++i)
                for (int dx : {0, 1}) take(std::min(width - 1, stride * i + stride / 2 + dx), stride * j + stride / 2);
    }
    auto covered = [&](double f) {
        double sum = 0;
        for (double c : pruned) sum += 1 - std::pow(1 - c, f);
        return sum;
    };
    double lo = std::log(1e-6), hi = std::log(1e6);
    for (int i = 0; i < 200; ++i) {
        const double mid = 0.5 * (lo + hi);
        (covered(std::exp(mid)) < target ? lo : hi) = mid;
    }
    return std::exp(0.5 * (lo + hi));
}

// Shaded contrast pulls each hit's shaded colour toward the type's mean: with
// alpha < 1 the covered pixels vary less than without correction.
TEST(Render, ShadedContrastLowersVariance) {
    temp_dir dir("render-shaded");
    std::string plant = plant_file(dir, 40000);
    render_scene s = calibrated_plant_scene(plant);
    auto covered_variance = [](const image& img) {
        double sum = 0, sum2 = 0, n = 0;
        for (size_t i = 0; i < img.rgba.size(); i += 4) {
            if (img.rgba[i + 3] < 1) continue;
            double y = 0.2126 * img.rgba[i] + 0.7152 * img.rgba[i + 1] + 0.0722 * img.rgba[i + 2];
            sum += y;
            sum2 += y * y;
            n += 1;
        }
        return n > 1 ? sum2 / n - (sum / n) * (sum / n) : -1.0;
    };
    s.objects[0].contrast = contrast_mode::off;
    render_result off = render(s);
    s.objects[0].contrast = contrast_mode::shaded;
    render_result shaded = render(s);
    double alpha = shaded.stats.objects[0].alpha;
    ASSERT_LT(alpha, 0.95);
    ASSERT_EQ(shaded.stats.objects[0].mean_shaded.size(), 1u);
    EXPECT_EQ(off.img.rgba.size(), shaded.img.rgba.size());
    double v_off = covered_variance(off.img), v_shaded = covered_variance(shaded.img);
    ASSERT_GT(v_off, 0);
    // The per-sample deviations shrink by alpha, so the variance of fully covered
    // pixels by about alpha^2; "less than off" is the claim, with no tolerance.
    EXPECT_LT(v_shaded, v_off);
}

// Item 5: k = k1 z^2 against the distinct elements the renderer counts in the
// plant's fully covered pixels, at three distances. k1 is measured once, at
// z = 1.5 (k1 = counted k / z^2): the test checks the paper's z^2 law that
// carries it to three other distances. The header-only estimate
// (n over the bounding box's mean projected area, estimate_k1) is printed
// beside it: on this plant it is 0.4 to 0.7 of the counted k, because the
// bush covers about a third of its box.
TEST(Render, KEstimateMatchesCountedElements) {
    temp_dir dir("render-k");
    std::string plant = plant_file(dir, 320000);  // the built-in plant as the paper's
    sprune_reader file(plant);
    double total_area = file.info().types[0].total_area;
    double element_size = std::sqrt(total_area / 320000);
    vec3f centre = file.info().bounds.center();
    const int height = 160;  // enough for the plant at z = 1
    auto count_at = [&](double z) {
        render_scene s;
        s.cam.height = s.cam.width = height;
        // z = distance * pixel angle / element size (z_from_distance) solved for distance.
        double distance = z * element_size * height / (2 * std::tan(40 * M_PI / 360));
        s.cam.position = centre - vec3f{0, float(distance), 0};
        s.cam.look_at = centre;
        // 16 x 16 samples: the count of distinct elements grows with the samples (tiny
        // visible fragments of occluded leaves); 256 keeps k < kmax / 4 here.
        s.settings.spp = 16;
        s.settings.count_elements = true;
        render_object o;
        o.file = plant;
        o.prune = false;  // count the unpruned plant
        s.objects.push_back(o);
        render_result r = render(s);
        const object_render_stats& st = r.stats.objects[0];
        EXPECT_NEAR(st.z, z, 1e-3 * z);
        EXPECT_GT(st.counted_pixels, 200u);
        return st;
    };
    const double z_ref = 1.5;
    double k1 = count_at(z_ref).counted_k / (z_ref * z_ref);
    for (double z : {1.0, 1.25, 2.0}) {
        object_render_stats st = count_at(z);
        double predicted = k1 * z * z;
        // The bound set for k1 z^2: within 30% of the counted mean.
        EXPECT_NEAR(predicted / st.counted_k, 1.0, 0.3)
            << "z " << z << ": k1 z^2 = " << predicted << ", counted " << st.counted_k;
        std::printf("z %.2f: k1 z^2 %.2f (k1 %.2f measured at z %.1f), counted %.2f (effective %.2f) over %llu "
                    "pixels; header estimate %.2f\n",
                    z, predicted, k1, z_ref, st.counted_k, st.effective_k, (unsigned long long)st.counted_pixels,
                    st.k);
    }
}

// Distinct elements per fully covered pixel, counted apart from the
// renderer: every face of the file projected by the pinhole camera of
// film_x / film_y (right = forward x up, film y down), rasterized into a
// depth buffer of m x m samples a pixel at the strata's centres, the nearest
// face kept (1 / depth is linear on the film); then, over the pixels whose
// every sample hit, the mean number of distinct elements among their samples.
struct visible_count {
    double k = 0;
    uint64_t pixels = 0;
};
static vec3f unit(vec3f v) { return v * (1 / length(v)); }
static visible_count count_visible_elements(const std::string& path, const camera& cam, int m) {
    sprune_reader file(path);
    element_prefix all = file.prefix(file.info().element_count);
    const vec3f forward = unit(cam.look_at - cam.position);
    const vec3f right = unit(cross(forward, cam.up));
    const vec3f up = cross(right, forward);
    const double tan_half = std::tan(cam.fov_deg * M_PI / 360), aspect = double(cam.width) / cam.height;
    const int sw = cam.width * m, sh = cam.height * m;  // the sample grid
    struct projected {
        double x, y, w;  // sample units; w = 1 / depth
    };
    auto project = [&](vec3f p) {
        const vec3f d = p - cam.position;
        const double depth = dot(d, forward);
        const double fx = cam.width / 2.0 * (1 + dot(d, right) / (depth * tan_half * aspect));
        const double fy = cam.height / 2.0 * (1 - dot(d, up) / (depth * tan_half));
        return projected{fx * m, fy * m, 1 / depth};
    };
    std::vector<float> nearest(size_t(sw) * size_t(sh), 0);
    std::vector<uint32_t> owner(nearest.size(), UINT32_MAX);
    auto triangle = [&](projected a, projected b, projected c, uint32_t element) {
        const double area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
        if (area == 0 || a.w <= 0 || b.w <= 0 || c.w <= 0) return;
        const int x0 = std::max(0, int(std::floor(std::min({a.x, b.x, c.x}) - 0.5)));
        const int x1 = std::min(sw - 1, int(std::ceil(std::max({a.x, b.x, c.x}))));
        const int y0 = std::max(0, int(std::floor(std::min({a.y, b.y, c.y}) - 0.5)));
        const int y1 = std::min(sh - 1, int(std::ceil(std::max({a.y, b.y, c.y}))));
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) {
                const double px = x + 0.5, py = y + 0.5;
                const double wa = ((b.x - px) * (c.y - py) - (b.y - py) * (c.x - px)) / area;
                const double wb = ((c.x - px) * (a.y - py) - (c.y - py) * (a.x - px)) / area;
                const double wc = 1 - wa - wb;
                if (wa < 0 || wb < 0 || wc < 0) continue;
                const float w = float(wa * a.w + wb * b.w + wc * c.w);
                const size_t i = size_t(y) * size_t(sw) + size_t(x);
                if (w > nearest[i]) nearest[i] = w, owner[i] = element;
            }
    };
    for (uint32_t e = 0; e < all.elements.size(); ++e) {
        const element_record& r = all.elements[e];
        for (uint32_t f = r.first_face; f < r.first_face + r.face_count; ++f) {
            const face& fc = all.faces[f];
            projected v[4];
            for (int c = 0; c < 4; ++c) v[c] = project(all.vertices[fc.v[c]].position);
            triangle(v[0], v[1], v[2], e);
            if (!fc.is_triangle()) triangle(v[0], v[2], v[3], e);
        }
    }
    visible_count count;
    double sum = 0;
    std::vector<uint32_t> ids;
    for (int py = 0; py < cam.height; ++py)
        for (int px = 0; px < cam.width; ++px) {
            ids.clear();
            for (int j = 0; j < m; ++j)
                for (int i = 0; i < m; ++i) ids.push_back(owner[size_t(py * m + j) * size_t(sw) + size_t(px * m + i)]);
            if (std::find(ids.begin(), ids.end(), UINT32_MAX) != ids.end()) continue;
            std::sort(ids.begin(), ids.end());
            sum += double(std::unique(ids.begin(), ids.end()) - ids.begin());
            ++count.pixels;
        }
    count.k = count.pixels ? sum / double(count.pixels) : 0;
    return count;
}

// The k a calibrated render uses for equation 17 (the table's: k counted
// among 16 x 16 samples of fully covered pixels from 12 directions,
// interpolated over directions and footprints) against the independent count
// above, from a view between the table's directions, at three distances:
// within 15% (measured 1.00, 0.94, 0.91 of the count at z = 1, 1.5, 2: the
// interpolation's error). The renderer's own count (count_elements, the
// object unpruned) within 5% (measured 1.00, 1.00, 0.98: jittered samples
// against the strata's centres). The header-only estimate k1 z^2 that an
// uncalibrated file's render uses is printed beside them: it is 0.42 to
// 0.67 of the count (docs/results.md, "The k estimate").
TEST(Render, KUsedMatchesAnIndependentCount) {
    temp_dir dir("render-k-independent");
    std::string plant = plant_file(dir, 40000);
    ASSERT_EQ(run_sprune("calibrate " + plant + " -o " + dir / "calibrated.sprune --directions 12", dir).code, 0);
    sprune_reader file(plant);
    const double element_size = std::sqrt(file.info().types[0].total_area / 40000);
    const vec3f centre = file.info().bounds.center();
    for (double z : {1.0, 1.5, 2.0}) {
        render_scene s;
        s.cam.width = s.cam.height = 96;
        // z = distance * pixel angle / element size (z_from_distance) solved for distance.
        const double distance = z * element_size * s.cam.height / (2 * std::tan(40 * M_PI / 360));
        s.cam.position = centre - vec3f{0.3f * float(distance), 0.954f * float(distance), 0.0f};
        s.cam.look_at = centre;
        s.settings.spp = 16;
        s.settings.count_elements = true;
        s.settings.threads = 2;
        render_object o;
        o.file = dir / "calibrated.sprune";
        s.objects.push_back(o);
        const visible_count independent = count_visible_elements(plant, s.cam, 16);
        ASSERT_GT(independent.pixels, 200u) << "z " << z;
        render_result calibrated = render(s);
        const object_render_stats& table = calibrated.stats.objects[0];
        ASSERT_EQ(table.calibration, "table");
        EXPECT_NEAR(table.z, z, 1e-3 * z);
        EXPECT_NEAR(table.table_k_unpruned / independent.k, 1.0, 0.15)
            << "z " << z << ": table k " << table.table_k_unpruned << ", counted here " << independent.k;
        // The uncalibrated file unpruned: the renderer counts the same elements.
        s.objects[0].file = plant;
        s.objects[0].prune = false;
        const object_render_stats header = render(s).stats.objects[0];
        EXPECT_NEAR(header.counted_k / independent.k, 1.0, 0.05) << "z " << z;
        std::printf("z %.2f: counted here %.2f over %llu pixels; table k %.2f; renderer's count %.2f over %llu "
                    "pixels; header estimate k1 z^2 %.2f\n",
                    z, independent.k, (unsigned long long)independent.pixels, table.table_k_unpruned,
                    header.counted_k, (unsigned long long)header.counted_pixels, header.k);
    }
}

// Bad input: each a clean sprune::error naming what is wrong.
TEST(Render, BadInputsAreCleanErrors) {
    temp_dir dir("render-bad");
    write_quads(dir / "quad.sprune", {quad_y(0, -1, 1, -1, 1, {0.5f, 0.5f, 0.5f})});
    expect_error([&] { read_scene_json(dir / "missing.json"); }, "missing.json");
    {
        std::ofstream(dir / "syntax.json") << "{\n  \"objects\": [\n    {\"file\": \"quad.sprune\",}\n  ]\n}\n";
        expect_error([&] { read_scene_json(dir / "syntax.json"); }, "syntax.json:3:");
    }
    {
        std::ofstream(dir / "noobj.json") << "{\"objects\": [{\"file\": \"nothere.sprune\"}]}\n";
        expect_error([&] { read_scene_json(dir / "noobj.json"); }, "nothere.sprune");
    }
    {
        std::ofstream(dir / "badkey.json") << "{\"objects\": [{\"file\": \"quad.sprune\", \"trasform\": []}]}\n";
        expect_error([&] { read_scene_json(dir / "badkey.json"); }, "objects[0]: unknown key 'trasform'");
    }
    render_scene s = facing_scene(dir / "quad.sprune", 8, 8, 2);
    s.settings.spp = 0;
    expect_error([&] { render(s); }, "spp");
    s.settings.spp = 2;
    s.cam.width = 0;
    expect_error([&] { render(s); }, "width");
    s.cam.width = 8;
    s.cam.look_at = s.cam.position;
    expect_error([&] { render(s); }, "look_at");
    s.cam.look_at = {0, 0, 0};
    // An object's view forces at most one of u and z, and no distance beside
    // it (the camera's position gives the distance).
    s.objects[0].view = {.u = 0.5, .z = 4};
    expect_error([&] { render(s); }, "give at most one of u and z");
    s.objects[0].view = {.u = 0.5, .distance = 10};
    expect_error([&] { render(s); }, "a forced u or z takes no distance");
    s = facing_scene(dir / "gone.sprune", 8, 8, 2);
    expect_error([&] { render(s); }, "gone.sprune");

    // The same through the command line: exit 1, one line naming the problem.
    auto clean = [&](const std::string& args, const std::string& needle) {
        run_result r = run_sprune("render " + args, dir);
        EXPECT_EQ(r.code, 1) << args << ": " << r.err;
        EXPECT_EQ(r.err.rfind("sprune: error: ", 0), 0u) << r.err;
        EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    };
    std::string quad = dir / "quad.sprune";
    clean(dir / "missing.json -o " + dir / "x.png", "missing.json");
    clean(dir / "syntax.json -o " + dir / "x.png", "syntax.json:3:");
    clean(dir / "noobj.json -o " + dir / "x.png", "nothere.sprune");
    clean(quad + " --distance 5 --spp 0 -o " + dir / "x.png", "spp");
    clean(quad + " --distance 5 --width 0 -o " + dir / "x.png", "width");
    clean(quad + " --distance 5 --contrast loud -o " + dir / "x.png", "contrast");
    clean(dir / "absent.sprune --distance 5 -o " + dir / "x.png", "absent.sprune");
}

// A JSON scene: a transform moves the object, and per-object parameters apply.
TEST(Render, JsonSceneTransformsAndPrunes) {
    temp_dir dir("render-json");
    write_quads(dir / "quad.sprune", {quad_y(0, -1, 1, -1, 1, {0.5f, 0.5f, 0.5f})});
    std::ofstream(dir / "scene.json") << R"({
  "camera": {"position": [0, -5, 0], "look_at": [0, 0, 0], "up": [0, 0, 1], "fov": 40},
  "image": {"width": 32, "height": 32, "spp": 2, "background": [0, 0, 1]},
  "sun": {"direction": [0, -1, 0], "color": [1, 1, 1]},
  "sky": {"color": [0, 0, 0]},
  "objects": [{"file": "quad.sprune", "transform": [[0.5, 0, 0, 1], [0, 1, 0, 0], [0, 0, 0.5, 0]],
               "contrast": "off"}]
})";
    render_scene s = read_scene_json(dir / "scene.json");
    ASSERT_EQ(s.objects.size(), 1u);
    EXPECT_EQ(s.objects[0].contrast, contrast_mode::off);
    render_result r = render(s);
    // The quad, halved and moved to x in [0.5, 1.5], z in [-0.5, 0.5].
    double x0 = film_x(s, 0.5), x1 = film_x(s, 1.5), y0 = film_y(s, 0.5), y1 = film_y(s, -0.5);
    int px = int((x0 + x1) / 2), py = int((y0 + y1) / 2);
    EXPECT_EQ(r.img.pixel(px, py)[3], 1.0f);
    EXPECT_NEAR(r.img.pixel(px, py)[0], 0.5, 1e-6);  // albedo * cos 1, in float
    EXPECT_EQ(r.img.pixel(2, 2)[3], 0.0f);
    EXPECT_EQ(r.img.pixel(2, 2)[2], 1.0f);           // the blue background
    EXPECT_EQ(r.img.pixel(int(film_x(s, -0.5)), 16)[3], 0.0f);  // where the untransformed quad was
}

// The factor the render ends with: the model's (expected_area_factor), and
// where its pruned coverage missed the unpruned one's by more than 1% the
// renderer's one secant step in log-log through the pruned pre-passes at
// f = 1 and at the model's factor (render.cpp), recomputed here from the
// coverages the stats give.
static double expected_final_factor(const object_render_stats& st, double model) {
    if (st.area_first_guess[0] == 0) return model;
    EXPECT_NEAR(st.area_first_guess[0], model, 1e-6 * model);  // the first guess is the model's
    const double target = st.prepass_coverage[0], at_one = st.prepass_coverage[1], at_guess = st.area_first_guess[1];
    EXPECT_GT(std::fabs(at_guess / target - 1), 0.01);  // stepped only where it missed by more than 1%
    const double slope = std::log(at_guess / at_one) / std::log(model);
    return model * std::clamp(std::exp(std::log(target / at_guess) / slope), 0.25, 4.0);
}

// The calibration's edge cases (found in review): the background must not
// enter the measured hit colours; strong pruning must still find an area
// factor; a frame smaller than the pre-pass stride must still be measured.
TEST(Render, CalibrationEdgeCases) {
    temp_dir dir("render-calibration");
    std::string plant = plant_file(dir, 40000);
    render_scene s = calibrated_plant_scene(plant);
    render_result black = render(s);
    s.settings.background = {0.5f, 0.5f, 0.5f};
    render_result grey = render(s);
    const object_render_stats &b = black.stats.objects[0], &g = grey.stats.objects[0];
    ASSERT_LT(b.alpha, 1.0);
    // Same geometry and samples: only float rounding of the subtracted background differs.
    EXPECT_NEAR(g.alpha, b.alpha, 1e-3);
    EXPECT_EQ(g.area_factor, b.area_factor);  // coverage does not see colours at all

    s.settings.background = {0, 0, 0};
    s.objects[0].view.u = 0.01;  // 1/u over-covers most here: the factor must move, not stay 1
    render_result strong = render(s);
    const object_render_stats& st = strong.stats.objects[0];
    // The model's factor, solved apart from the renderer on the same pixels
    // and samples: the two agree to the bisections' precision and float sums.
    const double model = expected_area_factor(s, strong.stats.prepass_stride);
    const double expected = expected_final_factor(st, model);
    EXPECT_NEAR(st.area_factor, expected, 1e-6 * expected);
    EXPECT_LT(model, 0.9);  // the case is a strong one: 1/u over-covers
    EXPECT_GT(st.area_factor, 1e-3);  // strictly inside the solver's bracket [1e-3, 1e3]
    EXPECT_LT(st.area_factor, 1e3);
    EXPECT_LT(std::fabs(st.prepass_coverage[2] - st.prepass_coverage[0]),
              std::fabs(st.prepass_coverage[1] - st.prepass_coverage[0]));
    std::printf("u 0.01: area factor %.6g (the model's %.6g), coverage unpruned %.4f, 1/u %.4f, factor %.4f\n",
                st.area_factor, expected, st.prepass_coverage[0], st.prepass_coverage[1], st.prepass_coverage[2]);

    s.objects[0].view.u = 0.1;
    s.settings.prepass_divisor = 4;
    s.cam.height = 1;  // under two strides of the pre-pass: shot whole
    render_result thin = render(s);
    EXPECT_GT(thin.stats.objects[0].prepass_coverage[0], 0);
}

// The calibration as shipped: the defaults' pre-pass divisor (a pixel pair
// every 4 pixels) and samples (8 x 8), on the plant of the other calibrated
// tests. The factor is the model's on the pixels the sparse pre-passes
// shoot (solved here), inside the bracket, and the pruned pre-pass then
// covers nearer what the unpruned one does than by 1/u alone.
TEST(Render, CalibrationWithTheShippedDefaults) {
    temp_dir dir("render-calibration-defaults");
    std::string plant = plant_file(dir, 40000);
    render_scene s = calibrated_plant_scene(plant);
    s.settings = render_settings{};
    ASSERT_EQ(s.settings.prepass_divisor, 4);
    ASSERT_EQ(s.settings.spp, 8);
    ASSERT_TRUE(s.objects[0].visible_area);
    ASSERT_EQ(s.objects[0].contrast, contrast_mode::shaded);
    s.settings.threads = 2;
    render_result r = render(s);
    const object_render_stats& st = r.stats.objects[0];
    EXPECT_EQ(st.calibration, "measured");
    // The plant covers about 600 of the frame's 9,216 pixels, under 100 of
    // the sparse pairs': every pre-pass is shot whole.
    EXPECT_EQ(r.stats.prepass_stride, 1);
    const double model = expected_area_factor(s, r.stats.prepass_stride);
    const double expected = expected_final_factor(st, model);
    EXPECT_NEAR(st.area_factor, expected, 1e-6 * expected);
    EXPECT_GT(st.area_factor, 1e-3);
    EXPECT_LT(st.area_factor, 1e3);
    EXPECT_NE(st.area_factor, 1.0);
    // With the factor the pruned pre-pass covers nearer what the unpruned
    // one does than by 1/u alone, and where the model's factor was stepped
    // from, nearer than with it.
    EXPECT_LT(std::fabs(st.prepass_coverage[2] - st.prepass_coverage[0]),
              std::fabs(st.prepass_coverage[1] - st.prepass_coverage[0]));
    if (st.area_first_guess[0] > 0) {
        EXPECT_LT(std::fabs(st.prepass_coverage[2] - st.prepass_coverage[0]),
                  std::fabs(st.area_first_guess[1] - st.prepass_coverage[0]));
    }
    EXPECT_GT(st.alpha, 0.0);
    EXPECT_LE(st.alpha, 1.0);
    std::printf("defaults: area factor %.6f (expected %.6f; the model's %.6f, covering %.4f), coverage unpruned %.4f, "
                "1/u %.4f, factor %.4f, alpha %.4f\n",
                st.area_factor, expected, st.area_first_guess[0], st.area_first_guess[1], st.prepass_coverage[0],
                st.prepass_coverage[1], st.prepass_coverage[2], st.alpha);

    // Near enough to fill half of a 320 x 320 frame, the plant covers
    // thousands of the sparse pairs: they are shot as the divisor says.
    s.cam.position = {0, -2.2f, 1.2f};
    s.cam.width = s.cam.height = 320;
    render_result near = render(s);
    const object_render_stats& n = near.stats.objects[0];
    EXPECT_EQ(near.stats.prepass_stride, 4);
    EXPECT_GT(n.prepass_coverage[0] * 2 * (320 / 4) * (320 / 4), 4096);
    const double near_model = expected_area_factor(s, near.stats.prepass_stride);
    EXPECT_NEAR(n.area_factor, expected_final_factor(n, near_model), 1e-6 * near_model);
    std::printf("near: stride %d, coverage unpruned %.4f, area factor %.6f (the model's %.6f)\n", near.stats.prepass_stride,
                n.prepass_coverage[0], n.area_factor, near_model);
}

// Sizes for --memory-budget and image.memory_budget: bytes, K, M, G, T as powers of 1024.
TEST(Render, ByteSizesParse) {
    EXPECT_EQ(parse_byte_size("123"), 123u);
    EXPECT_EQ(parse_byte_size("512M"), 512ull << 20);
    EXPECT_EQ(parse_byte_size("8G"), 8ull << 30);
    EXPECT_EQ(parse_byte_size("8g"), 8ull << 30);
    EXPECT_EQ(parse_byte_size("1.5GiB"), 3ull << 29);
    EXPECT_EQ(parse_byte_size("64 KB"), 64ull << 10);
    EXPECT_EQ(parse_byte_size("2T"), 2ull << 40);
    for (const char* bad : {"", "G", "-1", "12X", "1.5Q", "1GG", " 5", "inf"})
        EXPECT_NE(error_message([&] { parse_byte_size(bad); }).find("memory size"), std::string::npos) << bad;
    EXPECT_GT(default_memory_budget(), 0u);
}

// A budget far under what the plant needs stops the render before anything is
// built, naming the estimate; the calibration pre-pass (the unpruned geometry)
// is named as such, with the flags that skip it.
TEST(Render, MemoryBudgetTooSmallIsAnError) {
    temp_dir dir("render-budget");
    std::string plant = plant_file(dir, 20000);
    render_scene s = facing_scene(plant, 64, 64, 2);
    s.cam.position = {0, -6, 1};
    s.cam.look_at = {0, 0, 1};
    s.settings.memory_budget = 1 << 20;
    s.settings.progress = false;
    std::string calibrated = error_message([&] { render(s); });
    EXPECT_NE(calibrated.find("memory budget"), std::string::npos) << calibrated;
    EXPECT_NE(calibrated.find("pre-pass"), std::string::npos) << calibrated;
    EXPECT_NE(calibrated.find("--area on --contrast albedo"), std::string::npos) << calibrated;
    EXPECT_NE(calibrated.find("(1 object, 0.04 million triangles kept)"), std::string::npos) << calibrated;
    s.objects[0].contrast = contrast_mode::albedo;
    s.objects[0].visible_area = false;
    std::string image_pass = error_message([&] { render(s); });
    EXPECT_EQ(image_pass.rfind("scene needs an estimated ", 0), 0u) << image_pass;
    EXPECT_NE(image_pass.find("over the memory budget of 1.0 MiB"), std::string::npos) << image_pass;
    EXPECT_NE(image_pass.find("(1 object, "), std::string::npos) << image_pass;
    s.settings.memory_budget = 1ull << 30;
    render_result r = render(s);
    EXPECT_GT(r.stats.estimated_bytes, 0u);
    EXPECT_EQ(r.stats.memory_budget, 1ull << 30);
    EXPECT_EQ(r.stats.estimated_prepass_bytes, 0u);  // no calibration: no pre-pass

    // The command line: exit 1, one line; the JSON key likewise.
    auto one_line = [&](const std::string& args, const std::string& needle) {
        run_result c = run_sprune("render " + args + " -o " + dir / "x.png", dir);
        EXPECT_EQ(c.code, 1) << args << ": " << c.err;
        EXPECT_EQ(c.err.rfind("sprune: error: ", 0), 0u) << c.err;
        EXPECT_NE(c.err.find(needle), std::string::npos) << c.err;
        EXPECT_EQ(std::count(c.err.begin(), c.err.end(), '\n'), 1) << c.err;
    };
    one_line(plant + " --distance 6 --height 64 --memory-budget 1M", "pre-pass (calibrated objects unpruned) needs an estimated");
    one_line(plant + " --distance 6 --height 64 --area on --contrast albedo --memory-budget 1M",
             "over the memory budget of 1.0 MiB");
    one_line(plant + " --distance 6 --height 64 --memory-budget lots", "memory size");
    std::ofstream(dir / "scene.json") << "{\"image\": {\"width\": 32, \"height\": 32, \"memory_budget\": \"1M\"},"
                                         " \"objects\": [{\"file\": \"plant.sprune\", \"contrast\": \"albedo\","
                                         " \"visible_area\": false}]}\n";
    one_line(dir / "scene.json", "scene needs an estimated");
}

// The estimate against the memory monitor and the measured copies, on the
// plant loaded whole and pruned, default and compact builds (no calibration:
// one pass, so the peaks are that pass's). The Embree constants are the
// largest per-quad peaks measured (render.cpp) with a 12 to 14% margin, and
// the vertex copy and the file's pages are counted exactly for equal
// elements, so the estimate must not fall below what was measured; above it,
// the plant's 20k-quad build measured 130 (default) and 91 (compact) bytes a
// quad against 150 and 104, so 1.5 times bounds the error with room for
// Embree's allocator blocks (the compact peak ranged 36 to 91 over sizes).
TEST(Render, MemoryEstimateMatchesMeasured) {
    temp_dir dir("render-estimate");
    std::string plant = plant_file(dir, 20000);
    for (double u : {1.0, 0.1}) {
        for (compact_mode compact : {compact_mode::off, compact_mode::on}) {
            render_scene s = facing_scene(plant, 48, 48, 2);
            s.cam.position = {0, -6, 1};
            s.cam.look_at = {0, 0, 1};
            s.settings.compact = compact;
            s.settings.progress = false;
            s.objects[0].contrast = contrast_mode::albedo;
            s.objects[0].visible_area = false;
            s.objects[0].view.u = u;
            memory_estimate e = estimate_render_memory(s, false);
            render_result r = render(s);
            const render_stats& st = r.stats;
            std::string where = "u " + std::to_string(u) + " compact " + to_string(compact);
            EXPECT_EQ(st.estimated_bytes, e.total()) << where;
            EXPECT_EQ(e.compact, st.compact) << where;
            EXPECT_EQ(e.triangles, st.triangles) << where;  // all quads
            EXPECT_EQ(e.vertex_bytes, st.vertex_bytes) << where;
            EXPECT_EQ(e.mapped_bytes, st.mapped_bytes) << where;
            double geometry = double(e.embree_bytes + e.vertex_bytes) / double(st.embree_bytes + st.vertex_bytes);
            EXPECT_GE(geometry, 1.0) << where;
            EXPECT_LE(geometry, 1.5) << where;
            double measured = double(st.embree_bytes + st.vertex_bytes + st.mapped_bytes) + 16.0 * 48 * 48;
            EXPECT_GE(double(st.estimated_bytes) / measured, 1.0) << where;
            EXPECT_LE(double(st.estimated_bytes) / measured, 1.5) << where;
        }
    }
    // Unpruned: every object whole, whatever the scene asks.
    render_scene s = facing_scene(plant, 48, 48, 2);
    s.objects[0].view.u = 0.1;
    memory_estimate whole = estimate_render_memory(s, true), pruned = estimate_render_memory(s, false);
    EXPECT_EQ(whole.triangles, 40000u);
    EXPECT_EQ(pruned.triangles, whole.triangles);  // calibrated: the pre-pass loads it whole
    s.objects[0].contrast = contrast_mode::albedo;
    s.objects[0].visible_area = false;
    EXPECT_LT(estimate_render_memory(s, false).triangles, 40000u);
}

// The bar: drawn after its delay, with a percentage and the time left, ended
// by a last line; nothing before the delay, nothing on nullptr.
TEST(Render, ProgressBarDrawsOnlyWhenAsked) {
    temp_dir dir("render-progress");
    {
        FILE* out = std::fopen((dir / "bar.txt").c_str(), "w");
        ASSERT_NE(out, nullptr);
        {
            progress_bar bar(out, "rendering", 100, 0, 0);
            std::vector<std::thread> threads;
            for (int t = 0; t < 4; ++t)
                threads.emplace_back([&] {
                    for (int i = 0; i < 25; ++i) bar.add(1);
                });
            for (auto& t : threads) t.join();
            bar.finish();
            EXPECT_TRUE(bar.drawn());
        }
        std::fclose(out);
        std::string text = slurp(dir / "bar.txt");
        EXPECT_NE(text.find("rendering ["), std::string::npos) << text;
        EXPECT_NE(text.find(" left"), std::string::npos) << text;  // an update before the end
        EXPECT_NE(text.find("100%"), std::string::npos) << text;
        EXPECT_NE(text.find("done"), std::string::npos) << text;
        EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << text;
        EXPECT_EQ(text.back(), '\n');
    }
    {
        FILE* out = std::fopen((dir / "quiet.txt").c_str(), "w");
        ASSERT_NE(out, nullptr);
        {
            progress_bar bar(out, "rendering", 10, 60);  // a minute's delay: short work stays quiet
            for (int i = 0; i < 10; ++i) bar.add(1);
            bar.set_fraction(0.5);
        }
        std::fclose(out);
        EXPECT_EQ(slurp(dir / "quiet.txt"), "");
    }
    progress_bar none(nullptr, "x", 1, 0, 0);
    none.add(1);
    none.finish();
    EXPECT_FALSE(none.drawn());
    EXPECT_EQ(progress_stream(false), nullptr);
    if (!isatty(2)) {
        EXPECT_EQ(progress_stream(true), nullptr);
    }
}

// Standard error that is not a terminal gets no bar, even from a render long
// enough to draw one (over a second on 2 cores): on success it stays empty.
TEST(Render, NoProgressWithoutTerminal) {
    temp_dir dir("render-quiet");
    std::string plant = plant_file(dir, 20000);
    run_result r = run_sprune("render " + plant + " --distance 6 --height 600 --spp 8 --threads 2 --stats " +
                                  dir / "stats.json -o " + dir / "out.png",
                              dir);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.err, "");
    auto j = nlohmann::json::parse(slurp(dir / "stats.json"));
    EXPECT_GT(j["estimated_bytes"].get<uint64_t>(), 0u);
    EXPECT_GT(j["memory_budget"].get<uint64_t>(), j["estimated_bytes"].get<uint64_t>());
}
