// Pruned strands written as meshes (PLY strand element, OBJ "l" lines, glTF
// LINES with _WIDTH) and prepared again: the same strands, points, widths
// and colours, within what each format holds.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "cli_util.h"
#include "sprune/file.h"
#include "sprune/mesh.h"
#include "sprune/pipeline.h"
#include "sprune/strands.h"
#include "test_util.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

// n bent strands of 3 to 6 points (B-splines: 4 to 7) on a grid, each its
// own colours and tapering widths.
strand_input bent_strands(int n, element_kind kind = element_kind::linear) {
    strand_input in;
    in.kind = kind;
    for (int i = 0; i < n; ++i) {
        const uint32_t points = (kind == element_kind::bspline ? 4 : 3) + uint32_t(i % 4);
        const float x = float(i % 10), y = float(i / 10);
        for (uint32_t p = 0; p < points; ++p) {
            const float t = float(p) / float(points - 1);
            in.positions.push_back({x + 0.1f * t * t, y + 0.05f * t, t});
            in.colors.push_back({0.1f + 0.02f * float(i % 30), 0.3f + 0.4f * t, 0.2f});
            in.widths.push_back(0.05f * (1.0f - 0.6f * t) + 0.001f * float(i % 5));
        }
        in.sizes.push_back(points);
    }
    return in;
}

struct strand_copy {
    std::vector<vec3f> points, colors;
    std::vector<float> widths;
};
using key = std::tuple<float, float, float>;

// The strands of a mesh by their root point (the strands here have distinct roots).
std::map<key, strand_copy> strands_of(const mesh& m) {
    std::map<key, strand_copy> out;
    for (size_t l = 0, at = 0; l < m.line_sizes.size(); ++l) {
        strand_copy s;
        for (uint32_t k = 0; k < m.line_sizes[l]; ++k) {
            const uint32_t v = m.line_indices[at++];
            s.points.push_back(m.positions[v]);
            s.colors.push_back(m.colors[v]);
            if (!m.widths.empty()) s.widths.push_back(m.widths[v]);
        }
        const vec3f root = s.points.front();
        out[{root.x, root.y, root.z}] = s;
    }
    return out;
}
std::map<key, strand_copy> strands_of(const element_set& set) {
    std::map<key, strand_copy> out;
    for (const element_record& e : set.elements) {
        strand_copy s;
        for (uint32_t k = 0; k < e.vertex_count; ++k) {
            s.points.push_back(set.vertices[e.first_vertex + k].position);
            s.colors.push_back(set.vertices[e.first_vertex + k].color);
            s.widths.push_back(set.widths[e.first_vertex + k]);
        }
        const vec3f root = s.points.front();
        out[{root.x, root.y, root.z}] = s;
    }
    return out;
}

float clamp01(float v) { return std::clamp(v, 0.0f, 1.0f); }

void expect_near_vec(vec3f a, vec3f b, float tolerance, const std::string& what) {
    EXPECT_NEAR(a.x, b.x, tolerance) << what;
    EXPECT_NEAR(a.y, b.y, tolerance) << what;
    EXPECT_NEAR(a.z, b.z, tolerance) << what;
}

}  // namespace

