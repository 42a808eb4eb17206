// Depth of field and motion blur: a small square defocused to its circle of
// confusion and smeared along the camera's path (the second moments of its
// coverage in closed form), the film window grown by the blur (the same image
// traced everywhere), the scene keys and their errors, and blur-driven
// pruning's footprint and u.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "sprune/pipeline.h"
#include "sprune/plant.h"
#include "sprune/file.h"
#include "sprune/render/calibrate.h"
#include "sprune/render/metrics.h"
#include "sprune/render/render.h"
#include "sprune/render/sequence.h"
#include "sprune/scene_json.h"
#include "test_util.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

// One grey quad: one element.
void write_quad(const std::string& path, std::array<vec3f, 4> corners) {
    mesh m;
    for (vec3f c : corners) {
        m.face_indices.push_back(uint32_t(m.positions.size()));
        m.positions.push_back(c);
        m.colors.push_back({0.5f, 0.5f, 0.5f});
    }
    m.face_sizes.push_back(4);
    write_sprune(path, prepare_elements(m, {}), {});
}

// A square of side `side` in the plane y = 0, centred on the origin.
void write_square(const std::string& path, float side) {
    const float h = side / 2;
    write_quad(path, {vec3f{-h, 0, -h}, vec3f{h, 0, -h}, vec3f{h, 0, h}, vec3f{-h, 0, h}});
}

// The camera 5 units in front of the square, looking at it (+y), unpruned.
render_scene square_scene(const std::string& file, int size, int spp) {
    render_scene s = view_of(file, {0, -5, 0}, {0, 0, 0}, size, spp);
    s.objects[0].prune = false;
    return s;
}

// A pixel's size in the film's tangent units.
double pixel_tangent(const render_scene& s) { return 2 * std::tan(s.cam.fov_deg * M_PI / 360) / s.cam.height; }

// The coverage's mass, centroid and variance along x and y (pixel centres).
struct moments {
    double mass = 0, cx = 0, cy = 0, vx = 0, vy = 0, reach = 0;  // reach: the farthest covered pixel centre
};
moments coverage_moments(const image& img) {
    moments m;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            const double a = img.pixel(x, y)[3];
            m.mass += a, m.cx += a * (x + 0.5), m.cy += a * (y + 0.5);
        }
    m.cx /= m.mass, m.cy /= m.mass;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            const double a = img.pixel(x, y)[3], dx = x + 0.5 - m.cx, dy = y + 0.5 - m.cy;
            m.vx += a * dx * dx, m.vy += a * dy * dy;
            if (a > 0) m.reach = std::max(m.reach, std::hypot(dx, dy));
        }
    m.vx /= m.mass, m.vy /= m.mass;
    return m;
}

// The sliding tests' sequence: a square 3 pixels across 5 units in front of
// the camera, 64 x 64 at 16 x 16 samples, the shutter [0, 1] of frame 1;
// returns how far `pixels` on the film is in world units at its depth.
constexpr double sliding_side_px = 3;
float sliding_square(const temp_dir& dir, render_sequence& seq, double pixels) {
    const std::string file = dir / "square.sprune";
    seq.scene = square_scene(file, 64, 16);
    write_square(file, float(sliding_side_px * pixel_tangent(seq.scene) * 5));
    seq.shutter_open = 0, seq.shutter_close = 1;
    return float(pixels * pixel_tangent(seq.scene) * 5);
}

}  // namespace

