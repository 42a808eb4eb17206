// Tiles of a frame (sprune/render/tile.h, render_settings::tile): the grid,
// tiles assembled bit-identical to the whole frame's render, objects culled
// by tile (and kept where their shadow can fall into it), bad --tile values,
// and assemble's refusals.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "test_util.h"
#include "sprune/pipeline.h"
#include "sprune/plant.h"
#include "sprune/render/render.h"
#include "sprune/render/tile.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

std::string plant_file(const temp_dir& dir, uint64_t leaves) {
    std::string path = dir / "plant.sprune";
    write_sprune(path, prepare_elements(generate_plant({.leaves = leaves, .seed = 1}), {}), {});
    return path;
}

// A row of plants across the view (x from -spread to spread), each varied
// (unique geometry), pruned by distance; corrections that need no pre-pass.
render_scene row_of_plants(const std::string& file, int count, float spread, vec3f sun) {
    render_scene s;
    s.cam.position = {0, -14, 1.5f};
    s.cam.look_at = {0, 0, 1};
    s.cam.width = 48, s.cam.height = 32;
    s.settings.spp = 2;
    s.settings.threads = 2;
    s.settings.progress = false;
    s.sun.direction = sun;
    for (int i = 0; i < count; ++i) {
        render_object o;
        o.file = file;
        o.contrast = contrast_mode::albedo;
        o.visible_area = false;
        const float x = count == 1 ? 0 : -spread + 2 * spread * float(i) / float(count - 1);
        o.transform = {1, 0, 0, x, 0, 1, 0, float(i % 3), 0, 0, 1, 0};
        o.variation = {.bend = 0.3, .jitter = 0.5, .seed = uint64_t(i + 1)};
        s.objects.push_back(o);
    }
    return s;
}

// The frame put together from its tiles rendered one by one.
image render_in_tiles(const render_scene& scene, int tiles, uint64_t* skipped = nullptr) {
    image frame(scene.cam.width, scene.cam.height);
    for (int t = 1; t <= tiles; ++t) {
        render_scene part = scene;
        part.settings.tile = tile_rect(scene.cam.width, scene.cam.height, {t, tiles});
        render_result r = render(part);
        EXPECT_EQ(r.img.width, part.settings.tile.width);
        EXPECT_EQ(r.img.height, part.settings.tile.height);
        if (skipped) *skipped += r.stats.objects_skipped;
        frame.opaque = r.img.opaque;
        for (int y = 0; y < r.img.height; ++y)
            for (int x = 0; x < r.img.width; ++x)
                std::copy(r.img.pixel(x, y), r.img.pixel(x, y) + 4,
                          frame.pixel(part.settings.tile.x + x, part.settings.tile.y + y));
    }
    return frame;
}

// Bit for bit: the first differing value, or none.
void expect_same_bits(const image& a, const image& b) {
    ASSERT_EQ(a.width, b.width);
    ASSERT_EQ(a.height, b.height);
    ASSERT_EQ(a.rgba.size(), b.rgba.size());
    for (size_t i = 0; i < a.rgba.size(); ++i)
        if (std::memcmp(&a.rgba[i], &b.rgba[i], sizeof(float)) != 0) {
            ADD_FAILURE() << "pixel " << (i / 4) % size_t(a.width) << "," << (i / 4) / size_t(a.width) << " channel "
                          << i % 4 << ": " << a.rgba[i] << " against " << b.rgba[i];
            return;
        }
}

}  // namespace

TEST(Tiles, ParseRefusesBadValues) {
    EXPECT_EQ(parse_tile("3/4").index, 3);
    EXPECT_EQ(parse_tile("3/4").count, 4);
    EXPECT_EQ(parse_tile("1/1").count, 1);
    for (const char* bad : {"0/4", "5/4", "x/y", "3", "/4", "1/", "1/0", "-1/4", "1/4/2", "1.5/4", ""})
        EXPECT_NE(error_message([&] { parse_tile(bad); }).find("--tile"), std::string::npos) << bad;
}

