// Strands drawn by Embree's curves: coverage against the strands' area,
// pruned coverage against unpruned, Kajiya-Kay's value where it is known in
// closed form, shadows; the fur generator; and a fur ball's calibration table.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <memory>
#include <set>
#include <string>

#include "sprune/file.h"
#include "sprune/fur.h"
#include "sprune/pipeline.h"
#include "sprune/plant.h"
#include "sprune/render/metrics.h"
#include "sprune/render/render.h"
#include "sprune/strands.h"
#include "test_util.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

// Straight strands along x in the plane y = 0, rows `spacing` apart in z
// and columns 1.5 lengths apart in x, centred on the origin; colour grey 0.5.
strand_input rows_of_strands(int rows, int columns, float length, float width, float spacing) {
    strand_input in;
    for (int r = 0; r < rows; ++r)
        for (int c = 0; c < columns; ++c) {
            const float x0 = 1.5f * length * (float(c) - 0.5f * float(columns));
            const float z = -0.5f * float(rows - 1) * spacing + float(r) * spacing;
            for (float x : {x0, x0 + length}) {
                in.positions.push_back({x, 0, z});
                in.colors.push_back({0.5f, 0.5f, 0.5f});
                in.widths.push_back(width);
            }
            in.sizes.push_back(2);
        }
    return in;
}

// A camera on -y looking at the origin through a narrow field of view (the
// ribbons, which face the camera, then face the film to within cos 5 deg).
render_scene looking_at(const std::string& file, int pixels, double frame_height) {
    render_scene scene;
    scene.cam.fov_deg = 10;
    const double distance = 0.5 * frame_height / std::tan(5 * 3.14159265358979 / 180);
    scene.cam.position = {0, -float(distance), 0};
    scene.cam.look_at = {0, 0, 0};
    scene.cam.up = {0, 0, 1};
    scene.cam.width = scene.cam.height = pixels;
    scene.settings.spp = 4;
    scene.settings.progress = false;
    render_object obj;
    obj.file = file;
    obj.prune = false;
    scene.objects.push_back(obj);
    return scene;
}

// 20 rows of 10 strands 0.12 long and 0.01 wide, 0.1 apart, in pruning
// order, written to the test's folder: its path.
std::string grid_file() {
    const std::string path = test_dir() + "/grid.sprune";
    write_sprune(path, prepare_strands(rows_of_strands(20, 10, 0.12f, 0.01f, 0.1f), prepare_params{}), {});
    return path;
}

// The mean alpha over the frame.
double coverage(const image& img) { return total_alpha(img) / (double(img.width) * img.height); }

}  // namespace

TEST(StrandRender, CoverageIsTheStrandsArea) {
    const std::string path = test_dir() + "/rows.sprune";
    // 10 x 4 strands of 0.3 x 0.02 in a frame 2 high (and wide): 0.24 of 4.
    write_sprune(path, make_strands(rows_of_strands(10, 4, 0.3f, 0.02f, 0.15f), "hair"), {});
    const render_result r = render(looking_at(path, 64, 2.0));
    // The ribbons' edges are sampled 4 x 4 a pixel over ~6,000 pixels of
    // edge: the coverage is known to well under 1%; the ribbons face the
    // ray, 5 deg at most off the film's normal (cos 5 = 0.996).
    EXPECT_NEAR(coverage(r.img), 40 * 0.3 * 0.02 / 4.0, 0.01 * 0.06);
    EXPECT_EQ(r.stats.segments, 40u);
    EXPECT_GT(r.stats.embree_bytes, 0u);
}