// A square 3 pixels across at depth 5 with the focus at 2.5: each of its
// points spreads over a disc of diameter c = 2 R |1/5 - 1/2.5| / pixel. Its
// coverage is then the disc convolved with the square, binned into pixels:
// per axis a variance of c^2/16 (a uniform disc of radius r: r^2/4) plus
// side^2/12 (the square) plus 1/12 (the pixel's box), its mass the square's
// area (blur moves coverage, never adds it), and nothing beyond c/2 plus
// the square's half-diagonal plus a pixel. 16 x 16 stratified samples a
// pixel over about 450 covered pixels put the variances within 3%.
TEST(Blur, DefocusedSquareSpreadsOverItsCircleOfConfusion) {
    temp_dir dir("blur-dof");
    const std::string file = dir / "square.sprune";
    render_scene s = square_scene(file, 64, 16);
    const double side_px = 3, side = side_px * pixel_tangent(s) * 5;
    write_square(file, float(side));
    const moments sharp = coverage_moments(render(s).img);
    EXPECT_NEAR(sharp.mass, side_px * side_px, 0.05 * side_px * side_px);
    EXPECT_NEAR(sharp.vx, side_px * side_px / 12 + 1.0 / 12, 0.1);

    const double coc = 24;  // pixels
    s.cam.focus_distance = 2.5;
    s.cam.lens_radius = coc * pixel_tangent(s) / (2 * std::fabs(1 / 5.0 - 1 / 2.5));
    EXPECT_NEAR(lens_coc_pixels(s.cam, 5), coc, 1e-9);
    const image blurred = render(s).img;
    const moments m = coverage_moments(blurred);
    const double expected = coc * coc / 16 + side_px * side_px / 12 + 1.0 / 12;
    EXPECT_NEAR(m.mass, side_px * side_px, 0.03 * side_px * side_px);
    EXPECT_NEAR(m.vx, expected, 0.03 * expected);
    EXPECT_NEAR(m.vy, expected, 0.03 * expected);
    EXPECT_NEAR(m.cx, 32, 0.2);
    EXPECT_NEAR(m.cy, 32, 0.2);
    EXPECT_LE(m.reach, coc / 2 + side_px * M_SQRT1_2 + 1);
    EXPECT_GE(m.reach, coc / 2 - 1);

    // The window of pixels worth tracing grew by the blur: tracing every
    // pixel gives the same image, bit for bit.
    s.settings.trace_every_pixel = true;
    EXPECT_EQ(render(s).img.rgba, blurred.rgba);

    // In focus, the lens changes nothing but noise: the square is sharp.
    s.cam.focus_distance = 5;
    s.settings.trace_every_pixel = false;
    const moments focused = coverage_moments(render(s).img);
    EXPECT_NEAR(focused.vx, sharp.vx, 0.05);
    EXPECT_LE(focused.reach, side_px * M_SQRT1_2 + 1);
}

// The camera slides along x by M pixels' worth over the shutter (keys at
// frames 1 and 2, shutter [0, 1] of frame 1): the square is smeared into a
// segment of length M, a variance of M^2/12 + side^2/12 + 1/12 along x and
// of side^2/12 + 1/12 across it; its shadows are the scene's at each ray's
// time (a still scene: the lit colour throughout).
TEST(Blur, CameraMotionSmearsAlongItsPathOverTheShutter) {
    temp_dir dir("blur-motion");
    render_sequence seq;
    const double side_px = sliding_side_px, motion = 24;
    const float slide = sliding_square(dir, seq, motion);
    seq.keys = {{1, {0, -5, 0}, {0, 0, 0}, 40}, {2, {slide, -5, 0}, {slide, 0, 0}, 40}};
    render_scene frame = sequence_frame(seq, 1);
    ASSERT_TRUE(frame.motion.any());
    render_result r = render(frame);
    const moments m = coverage_moments(r.img);
    const double along = motion * motion / 12 + side_px * side_px / 12 + 1.0 / 12;
    const double across = side_px * side_px / 12 + 1.0 / 12;
    EXPECT_NEAR(m.mass, side_px * side_px, 0.03 * side_px * side_px);
    EXPECT_NEAR(m.vx, along, 0.03 * along);
    EXPECT_NEAR(m.vy, across, 0.1);
    EXPECT_NEAR(m.cx, 32 - motion / 2, 0.2);  // the camera moves right, the square left
    ASSERT_EQ(r.stats.objects.size(), 1u);
    EXPECT_NEAR(r.stats.objects[0].motion_px, motion, 0.01 * motion);
    EXPECT_EQ(r.stats.objects[0].coc_px, 0);

    frame.settings.trace_every_pixel = true;
    EXPECT_EQ(render(frame).img.rgba, r.img.rgba);

    // A shutter that is closed, or a frame past the last key, does not blur.
    seq.shutter_close = 0;
    EXPECT_FALSE(sequence_frame(seq, 1).motion.any());
    seq.shutter_close = 0.5;
    render_scene still = sequence_frame(seq, 3);
    const moments s3 = coverage_moments(render(still).img);
    EXPECT_NEAR(s3.vx, across, 0.1);
}

