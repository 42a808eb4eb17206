// OBJ reader (over tinyobjloader) and read_mesh's dispatch by extension.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "sprune/mesh.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace sprune;
using namespace sprune::testing;

namespace {

void expect_same_vec(vec3f a, vec3f b) {
    EXPECT_EQ(a.x, b.x);
    EXPECT_EQ(a.y, b.y);
    EXPECT_EQ(a.z, b.z);
}

}  // namespace

TEST(Obj, QuadsStayQuads) {
    const std::string path = test_dir() + "/mixed.obj";
    write_file(path,
               "# two quads and a triangle\n"
               "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\n"
               "f 1 2 3 4\nf 2 5 6 3\nf 1 3 4\n");
    const mesh m = read_obj(path);
    ASSERT_EQ(m.positions.size(), 6u);
    expect_same_vec(m.positions[5], {2, 1, 0});
    EXPECT_EQ(m.face_sizes, (std::vector<uint32_t>{4, 4, 3}));
    EXPECT_EQ(m.face_indices, (std::vector<uint32_t>{0, 1, 2, 3, 1, 4, 5, 2, 0, 2, 3}));
    EXPECT_TRUE(m.colors.empty());  // no colours in the file: none invented
    EXPECT_TRUE(m.normals.empty());
    EXPECT_TRUE(m.face_colors.empty());
}

// sRGB-encoded, as Blender 3.4's OBJ importer reads them (tests/blender).
TEST(Obj, ReadsVertexColoursAsSrgb) {
    const std::string path = test_dir() + "/colours.obj";
    write_file(path,
               "v 0 0 0 1 0 0\nv 1 0 0 0 0.5 0\nv 0 1 0 0.25 0.25 1\n"
               "f 1 2 3\n");
    const mesh m = read_obj(path);
    ASSERT_EQ(m.colors.size(), 3u);
    expect_same_vec(m.colors[0], {1, 0, 0});
    expect_same_vec(m.colors[1], {0, srgb_to_linear(0.5f), 0});
    EXPECT_NEAR(m.colors[1].y, 0.214041f, 1e-6f);  // the sRGB curve's value at 0.5
    expect_same_vec(m.colors[2], {srgb_to_linear(0.25f), srgb_to_linear(0.25f), 1});
}

TEST(Obj, NormalsFromTheFirstCornerThatNamesThem) {
    const std::string path = test_dir() + "/normals.obj";
    write_file(path,
               "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
               "vn 0 0 1\nvn 0 0 -1\n"
               "f 1//1 2//1 3//1\n"
               "f 2//2 4//2 3//2\n");
    const mesh m = read_obj(path);
    ASSERT_EQ(m.normals.size(), 4u);
    expect_same_vec(m.normals[1], {0, 0, 1});  // first named by face 1
    expect_same_vec(m.normals[3], {0, 0, -1});
}

// "vn" on some faces only: the vertices no face gives a normal get their
// faces' (area-weighted, unit), not (0, 0, 0).
TEST(Obj, MissingNormalsAreComputedFromTheFaces) {
    const std::string path = test_dir() + "/some-normals.obj";
    write_file(path,
               "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 0 0\nv 5 0 1\nv 5 1 0\nv 5 1 1\n"
               "vn 0 0 1\n"
               "f 1//1 2//1 3//1\n"
               "f 4 5 7 6\n");
    const mesh m = read_obj(path);
    ASSERT_EQ(m.normals.size(), 7u);
    for (int v = 0; v < 3; ++v) expect_same_vec(m.normals[size_t(v)], {0, 0, 1});
    for (int v = 3; v < 7; ++v) expect_same_vec(m.normals[size_t(v)], {-1, 0, 0});  // the quad in x = 5
}

TEST(Obj, MaterialDiffuseBecomesFaceColour) {
    const std::string dir = test_dir();
    write_file(dir + "/leaf.mtl",
               "newmtl green\nKd 0.1 0.6 0.2\n"
               "newmtl brown\nKd 0.4 0.25 0.1\n");
    write_file(dir + "/leaf.obj",
               "mtllib leaf.mtl\n"
               "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 5 0 0\nv 6 0 0\nv 5 1 0\n"
               "usemtl green\nf 1 2 3 4\n"
               "usemtl brown\nf 5 6 7\n");
    const mesh m = read_obj(dir + "/leaf.obj");
    ASSERT_EQ(m.face_colors.size(), 2u);
    expect_same_vec(m.face_colors[0], {0.1f, 0.6f, 0.2f});
    expect_same_vec(m.face_colors[1], {0.4f, 0.25f, 0.1f});
    EXPECT_EQ(m.face_sizes, (std::vector<uint32_t>{4, 3}));
}

TEST(ObjErrors, MissingFile) {
    const std::string path = test_dir() + "/absent.obj";
    EXPECT_EQ(error_message([&] { read_obj(path); }).rfind(path + ": cannot open", 0), 0u);
}

TEST(ObjErrors, NotAMesh) {
    const std::string path = test_dir() + "/notes.obj";
    write_file(path, "Dear diary, today I pruned a tree.\nIt was nice.\n");
    EXPECT_EQ(error_message([&] { read_obj(path); }), path + ": not an OBJ mesh (no vertices)");
}

TEST(ObjErrors, NanCoordinateNamesTheLine) {
    const std::string path = test_dir() + "/nan.obj";
    write_file(path, "# header\nv 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n");
    EXPECT_EQ(error_message([&] { read_obj(path); }),
              path + ":4: vertex 3 has a non-finite coordinate");
    write_file(path, "v 0 0 0\nv 1 1e999 0\nv 0 1 0\nf 1 2 3\n");
    EXPECT_EQ(error_message([&] { read_obj(path); }),
              path + ":2: vertex 2 has a non-finite coordinate");
}

TEST(ObjErrors, IndexOutOfRange) {
    const std::string path = test_dir() + "/range.obj";
    write_file(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
    EXPECT_EQ(error_message([&] { read_obj(path); }),
              path + ": face 1 references a vertex that does not exist (3 vertices)");
}

TEST(ObjErrors, MeshWithNoFaces) {
    const std::string path = test_dir() + "/points.obj";
    write_file(path, "v 0 0 0\nv 1 0 0\n");
    EXPECT_EQ(error_message([&] { read_obj(path); }),
              path + ": no elements found: the mesh has no faces and no lines");
}

TEST(ReadMesh, DispatchesByExtensionIgnoringCase) {
    const std::string dir = test_dir();
    write_file(dir + "/tri.OBJ", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    EXPECT_EQ(read_mesh(dir + "/tri.OBJ").face_sizes, (std::vector<uint32_t>{3}));
    write_file(dir + "/tri.Ply",
               "ply\nformat ascii 1.0\n"
               "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
               "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
               "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    EXPECT_EQ(read_mesh(dir + "/tri.Ply").face_indices, (std::vector<uint32_t>{0, 1, 2}));
    EXPECT_EQ(error_message([&] { read_mesh(dir + "/tri.stl"); }),
              dir + "/tri.stl: unsupported mesh format '.stl' (expected .ply, .obj, .gltf or .glb)");
    EXPECT_EQ(error_message([&] { read_mesh(dir + "/noextension"); }),
              dir + "/noextension: unsupported mesh format '' (expected .ply, .obj, .gltf or .glb)");
}
