// Strands as elements: their checks and measures, the .sprune file's widths
// section, pruning's widening, OBJ "l" lines through prepare, and the grass
// field's blades as strands.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "sprune/field.h"
#include "sprune/file.h"
#include "sprune/mesh.h"
#include "sprune/pipeline.h"
#include "sprune/prune.h"
#include "sprune/strands.h"
#include "test_util.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

// n straight strands along x, strand i at y = i, each of `points` points
// 0.5 apart (length 0.5 (points - 1)), width w + 0.01 (i mod 7).
strand_input straight(int n, uint32_t points, float w, element_kind kind = element_kind::linear) {
    strand_input in;
    in.kind = kind;
    for (int i = 0; i < n; ++i) {
        for (uint32_t p = 0; p < points; ++p) {
            in.positions.push_back({0.5f * float(p), float(i), 0});
            in.colors.push_back({0.1f * float(i % 5), 0.5f, 0.2f});
            in.widths.push_back(w + 0.01f * float(i % 7));
        }
        in.sizes.push_back(points);
    }
    return in;
}

std::string refusal(const strand_input& in) {
    try {
        make_strands(in, "hair");
    } catch (const error& e) {
        return e.what();
    }
    return "(accepted)";
}

}  // namespace

TEST(StrandElements, PolylineMeasures) {
    const element_set set = make_strands(straight(2, 5, 0.1f), "hair");
    ASSERT_EQ(set.elements.size(), 2u);
    ASSERT_EQ(set.widths.size(), set.vertices.size());
    const element_record& e = set.elements[1];
    EXPECT_EQ(e.kind, element_kind::linear);
    EXPECT_EQ(e.face_count, 0u);
    EXPECT_EQ(e.first_vertex, 5u);
    EXPECT_EQ(e.vertex_count, 5u);
    EXPECT_NEAR(e.area, 2.0 * 0.11, 1e-6);  // length 2 times width 0.11
    EXPECT_NEAR(e.pivot.x, 1.0f, 1e-6f);
    EXPECT_NEAR(e.pivot.y, 1.0f, 1e-6f);
    EXPECT_EQ(e.axis.x, 0.0f);  // a strand widens; its shape stays
    EXPECT_EQ(set.types[0].name, "hair");
    EXPECT_EQ(set.types[0].count, 2u);
    EXPECT_NEAR(set.types[0].total_area, 2.0 * 0.10 + 2.0 * 0.11, 1e-6);
    // Area-weighted mean colour: red 0 (area 0.2) and 0.1 (area 0.22).
    EXPECT_NEAR(set.types[0].mean_color.x, 0.1 * 0.22 / 0.42, 1e-6);
}

TEST(StrandElements, BsplineMeasuredOnItsCurve) {
    // Collinear, evenly spaced control points: the uniform cubic B-spline
    // runs from the second to the next-to-last point, length 0.5 (n - 3).
    const element_set set = make_strands(straight(1, 7, 0.2f, element_kind::bspline), "hair");
    EXPECT_NEAR(set.elements[0].area, 0.5 * 4 * 0.2, 1e-5);
    EXPECT_NEAR(set.elements[0].pivot.x, 1.5f, 1e-5f);
    // Its point at the ends of a span, for a non-linear case: (p0 + 4 p1 + p2) / 6.
    EXPECT_NEAR(bspline_point(0.0f, 6.0f, 0.0f, 0.0f, 0.0f), 4.0f, 1e-6f);
    EXPECT_NEAR(bspline_point(0.0f, 6.0f, 0.0f, 0.0f, 1.0f), 1.0f, 1e-6f);
}