// The lens and shutter keys, read, written back and refused.
TEST(Blur, SceneKeysReadAndRefuse) {
    temp_dir dir("blur-json");
    const std::string file = dir / "square.sprune";
    write_square(file, 0.1f);
    const std::string scene = dir / "scene.json";
    write_file(scene, R"({"camera": {"position": [0, -5, 0], "look_at": [0, 0, 0], "f_number": 2,
                                    "focal_length": 0.05, "focus_distance": 3},
                          "objects": [{"file": "square.sprune"}]})");
    render_scene s = read_scene_json(scene);
    EXPECT_DOUBLE_EQ(s.cam.lens_radius, 0.05 / 4);
    EXPECT_DOUBLE_EQ(s.cam.focus_distance, 3);
    const std::string again = dir / "again.json";
    write_scene_json(again, s);
    render_scene back = read_scene_json(again);
    EXPECT_EQ(back.cam.lens_radius, s.cam.lens_radius);
    EXPECT_EQ(back.cam.focus_distance, 3);

    write_file(scene, R"({"camera": {"keyframes": [{"frame": 1, "position": [0, -5, 0], "look_at": [0, 0, 0]},
                                                   {"frame": 3, "position": [1, -5, 0], "look_at": [1, 0, 0]}],
                                     "lens_radius": 0.1},
                          "shutter": [-0.25, 0.25], "objects": [{"file": "square.sprune"}]})");
    render_sequence seq = read_sequence_json(scene);
    EXPECT_EQ(seq.shutter_open, -0.25);
    EXPECT_EQ(seq.shutter_close, 0.25);
    EXPECT_EQ(seq.scene.cam.lens_radius, 0.1);
    const shutter_motion motion = shutter_of(seq, 2);
    ASSERT_EQ(motion.camera.size(), 2u);
    EXPECT_NEAR(motion.camera[0].position.x, 0.375, 1e-6);
    EXPECT_NEAR(motion.camera[1].position.x, 0.625, 1e-6);
    // Frame 1's shutter opens before the first key (the camera holds there
    // until it) and closes on the path: the key is a corner at t = 0.5.
    const shutter_motion first = shutter_of(seq, 1);
    ASSERT_EQ(first.camera.size(), 3u);
    EXPECT_NEAR(first.camera[0].position.x, 0, 1e-6);
    EXPECT_NEAR(first.camera[1].frame, 0.5, 1e-12);
    EXPECT_NEAR(first.camera[1].position.x, 0, 1e-6);
    EXPECT_NEAR(first.camera[2].position.x, 0.125, 1e-6);

    auto refused = [&](const std::string& text, const std::string& needle) {
        write_file(scene, text);
        const std::string message = error_message([&] { read_sequence_json(scene); });
        EXPECT_NE(message.find(needle), std::string::npos) << message;
        EXPECT_NE(message.find("scene.json"), std::string::npos) << message;
    };
    refused(R"({"camera": {"lens_radius": 0.1, "f_number": 2, "focal_length": 0.05}, "objects": [{"file": "square.sprune"}]})",
            "not both");
    refused(R"({"camera": {"f_number": 2}, "objects": [{"file": "square.sprune"}]})", "camera.f_number");
    refused(R"({"camera": {"f_number": 0, "focal_length": 1}, "objects": [{"file": "square.sprune"}]})",
            "camera.f_number");
    refused(R"({"camera": {"lens_radius": -1}, "objects": [{"file": "square.sprune"}]})", "lens radius");
    refused(R"({"camera": {"focus_distance": 0}, "objects": [{"file": "square.sprune"}]})", "camera.focus_distance");
    refused(R"({"shutter": [0.5, 0], "objects": [{"file": "square.sprune"}]})", "shutter");
    refused(R"({"shutter": [0, 2], "objects": [{"file": "square.sprune"}]})", "shutter");
    refused(R"({"shutter": 1, "objects": [{"file": "square.sprune"}]})", "shutter");
}

