// Element finding, statistics and reordering on tiny meshes with exact answers.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "sprune/elements.h"
#include "sprune/mesh.h"
#include "test_util.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

void expect_near_vec(vec3f a, vec3f b, float tolerance) {
    EXPECT_NEAR(a.x, b.x, tolerance);
    EXPECT_NEAR(a.y, b.y, tolerance);
    EXPECT_NEAR(a.z, b.z, tolerance);
}

void add_face(mesh& m, std::vector<uint32_t> indices) {
    m.face_sizes.push_back(static_cast<uint32_t>(indices.size()));
    m.face_indices.insert(m.face_indices.end(), indices.begin(), indices.end());
}

// An axis-aligned w x h rectangle in the z = 0 plane at (x, y), as one quad.
void add_rectangle(mesh& m, float x, float y, float w, float h) {
    const uint32_t base = static_cast<uint32_t>(m.positions.size());
    m.positions.insert(m.positions.end(),
                       {{x, y, 0}, {x + w, y, 0}, {x + w, y + h, 0}, {x, y + h, 0}});
    add_face(m, {base, base + 1, base + 2, base + 3});
}

find_params with_mode(scale_mode mode) {
    find_params params;
    params.mode = mode;
    return params;
}

// Every element owns [first, first + count) and the ranges follow each other.
void expect_contiguous(const element_set& set) {
    uint32_t next_vertex = 0, next_face = 0;
    for (const element_record& e : set.elements) {
        EXPECT_EQ(e.first_vertex, next_vertex);
        EXPECT_EQ(e.first_face, next_face);
        for (uint32_t i = 0; i < e.face_count; ++i)
            for (uint32_t v : set.faces[e.first_face + i].v) {
                EXPECT_GE(v, e.first_vertex);
                EXPECT_LT(v, e.first_vertex + e.vertex_count);
            }
        next_vertex += e.vertex_count;
        next_face += e.face_count;
    }
    EXPECT_EQ(next_vertex, set.vertices.size());
    EXPECT_EQ(next_face, set.faces.size());
}

}  // namespace

TEST(ScaleMode, NamesRoundTrip) {
    for (scale_mode mode : {scale_mode::uniform, scale_mode::width, scale_mode::automatic})
        EXPECT_EQ(parse_scale_mode(to_string(mode)), mode);
    EXPECT_STREQ(to_string(scale_mode::automatic), "auto");
    EXPECT_EQ(error_message([] { parse_scale_mode("wide"); }),
              "scale mode must be auto, width or uniform (got 'wide')");
}

TEST(FindElements, QuadsSharingAVertexAreOneElement) {
    mesh m;
    m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {2, 1, 0}, {2, 2, 0}, {1, 2, 0}};
    add_face(m, {0, 1, 2, 3});
    add_face(m, {2, 4, 5, 6});  // shares vertex 2 only
    const element_set set = find_elements(m, {});
    ASSERT_EQ(set.elements.size(), 1u);
    EXPECT_EQ(set.elements[0].vertex_count, 7u);
    EXPECT_EQ(set.elements[0].face_count, 2u);
    EXPECT_EQ(set.types.size(), 1u);
    EXPECT_EQ(set.types[0].name, "leaf");
    EXPECT_EQ(set.types[0].count, 1u);
    expect_contiguous(set);
}

TEST(FindElements, DisjointQuadsAreTwoElementsInOrderOfFirstFace) {
    mesh m;
    add_rectangle(m, 0, 0, 1, 1);  // face 0: element A
    add_rectangle(m, 5, 0, 1, 1);  // face 1: element B
    m.positions.push_back({0, 2, 0});
    add_face(m, {3, 2, 8});  // face 2: joins A
    const element_set set = find_elements(m, {});
    ASSERT_EQ(set.elements.size(), 2u);
    EXPECT_EQ(set.elements[0].face_count, 2u);
    EXPECT_EQ(set.elements[0].vertex_count, 5u);
    EXPECT_EQ(set.elements[1].face_count, 1u);
    EXPECT_EQ(set.elements[1].vertex_count, 4u);
    expect_contiguous(set);
    // Vertices in order of first use; the triangle repeats its third index.
    EXPECT_EQ(set.faces[0].v[0], 0u);
    EXPECT_EQ(set.faces[1].v[0], 3u);
    EXPECT_EQ(set.faces[1].v[1], 2u);
    EXPECT_EQ(set.faces[1].v[2], 4u);
    EXPECT_TRUE(set.faces[1].is_triangle());
    EXPECT_EQ(set.vertices[4].position.y, 2.0f);
    EXPECT_EQ(set.vertices[5].position.x, 5.0f);  // element B starts here
    EXPECT_FALSE(set.faces[2].is_triangle());
}