TEST(StrandRender, PrunedStrandsCoverWhatAllDid) {
    // Strands far enough apart that four times their width does not overlap:
    // a quarter of them, each four times as wide, cover the same pixels' worth.
    const std::string path = grid_file();
    render_scene scene = looking_at(path, 96, 2.2);
    const double unpruned = coverage(render(scene).img);
    scene.objects[0].prune = true;
    scene.objects[0].view.u = 0.25;
    scene.objects[0].params.transition = 0;  // 50 strands at 4x width
    scene.objects[0].visible_area = false;
    const render_result pruned = render(scene);
    EXPECT_EQ(pruned.stats.elements_loaded, 50u);
    // Which 50 is the order's draw; the strands are alike, so only edge
    // sampling separates the two: well under 2%.
    EXPECT_NEAR(coverage(pruned.img) / unpruned, 1.0, 0.02);
    EXPECT_NEAR(pruned.stats.objects[0].u, 0.25, 1e-12);
}

// The opacity fade: the strands of the transition region drawn at the full
// width s_max, each kept by a sample with its opacity s(x) / s_max: the same
// coverage in expectation as the area fade's narrower strands, and as all
// the strands unpruned (far enough apart not to overlap when widened).
TEST(StrandRender, OpacityFadeCoversWhatTheAreaFadeDoes) {
    const std::string path = grid_file();
    render_scene scene = looking_at(path, 96, 2.2);
    scene.settings.spp = 8;
    const double unpruned = coverage(render(scene).img);
    scene.objects[0].prune = true;
    scene.objects[0].view.u = 0.25;  // t = 0.1: ranks 0.15 to 0.35 fade
    scene.objects[0].visible_area = false;
    const render_result area = render(scene);
    scene.objects[0].fade = fade_mode::opacity;
    const render_result opacity = render(scene);
    EXPECT_EQ(opacity.stats.elements_loaded, 70u);
    EXPECT_EQ(area.stats.elements_loaded, 70u);
    EXPECT_NEAR(coverage(area.img) / unpruned, 1.0, 0.02);
    // 40 fading strands of 1 to 2 x 36 pixels' worth each, drawn per
    // sample: their coverage's noise is about 1% of the total.
    EXPECT_NEAR(coverage(opacity.img) / unpruned, 1.0, 0.03);
    // Drawn apart from the area fade's: the fading strands are wider and
    // partly transparent (pixels the area fade leaves empty are covered).
    int wider = 0;
    for (int y = 0; y < 96; ++y)
        for (int x = 0; x < 96; ++x) wider += area.img.pixel(x, y)[3] == 0 && opacity.img.pixel(x, y)[3] > 0;
    EXPECT_GT(wider, 50);
}

TEST(StrandRender, KajiyaKayAndShadow) {
    // A wide strand along x facing the camera on -y, the sun overhead (+z):
    // T . L = 0 and T . E = x / |camera - (x, 0, 0)|, so the pixel is
    // albedo (sky + sun) + sun ks (1 - (T . E)^2)^(p / 2).
    // A second strand 0.5 above it, between it and the sun, must leave the
    // part below it in shadow: albedo sky alone.
    const std::string path = test_dir() + "/lit.sprune";
    strand_input in;
    for (float z : {0.0f, 0.5f})
        for (float x : {-0.8f, 0.8f}) {
            in.positions.push_back({x, 0, z});
            in.colors.push_back({0.5f, 0.5f, 0.5f});
            in.widths.push_back(0.3f);
        }
    in.positions[2].x = 0.0f;  // the upper strand covers only x in [0, 0.8]
    in.sizes = {2, 2};
    write_sprune(path, make_strands(in, "hair"), {});
    render_scene scene = looking_at(path, 64, 2.0);
    scene.sun.direction = {0, 0, 1};
    scene.sun.color = {1, 1, 1};
    scene.sky = {0.3f, 0.3f, 0.3f};
    const image img = render(scene).img;
    auto at = [&](float x, float z) {  // the pixel showing world (x, 0, z)
        return img.pixel(int((x + 1) / 2 * 64), int((1 - z) / 2 * 64));
    };
    const double distance = -scene.cam.position.y;
    auto lit = [&](double x) {
        const double cos_e = x / std::sqrt(x * x + distance * distance);
        return 0.5 * 1.3 + 0.06 * std::pow(1 - cos_e * cos_e, 20.0);
    };
    // T . E varies across the pixel by its width over the distance (0.003):
    // the highlight by 40 (T . E) 0.003 of itself, under 2e-4.
    EXPECT_NEAR(at(-0.4f, 0)[0], lit(-0.4), 2e-4);
    EXPECT_NEAR(at(-0.4f, 0)[3], 1.0f, 0);
    EXPECT_NEAR(at(0.4f, 0)[0], 0.5f * 0.3f, 1e-5f);  // shadowed: the sky alone
    EXPECT_NEAR(at(0.4f, 0.5f)[0], lit(0.4), 2e-4);  // the occluder itself is lit
}