TEST(Tiles, GridIsNearSquareAndCoversTheFrameOnce) {
    EXPECT_EQ(grid_for(1280, 720, 4).columns, 2);
    EXPECT_EQ(grid_for(1280, 720, 4).rows, 2);
    EXPECT_EQ(grid_for(1280, 720, 16).columns, 4);
    EXPECT_EQ(grid_for(1280, 720, 2).columns, 2);  // side by side: 640 x 720 is nearer square than 1280 x 360
    EXPECT_EQ(grid_for(100, 1000, 2).rows, 2);
    EXPECT_EQ(grid_for(64, 48, 7).columns, 7);  // prime: a row of them
    for (const std::pair<int, int>& size : {std::pair{64, 48}, {1280, 720}, {33, 17}, {5, 5}})
        for (int n : {1, 2, 3, 4, 5, 6, 12, 16, 25}) {
            const int w = size.first, h = size.second;  // not a structured binding: lambdas capture these
            if (grid_for(w, h, n).columns > w || grid_for(w, h, n).rows > h) {
                EXPECT_NE(error_message([&] { tile_rect(w, h, {1, n}); }).find("cannot hold"), std::string::npos);
                continue;
            }
            std::vector<int> covered(size_t(w) * size_t(h), 0);
            for (int t = 1; t <= n; ++t) {
                const pixel_rect r = tile_rect(w, h, {t, n});
                ASSERT_FALSE(r.empty()) << w << "x" << h << " tile " << t << "/" << n;
                for (int y = r.y; y < r.y + r.height; ++y)
                    for (int x = r.x; x < r.x + r.width; ++x) ++covered[size_t(y) * size_t(w) + size_t(x)];
            }
            EXPECT_TRUE(std::all_of(covered.begin(), covered.end(), [](int c) { return c == 1; }))
                << w << "x" << h << " in " << n;
        }
}

// Pruned, shadowed plants, varied (each its own geometry) or not (instances
// of shared prototypes): 4 tiles (a grid) and 3 tiles (a row of columns)
// give the whole frame's bits, with a background and without.
TEST(Tiles, AssembledTilesAreTheWholeFramesBits) {
    temp_dir dir("tiles-bits");
    const std::string file = plant_file(dir, 3000);
    for (bool background : {false, true}) {
        render_scene scene = row_of_plants(file, 5, 5, {0.4f, -0.3f, 1});
        if (background) scene.settings.background = vec3f{0.3f, 0.4f, 0.6f};
        if (background)  // the second round instanced
            for (render_object& o : scene.objects) o.variation = {};
        const render_result full = render(scene);
        const image& whole = full.img;
        // Something to get right: plants on screen, pruned, in shadow and in sun.
        double coverage = 0;
        for (size_t i = 3; i < whole.rgba.size(); i += 4) coverage += whole.rgba[i];
        EXPECT_GT(coverage, 0.05 * whole.width * whole.height);
        EXPECT_LT(full.stats.objects[4].u, 1);
        uint64_t skipped = 0;
        expect_same_bits(render_in_tiles(scene, 4, &skipped), whole);
        expect_same_bits(render_in_tiles(scene, 3), whole);
        EXPECT_GT(skipped, 0u) << "some plant should lie outside some tile";
        EXPECT_EQ(full.stats.prototypes > 0, background) << "varied: flattened; not varied: instanced";
    }
}

// Packed faces choose their corners' grid from where the camera sees each
// cluster, the whole frame's camera: tiles give the frame's bits too.
TEST(Tiles, PackedFacesGiveTheWholeFramesBits) {
    temp_dir dir("tiles-packed");
    const std::string file = plant_file(dir, 3000);
    render_scene scene = row_of_plants(file, 5, 5, {0.4f, -0.3f, 1});
    scene.settings.packing = compact_mode::on;
    const render_result full = render(scene);
    EXPECT_GT(full.stats.packed_faces_8bit + full.stats.packed_faces_16bit, 0u);
    expect_same_bits(render_in_tiles(scene, 4), full.img);
}

// One object alone, with a table's shaded contrast: the image's local-mean
// correction reaches two pixels past a tile's edge.
TEST(Tiles, LoneObjectsLocalMeanContrastMatchesAcrossTileEdges) {
    temp_dir dir("tiles-lone");
    const std::string path = dir / "calibrated.sprune";
    ASSERT_EQ(run_sprune("generate plant --leaves 2000 -o " + (dir / "p.ply"), dir).code, 0);
    ASSERT_EQ(run_sprune("prepare " + (dir / "p.ply") + " -o " + path, dir).code, 0);
    render_scene scene = row_of_plants(path, 1, 0, {0.4f, -0.3f, 1});
    scene.cam.position = {0, -30, 1.5f};  // far: pruned
    scene.objects[0].contrast = contrast_mode::shaded;
    scene.objects[0].variation = {};
    const render_result whole = render(scene);
    ASSERT_EQ(whole.stats.objects[0].calibration, "table");
    ASSERT_LT(whole.stats.objects[0].u, 1);
    expect_same_bits(render_in_tiles(scene, 4), whole.img);
}

