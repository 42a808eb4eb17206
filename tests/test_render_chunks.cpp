// Objects that span many distances in the renderer: a grass
// field as one mesh, pruned with a z per chunk, against one z for the whole
// field and against the field unpruned.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "cli_util.h"
#include "test_util.h"
#include "sprune/field.h"
#include "sprune/file.h"
#include "sprune/render/metrics.h"
#include "sprune/pipeline.h"
#include "sprune/render/render.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

render_scene field_scene(const std::string& file) {
    render_scene s;
    s.cam.position = {0, -1, 0.6f};
    s.cam.look_at = {0, 15, 0};
    s.cam.width = 240;
    s.cam.height = 120;
    s.settings.spp = 3;
    s.settings.threads = 2;
    s.settings.progress = false;
    s.settings.background = {0.5f, 0.6f, 0.8f};
    render_object o;
    o.file = file;
    o.contrast = contrast_mode::albedo;
    o.visible_area = false;
    o.chunks = true;
    s.objects.push_back(o);
    return s;
}

// Mean relative luminance error over the bottom rows (the near field).
double near_error(const image& ref, const image& test, int rows) {
    double sum = 0;
    int n = 0;
    for (int y = ref.height - rows; y < ref.height; ++y)
        for (int x = 0; x < ref.width; ++x) {
            const float* a = ref.pixel(x, y);
            const float* b = test.pixel(x, y);
            double ya = luminance({a[0], a[1], a[2]}), yb = luminance({b[0], b[1], b[2]});
            sum += std::abs(yb - ya) / std::max(ya, 1e-3);
            ++n;
        }
    return sum / n;
}

// The field chunked, with one z for the whole field, and unpruned: the
// near field is the unpruned one when chunked (not with one z), and the
// whole image closer to it. Returns the chunked render.
render_result check_near_kept_far_pruned(render_scene s, uint64_t blades) {
    render_result chunked = render(s);
    s.objects[0].chunks = false;
    render_result whole = render(s);
    s.objects[0].prune = false;
    render_result ref = render(s);

    const object_render_stats& c = chunked.stats.objects[0];
    EXPECT_GT(c.chunks, 4u);
    EXPECT_DOUBLE_EQ(c.chunk_u_max, 1.0);  // the nearest chunks keep everything
    EXPECT_LT(c.chunk_u_min, 0.7);         // the far ones are pruned
    EXPECT_LT(c.elements_loaded, blades);
    EXPECT_EQ(chunked.stats.elements_stored, c.elements_loaded);
    // One z (the centre's) prunes the near blades as much as the far ones.
    EXPECT_LT(whole.stats.objects[0].u, 0.9);

    double near_chunked = near_error(ref.img, chunked.img, 30), near_whole = near_error(ref.img, whole.img, 30);
    EXPECT_LT(near_chunked, 0.01);
    EXPECT_GT(near_whole, 5 * near_chunked);
    double err_chunked = compare_images(ref.img, chunked.img).mean_rel_error;
    double err_whole = compare_images(ref.img, whole.img).mean_rel_error;
    EXPECT_LT(err_chunked, 0.5 * err_whole);
    std::printf("chunks %llu, u %.3f to %.3f, kept %llu of %llu; near error %.4f chunked, %.4f one z; "
                "image error %.4f chunked, %.4f one z\n",
                (unsigned long long)c.chunks, c.chunk_u_min, c.chunk_u_max, (unsigned long long)c.elements_loaded,
                (unsigned long long)blades, near_chunked, near_whole, err_chunked, err_whole);
    return chunked;
}

}  // namespace

TEST(RenderChunks, NearPartKeptFarPartPruned) {
    temp_dir dir("render-chunks");
    std::string file = dir / "field.sprune";
    write_sprune(file, prepare_elements(generate_field({.blades = 60000, .width = 6, .length = 60, .seed = 2}),
                                        {.type = "grass"}),
                 {});
    render_scene s = field_scene(file);
    const render_result chunked = check_near_kept_far_pruned(s, 60000);

    // The memory estimate reads the nearest part's prefix: at least what was kept.
    s.objects[0].prune = true;
    s.objects[0].chunks = true;
    memory_estimate e = estimate_render_memory(s, false);
    EXPECT_GE(e.quads, chunked.stats.triangles / 2);
}

// The same field's blades as strands, chunked likewise: each chunk's strands
// widened by its own plan, its alpha on the pixels they cover.
TEST(RenderChunks, StrandFieldNearPartKeptFarPartPruned) {
    temp_dir dir("render-chunks-strands");
    std::string file = dir / "field.sprune";
    prepare_params prepare;
    prepare.strand_type = "grass";
    prepare.mode = scale_mode::width;
    write_sprune(file, prepare_strands(generate_field_strands({.blades = 60000, .width = 6, .length = 60, .seed = 2}),
                                       prepare),
                 {});
    render_scene s = field_scene(file);
    const render_result chunked = check_near_kept_far_pruned(s, 60000);
    EXPECT_GT(chunked.stats.segments, 0u);
    EXPECT_EQ(chunked.stats.objects[0].calibration, "formula");
    // The far chunks' alpha (< 1) reaches their pixels: without contrast the image differs.
    EXPECT_LT(chunked.stats.objects[0].alpha, 1.0);
    s.objects[0].contrast = contrast_mode::off;
    EXPECT_GT(compare_images(chunked.img, render(s).img).rmse, 0.0);
}

TEST(RenderChunks, SceneKeyAndBadCombinations) {
    temp_dir dir("render-chunks-json");
    write_sprune(dir / "field.sprune",
                 prepare_elements(generate_field({.blades = 2000, .width = 2, .length = 10}), {}), {});
    std::ofstream(dir / "s.json") << R"({"objects": [{"file": "field.sprune", "chunks": true}]})";
    render_scene s = read_scene_json(dir / "s.json");
    ASSERT_EQ(s.objects.size(), 1u);
    EXPECT_TRUE(s.objects[0].chunks);
    std::ofstream(dir / "bad.json") << R"({"objects": [{"file": "field.sprune", "chunks": "yes"}]})";
    EXPECT_NE(error_message([&] { read_scene_json(dir / "bad.json"); }).find("chunks"), std::string::npos);
    s.objects[0].variation.jitter = 0.5;
    EXPECT_NE(error_message([&] { render(s); }).find("cannot be varied"), std::string::npos);
}