TEST(FindElements, WeldMergesWithinToleranceOnly) {
    // Two unit quads side by side whose shared edge is duplicated, 1e-4 apart.
    mesh m;
    add_rectangle(m, 0, 0, 1, 1);
    add_rectangle(m, 1.0001f, 0, 1, 1);
    EXPECT_EQ(find_elements(m, {}).elements.size(), 2u);

    find_params loose;
    loose.weld = 1e-3;
    const element_set welded = find_elements(m, loose);
    ASSERT_EQ(welded.elements.size(), 1u);
    EXPECT_EQ(welded.elements[0].vertex_count, 6u);  // 8 corners, 2 pairs merged
    expect_contiguous(welded);

    find_params tight;
    tight.weld = 1e-5;
    EXPECT_EQ(find_elements(m, tight).elements.size(), 2u);
}

TEST(FindElements, WeldFindsNeighboursAcrossCellBorders) {
    // With weld 0.5 the grid's cells are 1 wide: 0.9 and 1.1 lie in
    // different cells but 0.2 apart, as do -0.1 and 0.1 across zero, on every
    // axis; 1.7 is 0.6 from 1.1 and must stay separate.
    for (int axis = 0; axis < 3; ++axis) {
        auto at = [axis](float t, float u) {
            vec3f p{u, u, u};
            (axis == 0 ? p.x : axis == 1 ? p.y : p.z) = t;
            return p;
        };
        mesh m;
        m.positions = {at(0.9f, 0),   at(0.9f, -3), at(0.9f, -6),  // triangle A
                       at(1.1f, 0),   at(1.1f, 3),  at(1.1f, 6),   // B: joins A
                       at(1.7f, 0),   at(4, 9),     at(5, 9),      // C: alone
                       at(-0.1f, 20), at(-2, 20),   at(-3, 23),    // D
                       at(0.1f, 20),  at(2, 20),    at(3, 23)};    // E: joins D
        for (uint32_t t = 0; t < 5; ++t) add_face(m, {3 * t, 3 * t + 1, 3 * t + 2});
        find_params params;
        params.weld = 0.5;
        const element_set set = find_elements(m, params);
        ASSERT_EQ(set.elements.size(), 3u) << "axis " << axis;
        EXPECT_EQ(set.elements[0].vertex_count, 5u);
        EXPECT_EQ(set.elements[1].vertex_count, 3u);
        EXPECT_EQ(set.elements[2].vertex_count, 5u);
        // The merged vertex is the earlier one.
        EXPECT_EQ(component(set.vertices[0].position, axis), 0.9f);
    }
}

TEST(FindElements, WeldDoesNotChainBeyondTolerance) {
    // 0, 0.4, 0.8 with weld 0.5: 0.4 joins 0; 0.8 is 0.8 from the
    // representative 0 and stays its own vertex, though 0.4 from 0.4.
    mesh m;
    m.positions = {{0, 0, 0},   {0, 1, 0},    {-1, 0, 0},   {0.4f, 0, 0}, {0.4f, -1, 0},
                   {-1, -1, 0}, {0.8f, 0, 0}, {0.8f, 6, 0}, {3, 5, 0}};
    add_face(m, {0, 1, 2});
    add_face(m, {3, 4, 5});
    add_face(m, {6, 7, 8});
    find_params params;
    params.weld = 0.5;
    const element_set set = find_elements(m, params);
    ASSERT_EQ(set.elements.size(), 2u);
    EXPECT_EQ(set.elements[0].vertex_count, 5u);
    EXPECT_EQ(set.elements[1].vertex_count, 3u);
}