TEST(StrandRender, RefusedWhereNotDrawnYet) {
    const std::string dir = test_dir(), path = dir + "/one.sprune";
    write_sprune(path, make_strands(rows_of_strands(1, 1, 0.3f, 0.02f, 0.1f), "hair"), {});
    render_scene scene = looking_at(path, 16, 2.0);
    // A scene of strand and polygon objects.
    const std::string leaf = dir + "/leaf.sprune";
    write_sprune(leaf, prepare_elements(generate_plant({.leaves = 50}), {}), {});
    scene.objects.push_back(scene.objects[0]);
    scene.objects[1].file = leaf;
    try {
        render(scene);
        ADD_FAILURE() << "a strand and a polygon object accepted in one scene";
    } catch (const error& e) {
        EXPECT_EQ(std::string(e.what()), leaf + ": a polygon object cannot share a scene with strand objects yet");
    }
    // Varied, or under a non-uniform scale (an instance's curves would stretch).
    scene.objects.pop_back();
    scene.objects[0].variation.jitter = 0.5;
    EXPECT_EQ(error_message([&] { render(scene); }), path + ": strands cannot be drawn varied (bend and jitter) yet");
    scene.objects[0].variation = {};
    scene.objects[0].transform = {1, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1, 0};
    EXPECT_EQ(error_message([&] { render(scene); }), path + ": strands cannot be drawn under a non-uniform scale yet");
    scene.objects[0].transform = {0, -2, 0, 0, 2, 0, 0, 0, 0, 0, 2, 0};  // a turn and a scale of 2: drawn
    EXPECT_NO_THROW(render(scene));
    // What a sequence blends between keys 20 degrees apart (entry by entry:
    // the turning plane shrunk by cos 10 degrees, 1.5%): drawn.
    const float c = std::cos(0.349066f), s = std::sin(0.349066f);
    scene.objects[0].transform = {(1 + c) / 2, -s / 2, 0, 0, s / 2, (1 + c) / 2, 0, 0, 0, 0, 1, 0};
    EXPECT_NO_THROW(render(scene));
}

namespace {

// A row-major 3 x 4 transform: a rotation of angle about y, then a move.
std::array<float, 12> rotate_y_then_move(float angle, vec3f move) {
    const float c = std::cos(angle), s = std::sin(angle);
    return {c, 0, s, move.x, 0, 1, 0, move.y, -s, 0, c, move.z};
}

}  // namespace

