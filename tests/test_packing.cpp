// Packed faces: flattened objects' faces held in clusters with quantised
// corners under an Embree user geometry must render what Embree's quads over
// the full positions render (the grid's error is under a 256th of a pixel),
// draw the opacity fade's transparency alike, choose 16 bits where the camera
// is near or moves, and be what the memory estimate counts.
#include <gtest/gtest.h>

#include <cmath>

#include "cli_util.h"
#include "test_util.h"
#include "sprune/pipeline.h"
#include "sprune/plant.h"
#include "sprune/render/metrics.h"
#include "sprune/render/render.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

// n varied plants on a row (flattened: each unique).
render_scene varied_row(const std::string& plant, int n, double spacing, float distance) {
    render_scene s = row_scene(plant, n, spacing, distance);
    for (size_t i = 0; i < s.objects.size(); ++i) s.objects[i].variation = {.bend = 0.3, .jitter = 0.5, .seed = 20 + i};
    return s;
}

// The quads' render, another seed's (the sample noise), and the packed one.
struct renders {
    render_result quads, quads_other_seed, packed;
};
renders both(render_scene s) {
    s.settings.packing = compact_mode::off;
    renders r;
    r.quads = render(s);
    s.settings.seed += 1;
    r.quads_other_seed = render(s);
    s.settings.seed -= 1;
    s.settings.packing = compact_mode::on;
    r.packed = render(s);
    return r;
}

// A 6,000-leaf plant, written once (its folder removed at exit).
const std::string& plant() {
    static const temp_dir dir("packing");
    static const std::string path = [] {
        const std::string p = dir / "plant.sprune";
        write_sprune(p, prepare_elements(generate_plant({.leaves = 6000, .seed = 3}), {}), {});
        return p;
    }();
    return path;
}

// The same samples meet the same faces but where an edge moved by the grid's
// error (at most a 256th of a pixel as the camera sees it) crosses one: the
// packed render is the quads' within a small part of the sample noise
// (another seed's change), pixel by pixel (rmse, which bounds the mean's
// change too), in its detail, and in its coverage.
void expect_same_image(const renders& r) {
    const image_metrics packed = compare_images(r.quads.img, r.packed.img);
    const image_metrics noise = compare_images(r.quads.img, r.quads_other_seed.img);
    EXPECT_LE(packed.rmse, 0.1 * noise.rmse);
    EXPECT_NEAR(packed.detail_contrast_ratio, 1.0, 0.1 * std::fabs(noise.detail_contrast_ratio - 1) + 1e-3);
    const double coverage_quads = total_alpha(r.quads.img), coverage_packed = total_alpha(r.packed.img);
    EXPECT_GT(coverage_quads, 250);
    EXPECT_NEAR(coverage_packed, coverage_quads, 0.002 * coverage_quads);
}

}  // namespace

TEST(Packing, PackedFacesRenderWhatQuadsRender) {
    render_scene s = varied_row(plant(), 4, 2.5, 9);
    s.objects[1].view.u = 0.3;  // pruned and grown: the kept faces are scaled
    // Two far behind, small on the film: their clusters take 8-bit corners.
    for (int i = 0; i < 2; ++i) {
        render_object far = s.objects[size_t(i)];
        far.transform[7] = 30;
        far.variation.seed += 10;
        s.objects.push_back(far);
    }
    renders r = both(s);
    EXPECT_GT(r.packed.stats.packed_faces_8bit, 0u);
    EXPECT_GT(r.packed.stats.packed_faces_16bit, 0u);
    EXPECT_EQ(r.quads.stats.packed_faces_8bit + r.quads.stats.packed_faces_16bit, 0u);
    EXPECT_EQ(r.packed.stats.packed_faces_8bit + r.packed.stats.packed_faces_16bit, r.packed.stats.triangles / 2);
    EXPECT_EQ(r.packed.stats.elements_loaded, r.quads.stats.elements_loaded);
    expect_same_image(r);
    // What packing saves: the positions' copy and Embree's quads.
    EXPECT_LT(r.packed.stats.vertex_bytes + r.packed.stats.embree_bytes,
              (r.quads.stats.vertex_bytes + r.quads.stats.embree_bytes) / 2);
    // Deterministic.
    s.settings.packing = compact_mode::on;
    EXPECT_EQ(render(s).img.rgba, r.packed.img.rgba);
}