TEST(FindElements, PolygonsAreFanSplit) {
    mesh m;
    m.positions = {{0, 0, 0}, {2, 0, 0}, {3, 1, 0}, {1, 2, 0}, {-1, 1, 0}, {-1, 0.5f, 0}};
    add_face(m, {0, 1, 2, 3, 4});     // pentagon: a quad and a triangle
    add_face(m, {0, 1, 2, 3, 4, 5});  // hexagon: two quads
    const element_set set = find_elements(m, {});
    ASSERT_EQ(set.faces.size(), 4u);
    auto same = [](const face& f, std::vector<uint32_t> v) {
        return f.v[0] == v[0] && f.v[1] == v[1] && f.v[2] == v[2] && f.v[3] == v[3];
    };
    EXPECT_TRUE(same(set.faces[0], {0, 1, 2, 3}));
    EXPECT_TRUE(same(set.faces[1], {0, 3, 4, 4}));
    EXPECT_TRUE(same(set.faces[2], {0, 1, 2, 3}));
    EXPECT_TRUE(same(set.faces[3], {0, 3, 4, 5}));
    // Fan splitting keeps the area of these convex polygons: the pentagon's
    // shoelace area is 5, the hexagon's 5.25.
    EXPECT_NEAR(set.elements[0].area, 5.0f + 5.25f, 1e-5f);
}

TEST(ElementStats, RectangleLeaf) {
    mesh m;
    add_rectangle(m, 0, 0, 1, 0.2f);
    for (scale_mode mode : {scale_mode::width, scale_mode::automatic}) {
        const element_set set = find_elements(m, with_mode(mode));
        const element_record& e = set.elements[0];
        EXPECT_NEAR(e.area, 0.2f, 1e-7f);
        expect_near_vec(e.pivot, {0.5f, 0.1f, 0}, 1e-7f);
        expect_near_vec(e.axis, {1, 0, 0}, 1e-6f);  // along the length
        EXPECT_EQ(set.types[0].mode, mode);
        EXPECT_EQ(e.kind, element_kind::polygon);
    }
    const element_set uniform = find_elements(m, with_mode(scale_mode::uniform));
    expect_near_vec(uniform.elements[0].axis, {0, 0, 0}, 0);
}

TEST(ElementStats, KiteLeaf) {
    // Diagonals 1 (along x) and 0.2 crossing at x = 0.25: area 0.1, the two
    // halves' centroids average to x = 1.25 / 3.
    mesh m;
    m.positions = {{0, 0, 0}, {0.25f, -0.1f, 0}, {1, 0, 0}, {0.25f, 0.1f, 0}};
    add_face(m, {0, 1, 2, 3});
    const element_set set = find_elements(m, with_mode(scale_mode::automatic));
    const element_record& e = set.elements[0];
    EXPECT_NEAR(e.area, 0.1f, 1e-7f);
    expect_near_vec(e.pivot, {1.25f / 3, 0, 0}, 1e-7f);
    expect_near_vec(e.axis, {1, 0, 0}, 1e-6f);
}

TEST(ElementStats, SquareIsUniformUnderAutoButHasAnAxisUnderWidth) {
    mesh m;
    add_rectangle(m, 0, 0, 1, 1);
    const element_set automatic = find_elements(m, with_mode(scale_mode::automatic));
    expect_near_vec(automatic.elements[0].axis, {0, 0, 0}, 0);
    const element_set width = find_elements(m, with_mode(scale_mode::width));
    EXPECT_NEAR(length(width.elements[0].axis), 1.0f, 1e-6f);
    EXPECT_NEAR(width.elements[0].axis.z, 0.0f, 1e-6f);  // in the square's plane
}

TEST(ElementStats, DiagonalAxisIsUnitAndDeterministic) {
    // A 1 x 0.1 rectangle rotated 45 degrees about z, and mirrored copies:
    // the axis is +-(1,1,0)/sqrt2 with its largest component positive.
    mesh m;
    const float c = std::sqrt(0.5f);
    m.positions = {{0, 0, 0}, {c, c, 0}, {c - 0.1f * c, c + 0.1f * c, 0}, {-0.1f * c, 0.1f * c, 0}};
    add_face(m, {0, 1, 2, 3});
    const element_set set = find_elements(m, with_mode(scale_mode::automatic));
    expect_near_vec(set.elements[0].axis, {c, c, 0}, 1e-5f);
}