// Objects sharing a strand file, drawn as instances of one prototype and
// flattened (each its own placed copy): the same strands, so the same image
// to within the rounding of rays moved into the prototype's frame; a
// rotated instance's tangents turned with it (a strand stood up under an
// overhead sun is lit by the sky alone); a strand shadows the same strand
// of another instance.
TEST(StrandInstancing, InstancesDrawWhatFlattenedCopiesDo) {
    const std::string path = test_dir() + "/wide.sprune";
    strand_input in;
    for (float x : {-0.4f, 0.4f}) {
        in.positions.push_back({x, 0, 0});
        in.colors.push_back({0.5f, 0.5f, 0.5f});
        in.widths.push_back(0.2f);
    }
    in.sizes = {2};
    write_sprune(path, make_strands(in, "hair"), {});
    render_scene scene = looking_at(path, 64, 2.0);
    scene.sun.direction = {0, 0, 1};
    scene.sun.color = {1, 1, 1};
    scene.sky = {0.3f, 0.3f, 0.3f};
    // Left: lying along x at z = 0.5 and, 0.4 below it, another copy in
    // its shadow. Right: stood up along z.
    scene.objects[0].transform = rotate_y_then_move(0, {-0.5f, 0, 0.5f});
    scene.objects.push_back(scene.objects[0]);
    scene.objects[1].transform = rotate_y_then_move(0, {-0.5f, 0, 0.1f});
    scene.objects.push_back(scene.objects[0]);
    scene.objects[2].transform = rotate_y_then_move(float(3.14159265358979 / 2), {0.5f, 0, -0.4f});
    for (int k : {0, 1, 2, 4, 5, 6, 8, 9, 10}) scene.objects[2].transform[size_t(k)] *= 1.5f;  // and 1.5 times as large
    scene.settings.instancing = instancing_mode::on;
    const render_result instanced = render(scene);
    scene.settings.instancing = instancing_mode::off;
    const render_result flattened = render(scene);
    EXPECT_EQ(instanced.stats.prototypes, 1u);
    EXPECT_EQ(instanced.stats.instances, 3u);
    EXPECT_EQ(instanced.stats.elements_stored, 1u);
    EXPECT_EQ(flattened.stats.instances, 0u);
    EXPECT_EQ(flattened.stats.elements_stored, 3u);
    EXPECT_EQ(instanced.stats.elements_loaded, 3u);
    for (const render_result* r : {&instanced, &flattened}) {
        const image& img = r->img;
        auto at = [&](float x, float z) { return img.pixel(int((x + 1) / 2 * 64), int((1 - z) / 2 * 64)); };
        // The upper lying strand lit (sky, sun, a highlight under 0.06), the lower one in its shadow.
        EXPECT_GT(at(-0.5f, 0.5f)[0], 0.5f * 1.3f - 1e-4f);
        EXPECT_LT(at(-0.5f, 0.5f)[0], 0.5f * 1.3f + 0.06f);
        EXPECT_NEAR(at(-0.5f, 0.1f)[0], 0.5f * 0.3f, 1e-5f);
        // The standing one: T . L = 1, no diffuse sun, no highlight (to the
        // float rounding of a rotated tangent: sin(T, L) under 1e-3).
        EXPECT_NEAR(at(0.5f, -0.4f)[0], 0.5f * 0.3f, 1e-3f);
        EXPECT_EQ(at(0.5f, -0.4f)[3], 1.0f);
    }
    const image_metrics m = compare_images(flattened.img, instanced.img);
    EXPECT_LT(m.rmse, 1e-3);
    EXPECT_NEAR(total_alpha(instanced.img), total_alpha(flattened.img), 1e-3 * total_alpha(flattened.img));
}