// Polylines and B-splines alike; each format marks B-spline control points
// as such (mesh::bspline_lines), and prepare reads them back as B-splines
// unless told otherwise.
TEST(StrandExport, PrunedStrandsRoundTripThroughEveryFormat) {
    const std::string dir = test_dir();
    for (const element_kind kind : {element_kind::linear, element_kind::bspline}) {
        SCOPED_TRACE(to_string(kind));
        prepare_params prepare;
        prepare.strand_type = "fur";
        write_sprune(dir + "/fur.sprune", prepare_strands(bent_strands(200, kind), prepare), {});
        sprune_reader file(dir + "/fur.sprune");
        prune_params params;
        const pruned_object pruned = prune_file(file, {.u = 0.3}, params);
        const mesh written = to_mesh(pruned, file.info().types);
        ASSERT_EQ(written.line_count(), pruned.plan.kept);
        ASSERT_GT(written.line_count(), 60u);  // u = 0.3 and the transition's fading strands
        ASSERT_LT(written.line_count(), 100u);
        EXPECT_EQ(written.face_count(), 0u);
        // Widened: the first strand (kept whole) is over 1/0.3 times as wide as stored.
        for (uint32_t v = 0; v < written.line_sizes[0]; ++v)
            EXPECT_GT(written.widths[v], pruned.prefix.widths[v] * 3.3f) << v;
        const std::map<key, strand_copy> expected = strands_of(written);
        ASSERT_EQ(expected.size(), written.line_count());
        EXPECT_EQ(written.bspline_lines, kind == element_kind::bspline);

        for (const std::string ext : {"ply", "obj", "glb", "gltf"}) {
            const std::string path = dir + "/pruned." + ext;
            write_mesh(path, written);
            const mesh back = read_mesh(path);
            EXPECT_EQ(back.face_count(), 0u) << ext;
            EXPECT_EQ(back.bspline_lines, kind == element_kind::bspline) << ext;
            prepare_params again = prepare;
            if (ext == "obj") again.width = 0.01f;  // OBJ holds no widths
            const element_set prepared = prepare_elements(back, again);
            for (const element_record& e : prepared.elements) ASSERT_EQ(e.kind, kind) << ext;
            again.curve = element_kind::linear;  // a basis given wins over the file's
            EXPECT_EQ(prepare_elements(back, again).elements.front().kind, element_kind::linear) << ext;
            const std::map<key, strand_copy> got = strands_of(prepared);
            ASSERT_EQ(got.size(), expected.size()) << ext;
            // OBJ colours: sRGB with 6 decimals.
            const float colour_tolerance = ext == "obj" ? 2e-6f : 0;
            for (const auto& [root, want] : expected) {
                auto it = got.find(root);
                ASSERT_NE(it, got.end()) << ext << ": a strand's root moved";
                const strand_copy& have = it->second;
                ASSERT_EQ(have.points.size(), want.points.size()) << ext;
                for (size_t k = 0; k < want.points.size(); ++k) {
                    const std::string what = ext + " point " + std::to_string(k);
                    expect_near_vec(have.points[k], want.points[k], 0, what);
                    const vec3f c = want.colors[k];
                    expect_near_vec(have.colors[k], {clamp01(c.x), clamp01(c.y), clamp01(c.z)}, colour_tolerance,
                                    what);
                    EXPECT_EQ(have.widths[k], ext == "obj" ? 0.01f : want.widths[k]) << what;
                }
            }
        }
    }
}

TEST(StrandExport, PruneWritesStrandsFromTheCommandLine) {
    temp_dir dir("strand-export");
    const mesh hair = [] {
        mesh m;
        const strand_input in = bent_strands(50);
        m.positions = in.positions;
        m.colors = in.colors;
        m.widths = in.widths;
        m.line_sizes = in.sizes;
        for (uint32_t v = 0; v < in.positions.size(); ++v) m.line_indices.push_back(v);
        return m;
    }();
    write_mesh(dir / "hair.ply", hair);
    ASSERT_EQ(run_sprune("prepare " + (dir / "hair.ply") + " -o " + (dir / "hair.sprune") + " --no-calibrate", dir).code, 0);
    const run_result pruned = run_sprune("prune " + (dir / "hair.sprune") + " --u 0.5 -o " + (dir / "pruned.glb"), dir);
    ASSERT_EQ(pruned.code, 0) << pruned.err;
    EXPECT_NE(pruned.out.find("kept 30 of 50"), std::string::npos) << pruned.out;
    const mesh back = read_mesh(dir / "pruned.glb");
    EXPECT_EQ(back.line_count(), 30u);
    EXPECT_EQ(back.widths.size(), back.positions.size());
}