TEST(ElementStats, ZeroAreaElementPivotsOnVertexMean) {
    mesh m;
    m.positions = {{0, 0, 0}, {1, 0, 0}, {3, 0, 0}};
    add_face(m, {0, 1, 2});  // degenerate but kept
    const element_set set = find_elements(m, {});
    ASSERT_EQ(set.elements.size(), 1u);
    EXPECT_EQ(set.elements[0].area, 0.0f);
    expect_near_vec(set.elements[0].pivot, {4.0f / 3, 0, 0}, 1e-6f);
}

TEST(ElementColours, VertexColoursThenFaceColoursThenGrey) {
    mesh m;
    add_rectangle(m, 0, 0, 1, 1);
    const element_set grey = find_elements(m, {});
    for (const vertex& v : grey.vertices) expect_near_vec(v.color, {0.5f, 0.5f, 0.5f}, 0);

    m.face_colors = {{0.1f, 0.2f, 0.3f}};
    const element_set from_faces = find_elements(m, {});
    for (const vertex& v : from_faces.vertices) expect_near_vec(v.color, {0.1f, 0.2f, 0.3f}, 0);

    m.colors = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
    const element_set from_vertices = find_elements(m, {});
    expect_near_vec(from_vertices.vertices[1].color, {0, 1, 0}, 0);
    expect_near_vec(element_color(from_vertices, from_vertices.elements[0]), {0.5f, 0.5f, 0.5f},
                    1e-7f);
}

TEST(ElementColours, SharedVertexIsDuplicatedPerFaceColour) {
    // Two triangles sharing an edge, red (area 0.5) and blue (area 1).
    mesh m;
    m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 1, 0}};
    add_face(m, {0, 1, 2});
    add_face(m, {0, 2, 3});
    m.face_colors = {{1, 0, 0}, {0, 0, 1}};
    const element_set set = find_elements(m, {});
    ASSERT_EQ(set.elements.size(), 1u);
    EXPECT_EQ(set.elements[0].vertex_count, 6u);  // vertices 0 and 2 twice, 1 and 3 once
    for (uint32_t k = 0; k < 3; ++k) {
        expect_near_vec(set.vertices[set.faces[0].v[k]].color, {1, 0, 0}, 0);
        expect_near_vec(set.vertices[set.faces[1].v[k]].color, {0, 0, 1}, 0);
    }
    expect_near_vec(element_color(set, set.elements[0]), {1.0f / 3, 0, 2.0f / 3}, 1e-6f);
    expect_contiguous(set);
}