// Pruned instances: each at its own u level's prototype (levels 2^(-i/4)),
// every far copy widened as a flattened copy at that u is; each object's
// alpha applied to the pixels it covers (a forced alpha on one of them
// changes its pixels alone).
TEST(StrandInstancing, PrunedPerDistanceAndAlphaPerObject) {
    const std::string path = grid_file();
    render_scene scene = looking_at(path, 96, 4.6);
    scene.objects[0].prune = true;
    scene.objects[0].visible_area = false;
    scene.objects[0].contrast = contrast_mode::albedo;
    scene.objects[0].params.transition = 0;
    scene.objects[0].transform = rotate_y_then_move(0, {-1.15f, 0, 0});
    scene.objects.push_back(scene.objects[0]);
    scene.objects[1].transform = rotate_y_then_move(0, {1.15f, 0, 0});
    scene.objects[0].view.u = 0.5;   // a level: 2^(-4/4)
    scene.objects[1].view.u = 0.25;  // 2^(-8/4)
    scene.settings.instancing = instancing_mode::on;
    const render_result instanced = render(scene);
    EXPECT_EQ(instanced.stats.prototypes, 2u);
    ASSERT_EQ(instanced.stats.objects.size(), 2u);
    EXPECT_EQ(instanced.stats.objects[0].elements_loaded, 100u);
    EXPECT_EQ(instanced.stats.objects[1].elements_loaded, 50u);
    EXPECT_LT(instanced.stats.objects[1].alpha, instanced.stats.objects[0].alpha);
    EXPECT_LT(instanced.stats.objects[0].alpha, 1.0);
    scene.settings.instancing = instancing_mode::off;
    const render_result flattened = render(scene);
    EXPECT_EQ(flattened.stats.objects[1].elements_loaded, 50u);
    EXPECT_EQ(flattened.stats.objects[1].calibration, "formula");
    EXPECT_NEAR(total_alpha(instanced.img), total_alpha(flattened.img), 1e-3 * total_alpha(flattened.img));
    EXPECT_LT(compare_images(flattened.img, instanced.img).rmse, 2e-3);

    // Under the opacity fade: the fading strands kept by a draw per sample
    // and instance, the same coverage in expectation either way.
    scene.objects[0].fade = scene.objects[1].fade = fade_mode::opacity;
    const double flat_faded = total_alpha(render(scene).img);
    scene.settings.instancing = instancing_mode::on;
    const double instanced_faded = total_alpha(render(scene).img);
    EXPECT_NEAR(instanced_faded / flat_faded, 1.0, 0.02);
    EXPECT_NEAR(instanced_faded / total_alpha(instanced.img), 1.0, 0.03);
    scene.objects[0].fade = scene.objects[1].fade = fade_mode::area;

    // A forced alpha of 0.2 on the right copy: its pixels pulled toward
    // their local mean, the left copy's as before.
    scene.settings.instancing = instancing_mode::on;
    scene.objects[1].alpha = 0.2;
    const render_result forced = render(scene);
    EXPECT_NEAR(forced.stats.objects[1].alpha, 0.2, 1e-12);
    double left = 0, right = 0;
    for (int y = 0; y < 96; ++y)
        for (int x = 0; x < 96; ++x)
            for (int c = 0; c < 3; ++c) {
                const double d = std::fabs(forced.img.pixel(x, y)[c] - instanced.img.pixel(x, y)[c]);
                (x < 44 ? left : right) += x < 44 || x > 52 ? d : 0;
            }
    EXPECT_EQ(left, 0.0);
    EXPECT_GT(right, 0.0);
}

// Motion over the shutter: a standing strand (width 0.1) carried 1 unit
// across the frame covers each pixel of its path a tenth of the shutter,
// its coverage the still strand's; the camera moving the other way over the
// same shutter times draws the same image (the same rays relative to the
// strand, to their rounding).
TEST(StrandMotion, AMovingStrandIsBlurredAlongItsPath) {
    const std::string path = test_dir() + "/standing.sprune";
    strand_input in;
    for (float z : {-0.6f, 0.6f}) {
        in.positions.push_back({0, 0, z});
        in.colors.push_back({0.5f, 0.5f, 0.5f});
        in.widths.push_back(0.1f);
    }
    in.sizes = {2};
    write_sprune(path, make_strands(in, "hair"), {});
    render_scene scene = looking_at(path, 64, 2.0);
    scene.settings.spp = 8;
    const double still = total_alpha(render(scene).img);
    scene.objects[0].motion = {{1, 0, 0, -0.5f, 0, 1, 0, 0, 0, 0, 1, 0}, {1, 0, 0, 0.5f, 0, 1, 0, 0, 0, 0, 1, 0}};
    const render_result moving = render(scene);
    EXPECT_NEAR(total_alpha(moving.img) / still, 1.0, 0.01);
    // Along the path (x in [-0.4, 0.4], z = 0): a tenth covered, to the
    // shutter's 64 strata (a pixel's 1/32 of the unit path is 3 of them).
    for (float x : {-0.35f, -0.1f, 0.2f, 0.35f}) {
        const int px = int((x + 1) / 2 * 64);
        EXPECT_NEAR(moving.img.pixel(px, 32)[3], 0.1f, 0.03f) << x;
    }
    EXPECT_EQ(moving.img.pixel(int(0.8 / 2 * 64 + 32), 32)[3], 0.0f);  // beyond the path's end
    // The camera carried the other way, the strand still.
    render_scene camera_moves = scene;
    camera_moves.objects[0].motion.clear();
    for (float dx : {0.5f, -0.5f}) {
        camera_key key;
        key.frame = dx > 0 ? 0 : 1;
        key.position = scene.cam.position + vec3f{dx, 0, 0};
        key.look_at = scene.cam.look_at + vec3f{dx, 0, 0};
        key.fov_deg = scene.cam.fov_deg;
        camera_moves.motion.camera.push_back(key);
    }
    const render_result tracked = render(camera_moves);
    EXPECT_LT(compare_images(moving.img, tracked.img).rmse, 1e-3);
}