// The effective footprint: 1 without blur, about 0.87 c for a disc of
// diameter c, about sqrt(m) for a motion of m pixels.
TEST(Blur, FootprintFormula) {
    EXPECT_EQ(blur_footprint(0, 0), 1);
    EXPECT_NEAR(blur_footprint(16, 0), std::sqrt(1 + 0.75 * 256), 1e-12);
    EXPECT_NEAR(blur_footprint(0, 100), std::pow(1 + 1e4, 0.25), 1e-12);
    EXPECT_GT(blur_footprint(8, 8), blur_footprint(8, 0));
    EXPECT_GT(blur_footprint(8, 8), blur_footprint(0, 8));
    // The contrast a blurred pixel corrects: all of it at w = 1, a 1 / w^2
    // share of the extra variance beyond.
    EXPECT_EQ(blurred_contrast_alpha(0.6, 1), 0.6);
    EXPECT_NEAR(blurred_contrast_alpha(0.6, 2), std::sqrt(1 - 0.64 / 4), 1e-12);
    EXPECT_GT(blurred_contrast_alpha(0.6, 8), blurred_contrast_alpha(0.6, 2));
    EXPECT_EQ(blurred_contrast_alpha(1, 5), 1);
}

// A plant out of focus: blur-driven pruning takes z at z_screen w with w the
// footprint of its circle of confusion (stats), so it keeps fewer elements
// than screen size alone, whose u is u_screen; off, u is screen size's and k
// is still at the effective footprint.
TEST(Blur, DefocusDrivesZAndOffPrunesByScreenSize) {
    temp_dir dir("blur-plant");
    const std::string file = dir / "plant.sprune";
    write_sprune(file, prepare_elements(generate_plant({.leaves = 2000, .seed = 1}), {}), {});
    render_scene s = view_of(file, {0, -12, 1}, {0, 0, 1}, 64, 2);
    s.cam.lens_radius = 0.3;
    s.cam.focus_distance = 4;
    s.objects[0].contrast = contrast_mode::albedo;
    s.objects[0].visible_area = false;
    const object_render_stats blur = render(s).stats.objects.at(0);
    EXPECT_GT(blur.coc_px, 8);
    EXPECT_NEAR(blur.footprint_px, blur_footprint(blur.coc_px, 0), 1e-9);
    EXPECT_NEAR(blur.z, blur.z_screen * blur.footprint_px, 1e-9 * blur.z);
    EXPECT_NEAR(blur.u, unpruned_fraction(blur.z, 3), 1e-12);
    EXPECT_NEAR(blur.u_defocus, blur.u, 1e-12);
    EXPECT_EQ(blur.u_motion, blur.u_screen);
    EXPECT_LT(blur.u, blur.u_screen);
    s.settings.blur_prune = false;
    const object_render_stats screen = render(s).stats.objects.at(0);
    EXPECT_NEAR(screen.u, screen.u_screen, 1e-12);
    EXPECT_EQ(screen.u_screen, blur.u_screen);
    EXPECT_GT(screen.elements_loaded, blur.elements_loaded);
    EXPECT_NEAR(screen.z, blur.z, 1e-9 * blur.z);  // k and alpha at the effective footprint either way
    EXPECT_NEAR(screen.k, blur.k, 1e-9 * blur.k);
}