TEST(Packing, TheOpacityFadeDrawsAsQuadsDo) {
    render_scene s = varied_row(plant(), 3, 2.5, 9);
    for (render_object& o : s.objects) {
        o.view.u = 0.2;
        o.params.transition = 0.5;  // half the kept elements partly transparent
        o.fade = fade_mode::opacity;
    }
    renders r = both(s);
    expect_same_image(r);
    // The transparency is blended: without the fade the image differs.
    for (render_object& o : s.objects) o.fade = fade_mode::area;
    s.settings.packing = compact_mode::on;
    EXPECT_GT(compare_images(r.packed.img, render(s).img).mean_rel_error, 0.005);
}

// Far away every cluster's 8-bit grid is well under a 256th of a pixel; a
// plant filling the frame needs 16 bits for some; a moving camera, which
// fixes no distance, for all.
TEST(Packing, SixteenBitsWhereTheCameraIsNearOrMoves) {
    render_scene far = varied_row(plant(), 1, 0, 60);
    far.settings.packing = compact_mode::on;
    render_result f = render(far);
    EXPECT_GT(f.stats.packed_faces_8bit, 0u);
    EXPECT_EQ(f.stats.packed_faces_16bit, 0u);

    render_scene near = varied_row(plant(), 1, 0, 2.2f);
    near.cam.width = near.cam.height = 256;
    near.settings.packing = compact_mode::on;
    render_result n = render(near);
    EXPECT_GT(n.stats.packed_faces_16bit, 0u);

    render_scene moving = far;
    const camera_key still{.frame = 0, .position = far.cam.position, .look_at = far.cam.look_at, .fov_deg = far.cam.fov_deg};
    camera_key moved = still;
    moved.frame = 1;
    moved.position.x += 0.5f;
    moving.motion.camera = {still, moved};
    render_result m = render(moving);
    EXPECT_EQ(m.stats.packed_faces_8bit, 0u);
    EXPECT_GT(m.stats.packed_faces_16bit, 0u);
}

// The estimate counts the packed faces' bytes from the headers and the
// plans alone: within a quarter of what the build held.
TEST(Packing, TheEstimateCountsPackedFaces) {
    render_scene s = varied_row(plant(), 6, 2.5, 12);
    s.settings.packing = compact_mode::on;
    const memory_estimate e = estimate_render_memory(s, false);
    render_result r = render(s);
    EXPECT_NEAR(double(e.vertex_bytes), double(r.stats.vertex_bytes), 0.25 * double(r.stats.vertex_bytes));
    EXPECT_GE(double(e.embree_bytes), 0.8 * double(r.stats.embree_bytes));
    EXPECT_LE(double(e.embree_bytes), 2.0 * double(r.stats.embree_bytes));
    s.settings.packing = compact_mode::off;
    // 16-bit corners (these plants are near) and indices: under 28 bytes a quad against 48 of positions.
    EXPECT_GT(double(estimate_render_memory(s, false).vertex_bytes), 1.5 * double(e.vertex_bytes));
}

TEST(PackingNames, BadNamesAreCleanErrors) {
    EXPECT_EQ(parse_packing_mode("on"), compact_mode::on);
    EXPECT_EQ(parse_packing_mode("auto"), compact_mode::automatic);
    try {
        parse_packing_mode("maybe");
        FAIL() << "accepted";
    } catch (const error& e) {
        EXPECT_NE(std::string(e.what()).find("packing"), std::string::npos) << e.what();
    }
}