// Tiles: each tile's pixels those of the whole frame, bit for bit (seeded
// by their index in the frame, the local mean's window shot around the
// tile), for objects whose alpha does not come from the frame's own pass;
// a lone object's measured alpha is refused in a tile.
TEST(StrandTiles, TilesAreTheFramesPixels) {
    const std::string path = grid_file();
    render_scene scene = looking_at(path, 48, 4.6);
    scene.cam.width = 64;
    scene.sun.direction = {0.3f, -0.5f, 0.8f};
    scene.objects[0].prune = true;
    scene.objects[0].contrast = contrast_mode::albedo;
    scene.objects[0].transform = rotate_y_then_move(0, {-1.15f, 0, 0});
    scene.objects.push_back(scene.objects[0]);
    scene.objects[1].transform = rotate_y_then_move(0.3f, {1.15f, 0, 0.2f});
    scene.objects[0].view.u = 0.5;
    scene.objects[1].view.u = 0.25;
    const image frame = render(scene).img;
    // The first and third tiles see both objects; the second, and the two
    // narrow ones, one object each over pixels it covers (the other neither
    // seen nor shadowing: skipped).
    const pixel_rect tiles[] = {{0, 0, 32, 24}, {32, 0, 32, 24}, {13, 20, 30, 28}, {14, 0, 6, 48}, {42, 0, 6, 48}};
    const uint64_t skips[] = {0, 1, 0, 1, 1};
    for (size_t i = 0; i < std::size(tiles); ++i) {
        const pixel_rect& tile = tiles[i];
        render_scene part = scene;
        part.settings.tile = tile;
        const render_result r = render(part);
        ASSERT_EQ(r.img.width, tile.width);
        ASSERT_EQ(r.img.height, tile.height);
        EXPECT_EQ(r.stats.tile, tile);
        EXPECT_EQ(r.stats.objects_skipped, skips[i]) << tile.x << "," << tile.y;
        EXPECT_GT(total_alpha(r.img), 2.0) << tile.x << "," << tile.y;
        for (int y = 0; y < tile.height; ++y)
            for (int x = 0; x < tile.width; ++x)
                for (int c = 0; c < 4; ++c)
                    ASSERT_EQ(r.img.pixel(x, y)[c], frame.pixel(tile.x + x, tile.y + y)[c])
                        << tile.x << "," << tile.y << ": " << x << ", " << y;
    }
    // One object alone: its alpha is measured over the frame's pixels.
    scene.objects.pop_back();
    scene.settings.tile = {0, 0, 32, 24};
    EXPECT_NE(error_message([&] { render(scene); }).find(": strands cannot be drawn in a tile with the alpha measured"),
              std::string::npos);
    scene.objects[0].alpha = 0.7;  // forced: drawn
    EXPECT_NO_THROW(render(scene));
    // Widened strands reach past their points: one row of strands, all at
    // z = 0 (between the frame's rows 23 and 24), pruned to u = 0.5 and
    // widened 60 times more by the object's factor (ribbons about 12 pixels
    // tall), its alpha forced; tiles of 2 rows, those whose shot (the tile
    // and 2 rows around it) misses the points drawn only with the ribbons'
    // width in the culling's reach.
    const std::string row = (std::filesystem::path(path).parent_path() / "row.sprune").string();
    write_sprune(row, prepare_strands(rows_of_strands(1, 10, 0.12f, 0.01f, 0.1f), prepare_params{}), {});
    render_scene ribbons = looking_at(row, 48, 4.6);
    ribbons.cam.width = 64;
    ribbons.objects[0].prune = true;
    ribbons.objects[0].contrast = contrast_mode::albedo;
    ribbons.objects[0].view.u = 0.5;
    ribbons.objects[0].area_factor = 60;
    ribbons.objects[0].alpha = 0.7;
    const image wide = render(ribbons).img;
    uint64_t rows_skipping = 0, rows_drawn = 0;
    for (int y0 = 0; y0 < 48; y0 += 2) {
        render_scene part = ribbons;
        part.settings.tile = {0, y0, 64, 2};
        const render_result r = render(part);
        rows_skipping += r.stats.objects_skipped > 0;
        double covered = 0;
        for (int y = 0; y < 2; ++y)
            for (int x = 0; x < 64; ++x) {
                covered += r.img.pixel(x, y)[3];
                for (int c = 0; c < 4; ++c)
                    ASSERT_EQ(r.img.pixel(x, y)[c], wide.pixel(x, y0 + y)[c]) << "row " << y0 << ": " << x << ", " << y;
            }
        rows_drawn += covered > 0;
    }
    EXPECT_GT(rows_skipping, 0u);
    EXPECT_GE(rows_drawn, 6u);  // rows 18 to 29 at least
}