// An object with transform keys slides along x by M pixels' worth over the
// shutter (a motion-blur instance, flattened into a scene of its own or an
// instance of a prototype): smeared like the camera's motion, the other way.
TEST(Blur, ObjectKeyframesMoveItOverTheShutter) {
    temp_dir dir("blur-object");
    render_sequence seq;
    const double side_px = sliding_side_px, motion = 20;
    const float slide = sliding_square(dir, seq, motion);
    render_object& o = seq.scene.objects[0];
    o.keys = {{1, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0}}, {2, {1, 0, 0, slide, 0, 1, 0, 0, 0, 0, 1, 0}}};
    for (instancing_mode mode : {instancing_mode::off, instancing_mode::on}) {
        render_scene frame = sequence_frame(seq, 1);
        frame.settings.instancing = mode;
        ASSERT_EQ(frame.objects[0].motion.size(), 2u);
        render_result r = render(frame);
        const moments m = coverage_moments(r.img);
        const double along = motion * motion / 12 + side_px * side_px / 12 + 1.0 / 12;
        EXPECT_NEAR(m.mass, side_px * side_px, 0.03 * side_px * side_px);
        EXPECT_NEAR(m.vx, along, 0.03 * along);
        EXPECT_NEAR(m.vy, side_px * side_px / 12 + 1.0 / 12, 0.1);
        EXPECT_NEAR(m.cx, 32 + motion / 2, 0.2);
        EXPECT_NEAR(r.stats.objects.at(0).motion_px, motion, 0.01 * motion);
        frame.settings.trace_every_pixel = true;
        EXPECT_EQ(render(frame).img.rgba, r.img.rgba);
    }
}

// Shadows at the ray's time: a floor lit from straight above, under an
// occluder (out of the camera's view) that slides off it over the shutter. A
// floor point at x is shadowed while the occluder, [-1, 1] + 2t, covers it:
// for t < (x + 1) / 2. The two pixels either side of the frame's centre see
// x from -0.16 to 0.16, symmetric about 0, and the fraction is linear in x:
// together they are shadowed half the shutter, albedo (sky + sun / 2). Their
// 16 x 16 samples take 256 strata of the shutter each, and the film's jitter
// moves x by up to a sixteenth of a pixel: the fraction within 1%.
TEST(Blur, ShadowsAreCastAtTheRaysTime) {
    temp_dir dir("blur-shadow");
    const std::string floor_file = dir / "floor.sprune", occluder_file = dir / "occluder.sprune";
    for (const std::string& file : {floor_file, occluder_file}) {
        const float h = file == floor_file ? 4.0f : 1.0f;
        write_quad(file, {vec3f{-h, -h, 0}, vec3f{h, -h, 0}, vec3f{h, h, 0}, vec3f{-h, h, 0}});
    }
    render_sequence seq;
    render_scene& s = seq.scene;
    s.cam.position = {0, -3, 2};
    s.cam.look_at = {0, 0, 0};
    s.cam.width = s.cam.height = 16;
    s.settings.spp = 16;
    s.settings.threads = 2;
    s.settings.progress = false;
    s.sun.direction = {0, 0, 1};
    s.sun.color = {1, 1, 1};
    s.sky = {0.2f, 0.2f, 0.2f};
    render_object floor;
    floor.file = floor_file;
    floor.prune = false;
    render_object occluder = floor;
    occluder.file = occluder_file;
    occluder.keys = {{1, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 3}}, {2, {1, 0, 0, 2, 0, 1, 0, 0, 0, 0, 1, 3}}};
    s.objects = {floor, occluder};
    seq.shutter_open = 0, seq.shutter_close = 1;
    const image img = render(sequence_frame(seq, 1)).img;
    EXPECT_NEAR((img.pixel(7, 8)[0] + img.pixel(8, 8)[0]) / 2, 0.5 * (0.2 + 0.5), 0.5 * 0.01);
    EXPECT_LT(img.pixel(8, 8)[0], img.pixel(7, 8)[0]);  // x > 0: shadowed longer
    // At the shutter's opening alone (a closed shutter), it is all shadow.
    seq.shutter_close = 0;
    EXPECT_NEAR(render(sequence_frame(seq, 1)).img.pixel(8, 8)[0], 0.5 * 0.2, 1e-4);
}