TEST(ElementStats, TypeStatisticsAreAreaWeighted) {
    mesh m;
    add_rectangle(m, 0, 0, 1, 1);  // area 1, red
    add_rectangle(m, 5, 0, 3, 1);  // area 3, blue
    m.colors = {{1, 0, 0}, {1, 0, 0}, {1, 0, 0}, {1, 0, 0},
                {0, 0, 1}, {0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
    find_params params;
    params.type = "grass";
    const element_set set = find_elements(m, params);
    const element_type& type = set.types[0];
    EXPECT_EQ(type.name, "grass");
    EXPECT_EQ(type.count, 2u);
    EXPECT_DOUBLE_EQ(type.total_area, 4.0);
    EXPECT_DOUBLE_EQ(type.mean_area, 2.0);
    expect_near_vec(type.mean_color, {0.25f, 0, 0.75f}, 1e-7f);
}

TEST(ElementSet, NormalsTravelAndBoundsCoverEverything) {
    mesh m;
    add_rectangle(m, -1, 2, 1, 1);
    add_rectangle(m, 4, -3, 1, 0.5f);
    m.normals.assign(8, {0, 0, 1});
    m.normals[5] = {0, 1, 0};
    const element_set set = find_elements(m, {});
    ASSERT_EQ(set.normals.size(), 8u);
    expect_near_vec(set.normals[5], {0, 1, 0}, 0);
    const bounds3f box = set.bounds();
    expect_near_vec(box.lo, {-1, -3, 0}, 0);
    expect_near_vec(box.hi, {5, 3, 0}, 0);
    EXPECT_TRUE(element_set{}.bounds().empty());
}

TEST(ElementSet, ReorderMovesGeometryWithElements) {
    mesh m;
    add_rectangle(m, 0, 0, 1, 1);
    m.positions.push_back({0, 2, 0});
    add_face(m, {3, 2, 4});        // element 0: 5 vertices, 2 faces
    add_rectangle(m, 5, 0, 2, 1);  // element 1
    add_rectangle(m, 9, 0, 1, 3);  // element 2
    m.normals.assign(m.positions.size(), {0, 0, 1});
    const element_set set = find_elements(m, {});
    ASSERT_EQ(set.elements.size(), 3u);
    const std::vector<uint32_t> order = {2, 0, 1};
    const element_set moved = reorder(set, order);
    ASSERT_EQ(moved.elements.size(), 3u);
    expect_contiguous(moved);
    EXPECT_EQ(moved.normals.size(), moved.vertices.size());
    for (size_t i = 0; i < order.size(); ++i) {
        const element_record& before = set.elements[order[i]];
        const element_record& after = moved.elements[i];
        EXPECT_EQ(after.vertex_count, before.vertex_count);
        EXPECT_EQ(after.face_count, before.face_count);
        EXPECT_EQ(after.area, before.area);
        expect_near_vec(after.pivot, before.pivot, 0);
        for (uint32_t f = 0; f < before.face_count; ++f)
            for (int k = 0; k < 4; ++k) {
                const vec3f a = set.vertices[set.faces[before.first_face + f].v[k]].position;
                const vec3f b = moved.vertices[moved.faces[after.first_face + f].v[k]].position;
                expect_near_vec(a, b, 0);
            }
    }
    EXPECT_EQ(moved.vertices[0].position.x, 9.0f);
    // Reordering twice with the inverse gives back the original layout.
    const std::vector<uint32_t> inverse = {1, 2, 0};
    const element_set back = reorder(moved, inverse);
    for (size_t i = 0; i < set.vertices.size(); ++i)
        expect_near_vec(back.vertices[i].position, set.vertices[i].position, 0);
    EXPECT_EQ(error_message([&] {
                  reorder(set, std::vector<uint32_t>{0, 0, 1});
              }),
              "reorder: order is not a permutation of the elements");
    EXPECT_EQ(error_message([&] {
                  reorder(set, std::vector<uint32_t>{0, 1});
              }),
              "reorder: order has 2 entries for 3 elements");
    // The identity changes nothing.
    const std::vector<uint32_t> identity = {0, 1, 2};
    const element_set same = reorder(set, identity);
    for (size_t i = 0; i < set.faces.size(); ++i)
        for (int k = 0; k < 4; ++k) EXPECT_EQ(same.faces[i].v[k], set.faces[i].v[k]);
}

TEST(ElementSet, UpdateStatsRecomputesFromGeometry) {
    mesh m;
    add_rectangle(m, 0, 0, 1, 1);
    element_set set = find_elements(m, {});
    for (vertex& v : set.vertices) v.position = v.position * 2.0f;
    update_element_stats(set);
    EXPECT_NEAR(set.elements[0].area, 4.0f, 1e-6f);
    expect_near_vec(set.elements[0].pivot, {1, 1, 0}, 1e-6f);
    EXPECT_DOUBLE_EQ(set.types[0].total_area, 4.0);
    set.elements[0].type = 3;
    EXPECT_EQ(error_message([&] { update_element_stats(set); }),
              "element has type 3, but there are only 1 types");
}

TEST(FindElementsErrors, RejectsBadMeshes) {
    mesh empty;
    empty.positions = {{0, 0, 0}};
    EXPECT_EQ(error_message([&] { find_elements(empty, {}); }),
              "no elements found: the mesh has no faces");
    mesh out_of_range;
    out_of_range.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    add_face(out_of_range, {0, 1, 3});
    EXPECT_EQ(error_message([&] { find_elements(out_of_range, {}); }),
              "mesh face index 3 is out of range (3 vertices)");
    mesh two_corners;
    two_corners.positions = {{0, 0, 0}, {1, 0, 0}};
    add_face(two_corners, {0, 1});
    EXPECT_EQ(error_message([&] { find_elements(two_corners, {}); }),
              "mesh face 0 has 2 vertices (at least 3 needed)");
    mesh fine;
    add_rectangle(fine, 0, 0, 1, 1);
    find_params long_name;
    long_name.type = std::string(32, 'x');
    EXPECT_EQ(error_message([&] { find_elements(fine, long_name); }),
              "element type name '" + long_name.type + "' is longer than 31 bytes");
    find_params negative_weld;
    negative_weld.weld = -1;
    EXPECT_EQ(error_message([&] { find_elements(fine, negative_weld); }),
              "weld distance must be finite and non-negative");
}