TEST(GenerateFur, StrandsOnTheBody) {
    fur_params p;
    p.strands = 3000;
    const strand_input fur = generate_fur(p);
    ASSERT_EQ(fur.sizes.size(), 3000u);
    ASSERT_EQ(fur.positions.size(), 3000u * p.points);
    std::set<float> reds;
    for (size_t s = 0; s < fur.sizes.size(); ++s) {
        const vec3f root = fur.positions[s * p.points], tip = fur.positions[s * p.points + p.points - 1];
        EXPECT_NEAR(length(root), float(p.radius), 1e-5f) << s;  // rooted on the sphere
        // Grown outward: at most its length (1.2 x 0.3), curl (0.15 of it) and the
        // clump's pull (its roots' spread) beyond the body.
        EXPECT_GT(length(tip), float(p.radius)) << s;
        EXPECT_LT(length(tip), float(p.radius * (1 + 1.2 * p.length * 1.15) + 0.3)) << s;
        EXPECT_LT(fur.widths[s * p.points + p.points - 1], fur.widths[s * p.points]);  // tapered
        reds.insert(fur.colors[s * p.points + p.points - 1].x / fur.colors[s * p.points].x);
    }
    // Two coats: tips' red spans both colours' range.
    float lo = 1e9f, hi = 0;
    for (size_t v = p.points - 1; v < fur.colors.size(); v += p.points)
        lo = std::min(lo, fur.colors[v].x), hi = std::max(hi, fur.colors[v].x);
    EXPECT_LT(lo, 0.30f * 1.15f + 1e-6f);
    EXPECT_GT(hi, 0.80f * 0.85f - 1e-6f);
    // Deterministic for a seed, different for another.
    EXPECT_EQ(generate_fur(p).positions[1234].x, fur.positions[1234].x);
    p.seed = 2;
    EXPECT_NE(generate_fur(p).positions[1234].x, fur.positions[1234].x);
    EXPECT_NO_THROW(make_strands(fur, "fur"));
}