TEST(StrandElements, BadStrandsRefused) {
    strand_input one = straight(3, 2, 0.1f);
    one.sizes = {2, 1, 2};
    one.positions.pop_back(), one.colors.pop_back(), one.widths.pop_back();
    EXPECT_EQ(refusal(one), "strand 1 has 1 point (a linear strand needs 2 to 64)");
    EXPECT_EQ(refusal(straight(1, 65, 0.1f)), "strand 0 has 65 points (a linear strand needs 2 to 64)");
    EXPECT_EQ(refusal(straight(1, 3, 0.1f, element_kind::bspline)),
              "strand 0 has 3 points (a bspline strand needs 4 to 64)");
    EXPECT_NO_THROW(make_strands(straight(1, 64, 0.1f), "hair"));
    for (float bad : {0.0f, -0.5f, std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
        strand_input in = straight(2, 3, 0.1f);
        in.widths[4] = bad;
        EXPECT_NE(refusal(in).find("strand 1 has a width of "), std::string::npos) << bad;
        EXPECT_NE(refusal(in).find(" at point 1 (widths must be finite and > 0)"), std::string::npos) << bad;
    }
    EXPECT_EQ(refusal(strand_input{}), "no strands");
}

TEST(StrandFile, RoundTripAndPrefix) {
    const std::string path = test_dir() + "/strands.sprune";
    const element_set set = make_strands(straight(40, 6, 0.05f), "fur");
    write_sprune(path, set, {});
    sprune_reader reader(path);
    EXPECT_EQ(reader.info().version, 3u);
    EXPECT_TRUE(reader.info().has_strands);
    const element_prefix p = reader.prefix(10);
    ASSERT_EQ(p.elements.size(), 10u);
    ASSERT_EQ(p.widths.size(), 60u);  // the prefix's own points
    EXPECT_EQ(p.faces.size(), 0u);
    for (size_t v = 0; v < p.widths.size(); ++v) EXPECT_EQ(p.widths[v], set.widths[v]);
    EXPECT_EQ(p.elements[3].kind, element_kind::linear);
    const element_set back = read_sprune(path);
    EXPECT_EQ(back.widths, set.widths);
    ASSERT_EQ(back.elements.size(), set.elements.size());
    EXPECT_EQ(back.elements[39].area, set.elements[39].area);
    EXPECT_TRUE(reader.verify_all());
}

TEST(StrandFile, PolygonFilesKeepTheirVersion) {
    mesh quad;
    quad.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    quad.face_sizes = {4};
    quad.face_indices = {0, 1, 2, 3};
    const std::string path = test_dir() + "/quad.sprune";
    write_sprune(path, prepare_elements(quad, {}), {});
    sprune_reader reader(path);
    EXPECT_EQ(reader.info().version, 1u);
    EXPECT_FALSE(reader.info().has_strands);
    EXPECT_TRUE(reader.prefix(1).widths.empty());
    // A page each for the header, types, checksums, elements, faces and
    // vertices, as before strands: no widths section.
    EXPECT_EQ(reader.info().file_bytes, 6u * 4096);
}

TEST(StrandPrune, WidthsScaleByOneOverU) {
    const element_set set = make_strands(straight(100, 4, 0.05f), "fur");
    prune_params params;
    params.transition = 0;  // abrupt: s = 1/u exactly below u
    const prune_plan plan = make_plan(set.types, set.elements.size(), set.bounds(), {.u = 0.25}, params);
    ASSERT_EQ(plan.kept, 25u);
    const size_t points = 25 * 4;
    std::vector<float> widths(points);
    prune_widths(plan, set.elements, set.widths, widths);
    std::vector<vertex> vertices(points);
    prune_vertices(plan, set.elements, set.vertices, {}, vertices, {});
    for (size_t v = 0; v < points; ++v) {
        EXPECT_FLOAT_EQ(widths[v], set.widths[v] * 4) << v;
        // The points stay where they are: the width carries the area.
        EXPECT_EQ(vertices[v].position.x, set.vertices[v].position.x);
        EXPECT_EQ(vertices[v].position.y, set.vertices[v].position.y);
    }
    // At u = 1 nothing changes, bit for bit.
    const prune_plan all = make_plan(set.types, set.elements.size(), set.bounds(), {.u = 1}, params);
    std::vector<float> same(set.widths.size());
    prune_widths(all, set.elements, set.widths, same);
    EXPECT_EQ(same, set.widths);
}

TEST(StrandPrune, AreaKeptUnderBothFades) {
    // The kept strands' area (length times scaled width) against the whole
    // object's, under the area fade and the opacity fade (area times opacity).
    const element_set set = make_strands(straight(2000, 3, 0.02f), "fur");
    const double total = total_area(set.types);
    for (double u : {0.5, 0.1, 0.03}) {
        const prune_plan plan = make_plan(set.types, set.elements.size(), set.bounds(), {.u = u}, {});
        for (fade_mode fade : {fade_mode::area, fade_mode::opacity}) {
            std::vector<float> widths(plan.kept * 3);
            prune_widths(faded_shape(plan, fade), set.elements, set.widths, widths);
            double kept = 0;
            for (uint64_t i = 0; i < plan.kept; ++i) {
                const element_record& e = set.elements[i];
                const strand_measure m = measure_strand(e.kind, &set.vertices[e.first_vertex], &widths[e.first_vertex], 3);
                kept += m.area * (fade == fade_mode::opacity && fades_by_opacity(plan, fade) ? element_opacity(plan, i) : 1);
            }
            // The kept strands' mean width is all the strands' to within
            // 7 / kept of a cycle of widths, and the sum of s over a finite
            // set matches the integral to about 1/n (FORMULAS.md, the
            // Appendix notes): 60 strands kept at u = 0.03.
            EXPECT_NEAR(kept / total, 1.0, 0.02) << "u " << u << " fade " << to_string(fade);
        }
    }
}

TEST(StrandObj, LinesPreparedAsStrands) {
    const std::string path = test_dir() + "/hair.obj";
    write_file(path,
               "# two hairs\n"
               "v 0 0 0\nv 0 0 1\nv 0 0.1 2\nv 1 0 0\nv 1 0 1\n"
               "l 1 2 3\nl 4 5\n");
    const mesh m = read_obj(path);
    EXPECT_EQ(m.face_count(), 0u);
    EXPECT_EQ(m.line_sizes, (std::vector<uint32_t>{3, 2}));
    EXPECT_EQ(m.line_indices, (std::vector<uint32_t>{0, 1, 2, 3, 4}));
    prepare_params params;
    try {
        prepare_elements(m, params);
        ADD_FAILURE() << "strands without widths accepted";
    } catch (const error& e) {
        EXPECT_STREQ(e.what(), "the strands have no widths: give --width");
    }
    params.width = 0.01f;
    params.strand_type = "hair";
    const element_set set = prepare_elements(m, params);
    ASSERT_EQ(set.elements.size(), 2u);
    EXPECT_EQ(set.types[0].name, "hair");
    EXPECT_NEAR(total_area(set.types), 0.01 * (1 + std::sqrt(1.01) + 1), 1e-6);
    for (float w : set.widths) EXPECT_EQ(w, 0.01f);

    // One "l a b" line an edge, as Blender writes a strand: joined back.
    write_file(path, "v 0 0 0\nv 0 0 1\nv 0 0 2\nv 1 0 0\nv 1 0 1\nl 1 2\nl 2 3\nl 4 5\nl 1 4\n");
    const mesh edges = read_obj(path);
    EXPECT_EQ(edges.line_sizes, (std::vector<uint32_t>{3, 2, 2}));
    EXPECT_EQ(edges.line_indices, (std::vector<uint32_t>{0, 1, 2, 3, 4, 0, 3}));

    write_file(path, "v 0 0 0\nv 0 0 1\nl 1 2\nl 2\n");
    try {
        prepare_elements(read_obj(path), params);
        ADD_FAILURE() << "a one-point line accepted";
    } catch (const error& e) {
        EXPECT_STREQ(e.what(), "strand 1 has 1 point (a linear strand needs 2 to 64)");
    }
}

TEST(StrandPly, StrandElementWithWidths) {
    const std::string path = test_dir() + "/hair.ply";
    const std::string header =
        "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
        "property float width\nelement strand 2\nproperty list uchar uint vertex_indices\nend_header\n";
    write_file(path, header + "0 0 0 0.02\n0 0 1 0.01\n0 0 2 0.01\n1 0 0 0.02\n1 0 1 0.02\n3 0 1 2\n2 3 4\n");
    const mesh m = read_ply(path);
    EXPECT_EQ(m.line_sizes, (std::vector<uint32_t>{3, 2}));
    EXPECT_EQ(m.widths, (std::vector<float>{0.02f, 0.01f, 0.01f, 0.02f, 0.02f}));
    const element_set set = prepare_elements(m, {});  // widths from the file: no --width needed
    EXPECT_NEAR(total_area(set.types), 0.015 + 0.01 + 0.02, 1e-7);
    write_file(path, header + "0 0 0 0.02\n0 0 1 0\n0 0 2 0.01\n1 0 0 0.02\n1 0 1 0.02\n3 0 1 2\n2 3 4\n");
    try {
        prepare_elements(read_ply(path), {});
        ADD_FAILURE() << "a zero width accepted";
    } catch (const error& e) {
        EXPECT_STREQ(e.what(), "strand 0 has a width of 0 at point 1 (widths must be finite and > 0)");
    }
    write_file(path, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
                     "element strand 0\nproperty list uchar uint vertex_indices\nend_header\n0 0 0\n");
    try {
        read_ply(path);
        ADD_FAILURE() << "a file of no strands accepted";
    } catch (const error& e) {
        EXPECT_EQ(std::string(e.what()), path + ": no elements found: the file has no faces and no strands");
    }
}

TEST(StrandField, TheSameBladesAsStrands) {
    field_params params;
    params.blades = 500;
    params.length = 5;
    const mesh polygons = generate_field(params);
    const strand_input strands = generate_field_strands(params);
    ASSERT_EQ(strands.sizes, std::vector<uint32_t>(500, 3));
    ASSERT_EQ(strands.positions.size(), 1500u);
    for (size_t i = 0; i < 500; ++i) {
        const vec3f* blade = &polygons.positions[5 * i];
        const vec3f root = (blade[0] + blade[1]) * 0.5f, middle = (blade[2] + blade[3]) * 0.5f;
        EXPECT_LT(length(strands.positions[3 * i] - root), 1e-5f) << i;
        EXPECT_LT(length(strands.positions[3 * i + 1] - middle), 1e-5f) << i;
        EXPECT_EQ(length(strands.positions[3 * i + 2] - blade[4]), 0) << i;
        EXPECT_EQ(strands.colors[3 * i].x, polygons.colors[5 * i].x) << i;  // the same green at the root
        EXPECT_GT(strands.widths[3 * i], strands.widths[3 * i + 1]);
        EXPECT_GT(strands.widths[3 * i + 2], 0);
    }
    prepare_params prepare;
    prepare.strand_type = "grass";
    const element_set set = prepare_strands(strands, prepare);
    EXPECT_EQ(set.elements.size(), 500u);
    EXPECT_TRUE(set.elements[0].strand());
    // About the polygon blades' area: the strand's widths follow the blade's.
    prepare.mode = scale_mode::width;
    const double polygon_area = total_area(prepare_elements(polygons, prepare).types);
    EXPECT_NEAR(total_area(set.types) / polygon_area, 1.0, 0.03);
}