// Two plants far apart, the tile the left half: the right plant is skipped
// where the sun is on the left (its shadow falls away from the tile), and
// loaded where the sun is on the right (its shadow can reach the tile).
TEST(Tiles, ObjectsAreCulledByTileAndKeptForTheirShadows) {
    temp_dir dir("tiles-cull");
    const std::string file = plant_file(dir, 2000);
    for (float sun_x : {-1.0f, 1.0f}) {
        render_scene scene = row_of_plants(file, 2, 4, {sun_x, 0, 0.6f});
        render_scene left = scene;
        left.settings.tile = tile_rect(48, 32, {1, 2});
        const render_result r = render(left), whole = render(scene);
        EXPECT_EQ(r.stats.objects_skipped, sun_x < 0 ? 1u : 0u) << "sun x " << sun_x;
        EXPECT_EQ(r.stats.objects[0].elements_loaded, whole.stats.objects[0].elements_loaded);
        EXPECT_EQ(r.stats.objects[1].elements_loaded, sun_x < 0 ? 0u : whole.stats.objects[1].elements_loaded)
            << "sun x " << sun_x;
        expect_same_bits(render_in_tiles(scene, 2), whole.img);
    }
}

TEST(Tiles, RefusesWhatATileCannotDo) {
    temp_dir dir("tiles-refuse");
    render_scene scene = row_of_plants(plant_file(dir, 500), 1, 0, {0, 0, 1});
    scene.settings.tile = {40, 0, 16, 8};  // past the right edge
    EXPECT_NE(error_message([&] { render(scene); }).find("not inside"), std::string::npos);
    scene.settings.tile = {0, 0, 16, 8};
    scene.objects[0].contrast = contrast_mode::shaded;  // no table: pre-passes over the frame
    EXPECT_NE(error_message([&] { render(scene); }).find("calibration table"), std::string::npos);
}

// render --tile and assemble through the CLI: the frame's bytes, and every
// refusal one line and exit 1.
TEST(Tiles, CliRenderTilesThenAssemble) {
    temp_dir dir("tiles-cli");
    const std::string file = plant_file(dir, 800);
    std::filesystem::create_directories(dir / "t");
    const std::string common = file + " --distance 6 --height 24 --width 36 --spp 2 --quiet --contrast albedo --area on";
    ASSERT_EQ(run_sprune("render " + common + " -o " + (dir / "whole.png"), dir).code, 0);
    for (int t = 1; t <= 4; ++t) {
        run_result r = run_sprune("render " + common + " --tile " + std::to_string(t) + "/4 -o " +
                                      (dir / ("t/tile-" + std::to_string(t) + ".exr")),
                                  dir);
        ASSERT_EQ(r.code, 0) << r.err;
        EXPECT_NE(r.out.find("tile 18x12"), std::string::npos) << r.out;
    }
    ASSERT_EQ(run_sprune("assemble " + (dir / "t") + " -o " + (dir / "assembled.png"), dir).code, 0);
    EXPECT_EQ(slurp(dir / "assembled.png"), slurp(dir / "whole.png"));

    for (const char* bad : {"0/4", "5/4", "x/y"})
        expect_one_line_error(run_sprune("render " + common + " --tile " + bad + " -o " + (dir / "x.exr"), dir),
                              "--tile");
    // Missing: tile 4 taken away.
    std::filesystem::create_directories(dir / "three");
    for (int t = 1; t <= 3; ++t)
        for (const char* ext : {".exr", ".json"})
            std::filesystem::copy_file(dir / ("t/tile-" + std::to_string(t) + ext),
                                       dir / ("three/tile-" + std::to_string(t) + ext));
    expect_one_line_error(run_sprune("assemble " + (dir / "three") + " -o " + (dir / "a.png"), dir),
                          "tile 4/4 of frame 0 is missing");
    // Overlapping: the same tile twice.
    expect_one_line_error(run_sprune("assemble " + (dir / "t/tile-1.json") + " " + (dir / "t/tile-1.json") + " " +
                                         (dir / "t/tile-2.json") + " -o " + (dir / "a.png"),
                                     dir),
                          "given twice");
    // Mismatched: another seed.
    nlohmann::json j = nlohmann::json::parse(slurp(dir / "three/tile-2.json"));
    j["seed"] = 7;
    write_file(dir / "three/tile-2.json", j.dump());
    std::filesystem::copy_file(dir / "t/tile-4.exr", dir / "three/tile-4.exr");
    std::filesystem::copy_file(dir / "t/tile-4.json", dir / "three/tile-4.json");
    expect_one_line_error(run_sprune("assemble " + (dir / "three") + " -o " + (dir / "a.png"), dir), "seed 7");
    // A rectangle that is not the grid's.
    j["seed"] = 1;
    j["rect"] = {0, 0, 5, 5};
    write_file(dir / "three/tile-2.json", j.dump());
    expect_one_line_error(run_sprune("assemble " + (dir / "three") + " -o " + (dir / "a.png"), dir), "not the grid's");
    EXPECT_FALSE(std::filesystem::exists(dir / "a.png"));  // nothing written by a refusal
}