// A fur ball of 5,000 strands with a coarse table (6 directions, 64 x 64
// coverage samples, levels down to u = 0.05; about 5 s), pruned to u = 0.1
// and 0.3 from two views under their own suns, at 96 x 96, 4 x 4 samples:
// the table's render (widths by its area factor, hits moved by its shading
// shift, alpha from its detail) against the formula's (widths by 1/u alone,
// alpha from the pass's strands). The formula's pruned fur is brighter than
// the unpruned one (it shadows itself less): mean error 0.054 to 0.185 here;
// the table's 0.002 to 0.083, at most half the formula's in each case (the
// check: under two thirds). Its detail 0.85 to 1.03 where the formula's is
// 0.59 to 0.95; checked within [0.8, 1.2], as this coarse table's lookup
// between 6 directions is what a test can afford (the default table, 42
// directions, on 20,000 strands at 160 x 160: 0.90 to 1.09, in
// docs/results.md).
TEST(StrandCalibration, TheTableCorrectsThePrunedFur) {
    const std::string dir = test_dir();
    fur_params fp;
    fp.strands = 5000;
    prepare_params pp;
    pp.strand_type = "fur";
    const std::string path = write_coarse_calibrated(dir, "fur.sprune", prepare_strands(generate_fur(fp), pp), 0.05);
    const std::shared_ptr<const calibration_table> table = sprune_reader(path).info().calibration;
    ASSERT_NE(table, nullptr);
    EXPECT_EQ(table->levels.front(), 1.0f);
    EXPECT_LE(table->levels.back(), 0.1f);

    const bounds3f b = sprune_reader(path).info().bounds;
    const vec3f centre = b.center();
    const float distance = 0.5f * length(b.hi - b.lo) / std::sin(20 * 3.14159265f / 180) * 1.05f;
    struct view {
        float elevation, azimuth;
        vec3f sun;
    };
    for (const view v : {view{10, 0, {0.3f, -0.5f, 0.8f}}, view{45, 120, {-0.6f, 0.2f, 0.75f}}}) {
        const float e = v.elevation * 3.14159265f / 180, a = v.azimuth * 3.14159265f / 180;
        const vec3f eye = centre + vec3f{std::cos(e) * std::sin(a), -std::cos(e) * std::cos(a), std::sin(e)} * distance;
        render_scene scene = view_of(path, eye, centre, 96, 4);
        scene.cam.fov_deg = 40;
        scene.sun.direction = v.sun;
        render_scene unpruned = scene;
        unpruned.objects[0].prune = false;
        const image ref = render(unpruned).img;
        for (const double u : {0.1, 0.3}) {
            SCOPED_TRACE("view " + std::to_string(int(v.azimuth)) + ", u " + std::to_string(u));
            render_scene pruned = scene;
            pruned.objects[0].view.u = u;
            const render_result with_table = render(pruned);
            pruned.objects[0].use_table = false;
            const render_result formula = render(pruned);
            ASSERT_EQ(with_table.stats.objects[0].calibration, "table");
            EXPECT_EQ(formula.stats.objects[0].calibration, "measured");
            EXPECT_LT(with_table.stats.objects[0].area_factor, 1.0);  // the widened strands overlap less
            const image_metrics t = compare_images(ref, with_table.img), f = compare_images(ref, formula.img);
            EXPECT_LT(t.mean_rel_error, 0.67 * f.mean_rel_error) << t.mean_rel_error << " vs " << f.mean_rel_error;
            EXPECT_GE(t.detail_contrast_ratio, 0.8);
            EXPECT_LE(t.detail_contrast_ratio, 1.2);
            if (u == 0.1 && v.azimuth == 0) {
                // Exact area too: its type factors, then the table's further factor (< 1) on them.
                pruned.objects[0].params.exact_area = true;
                const double exact = total_alpha(render(pruned).img);
                pruned.objects[0].use_table = true;
                const double exact_table = total_alpha(render(pruned).img);
                EXPECT_LT(exact_table, 0.99 * exact);
            }
        }
    }
}