namespace {

// The plant seen from -y like `render --distance`.
render_scene plant_view(const std::string& file, int height, int spp, double distance) {
    const vec3f centre = sprune_reader(file).info().bounds.center();
    return view_of(file, centre - vec3f{0, float(distance), 0}, centre, height, spp);
}

}  // namespace

// Blur-driven pruning against the unpruned render with the same blur and
// samples (docs/results.md has the 20,000-leaf plant at 96 and 128 pixels,
// 4 x 4 and 8 x 8 samples, with the default table). Out of focus by 22 px
// (96 x 96, 4 x 4 samples): at most a quarter of the elements screen size
// keeps, mean error <= 0.02, detail contrast in [0.85, 1.15]. Sliding 32 px
// over the shutter the detail goal holds; a motion grows the elements a
// pixel averages by m, not m^2, so it keeps 0.56 of them, not a quarter, and
// its mean error, 0.0165 with the default table (results.md), is 0.025 with
// this table's 6 directions: the test holds it to 0.03, the table's, not the goal.
TEST(Blur, BlurDrivenPruningAgainstTheUnprunedBlurredRender) {
    temp_dir dir("blur-goals");
    const std::string plant = coarse_calibrated_plant(dir.path.string(), 20000);
    auto against_unpruned = [](render_scene s, const render_sequence* seq, double max_error) {
        auto frame = [&](const render_scene& scene) {
            if (!seq) return scene;
            render_sequence moving = *seq;
            moving.scene = scene;
            return sequence_frame(moving, 1);
        };
        render_scene ref = s;
        ref.objects[0].prune = false;
        const image reference = render(frame(ref)).img;
        render_result blur = render(frame(s));
        s.settings.blur_prune = false;
        render_result screen = render(frame(s));
        const image_metrics m = compare_images(reference, blur.img);
        std::printf("mean_rel_error %.4f, detail_contrast_ratio %.4f, alpha %.4f, kept %llu of %llu (screen size %llu)\n",
                    m.mean_rel_error, m.detail_contrast_ratio, blur.stats.objects.at(0).alpha,
                    (unsigned long long)blur.stats.objects.at(0).elements_loaded,
                    (unsigned long long)blur.stats.objects.at(0).elements_total,
                    (unsigned long long)screen.stats.objects.at(0).elements_loaded);
        EXPECT_LE(m.mean_rel_error, max_error);
        EXPECT_GE(m.detail_contrast_ratio, 0.85);
        EXPECT_LE(m.detail_contrast_ratio, 1.15);
        return double(blur.stats.objects.at(0).elements_loaded) / double(screen.stats.objects.at(0).elements_loaded);
    };
    render_scene defocused = plant_view(plant, 96, 4, 6);
    defocused.cam.lens_radius = 0.6;
    defocused.cam.focus_distance = 3;
    {
        SCOPED_TRACE("out of focus");
        EXPECT_LE(against_unpruned(defocused, nullptr, 0.02), 0.25);
    }

    render_scene sliding = plant_view(plant, 96, 4, 3);
    render_sequence seq;
    const float slide = float(32 * 2 * std::tan(M_PI / 9) / 96 * 3);
    const vec3f p = sliding.cam.position, c = sliding.cam.look_at, dx{slide, 0, 0};
    seq.keys = {{0, p - dx, c - dx, 40}, {2, p + dx, c + dx, 40}};
    seq.shutter_open = -0.5, seq.shutter_close = 0.5;
    SCOPED_TRACE("sliding");
    EXPECT_LE(against_unpruned(sliding, &seq, 0.03), 0.6);
}
