// PLY reader and writer: exact round trips on tiny meshes, every encoding,
// skipped properties and elements, and every kind of bad input.
#include <gtest/gtest.h>
#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "sprune/elements.h"
#include "sprune/mesh.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace sprune;
using namespace sprune::testing;

namespace {

std::string read_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Binary data builder in either byte order.
struct bytes {
    std::string data;
    bool big = false;
    template <class T>
    bytes& put(T value) {
        char raw[sizeof(T)];
        std::memcpy(raw, &value, sizeof(T));
        if (big != (std::endian::native == std::endian::big)) std::reverse(raw, raw + sizeof(T));
        data.append(raw, sizeof(T));
        return *this;
    }
};

void expect_same_vec(vec3f a, vec3f b) {
    EXPECT_EQ(a.x, b.x);
    EXPECT_EQ(a.y, b.y);
    EXPECT_EQ(a.z, b.z);
}

const char* ascii_quad =
    "ply\n"
    "format ascii 1.0\n"
    "comment a unit quad\n"
    "element vertex 4\n"
    "property float x\n"
    "property float y\n"
    "property float z\n"
    "property uchar red\n"
    "property uchar green\n"
    "property uchar blue\n"
    "element face 1\n"
    "property list uchar int vertex_indices\n"
    "end_header\n"
    "0 0 0 255 0 0\n"
    "1 0 0 0 255 0\n"
    "1 1 0.5 0 0 255\n"
    "0 1 -2.25 128 128 128\n"
    "4 0 1 2 3\n";

}  // namespace

TEST(Ply, ReadsAscii) {
    const std::string path = test_dir() + "/quad.ply";
    write_file(path, ascii_quad);
    const mesh m = read_ply(path);
    ASSERT_EQ(m.positions.size(), 4u);
    expect_same_vec(m.positions[2], {1, 1, 0.5f});
    expect_same_vec(m.positions[3], {0, 1, -2.25f});
    ASSERT_EQ(m.colors.size(), 4u);
    expect_same_vec(m.colors[0], {1, 0, 0});
    expect_same_vec(m.colors[3],
                    {srgb8_to_linear(128), srgb8_to_linear(128), srgb8_to_linear(128)});
    EXPECT_TRUE(m.normals.empty());
    EXPECT_TRUE(m.face_colors.empty());
    EXPECT_EQ(m.face_sizes, (std::vector<uint32_t>{4}));
    EXPECT_EQ(m.face_indices, (std::vector<uint32_t>{0, 1, 2, 3}));
}

TEST(Ply, BinaryRoundTripIsExact) {
    const std::string dir = test_dir();
    mesh m;
    m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {2, 0.125f, -3.5f}};
    m.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0.6f, 0.8f}, {0, 0, -1}, {1, 0, 0}};
    // Colours that are exact 8-bit sRGB codes survive the round trip exactly.
    for (int code : {0, 17, 128, 200, 255})
        m.colors.push_back({srgb8_to_linear(uint8_t(code)), srgb8_to_linear(uint8_t(255 - code)),
                            srgb8_to_linear(64)});
    m.face_sizes = {4, 3};
    m.face_indices = {0, 1, 2, 3, 1, 4, 2};
    m.face_colors = {{srgb8_to_linear(10), 0, 1}, {1, srgb8_to_linear(99), 0}};
    write_ply(dir + "/out.ply", m);
    const mesh back = read_ply(dir + "/out.ply");
    ASSERT_EQ(back.positions.size(), m.positions.size());
    for (size_t i = 0; i < m.positions.size(); ++i) {
        expect_same_vec(back.positions[i], m.positions[i]);
        expect_same_vec(back.normals[i], m.normals[i]);
        expect_same_vec(back.colors[i], m.colors[i]);
    }
    EXPECT_EQ(back.face_sizes, m.face_sizes);
    EXPECT_EQ(back.face_indices, m.face_indices);
    ASSERT_EQ(back.face_colors.size(), 2u);
    expect_same_vec(back.face_colors[0], m.face_colors[0]);
    expect_same_vec(back.face_colors[1], m.face_colors[1]);
    // The header is the documented one.
    const std::string text = read_file(dir + "/out.ply");
    EXPECT_NE(text.find("format binary_little_endian 1.0\n"), std::string::npos);
    EXPECT_NE(text.find("property list uchar uint vertex_indices\n"), std::string::npos);
    EXPECT_NE(text.find("property uchar red\n"), std::string::npos);
    // Nothing but the output is left in the folder (no temporary file).
    size_t entries = 0;
    for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir)) ++entries;
    EXPECT_EQ(entries, 1u);
}

TEST(Ply, AsciiThroughBinaryRoundTrip) {
    const std::string dir = test_dir();
    write_file(dir + "/in.ply", ascii_quad);
    const mesh first = read_ply(dir + "/in.ply");
    write_ply(dir + "/out.ply", first);
    write_ply(dir + "/out.ply", first);  // overwriting an existing file works too
    const mesh second = read_ply(dir + "/out.ply");
    ASSERT_EQ(second.positions.size(), first.positions.size());
    for (size_t i = 0; i < first.positions.size(); ++i) {
        expect_same_vec(second.positions[i], first.positions[i]);
        expect_same_vec(second.colors[i], first.colors[i]);
    }
    EXPECT_EQ(second.face_indices, first.face_indices);
    EXPECT_TRUE(second.normals.empty());
}

// A face or strand of more than 255 vertices does not fit a uchar count: the
// writer counts that element's lists with a uint, and the reader takes it back.
TEST(Ply, LongFacesAndStrandsRoundTrip) {
    const std::string dir = test_dir();
    mesh m;
    for (uint32_t i = 0; i < 300; ++i) {
        const float a = 6.2831853f * float(i) / 300.0f;
        m.positions.push_back({std::cos(a), std::sin(a), 0.0f});
        m.face_indices.push_back(i);
        m.line_indices.push_back(i);
    }
    m.face_sizes = {300};
    m.line_sizes = {300};
    m.widths.assign(300, 0.01f);
    write_ply(dir + "/long.ply", m);
    const std::string text = read_file(dir + "/long.ply");
    EXPECT_NE(text.find("element face 1\nproperty list uint uint vertex_indices\n"), std::string::npos);
    EXPECT_NE(text.find("element strand 1\nproperty list uint uint vertex_indices\n"), std::string::npos);
    const mesh back = read_ply(dir + "/long.ply");
    EXPECT_EQ(back.face_sizes, m.face_sizes);
    EXPECT_EQ(back.face_indices, m.face_indices);
    EXPECT_EQ(back.line_sizes, m.line_sizes);
    EXPECT_EQ(back.line_indices, m.line_indices);
    EXPECT_EQ(back.widths, m.widths);
}

TEST(Ply, ReadsFaceColours) {
    const std::string path = test_dir() + "/faces.ply";
    write_file(path,
               "ply\nformat ascii 1.0\n"
               "element vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
               "element face 2\nproperty list uchar uint vertex_index\n"
               "property uchar red\nproperty uchar green\nproperty uchar blue\n"
               "end_header\n"
               "0 0 0\n1 0 0\n1 1 0\n0 1 0\n"
               "3 0 1 2 255 0 0\n"
               "3 0 2 3 0 128 255\n");
    const mesh m = read_ply(path);
    EXPECT_TRUE(m.colors.empty());
    ASSERT_EQ(m.face_colors.size(), 2u);
    expect_same_vec(m.face_colors[0], {1, 0, 0});
    expect_same_vec(m.face_colors[1], {0, srgb8_to_linear(128), 1});
    EXPECT_EQ(m.face_indices, (std::vector<uint32_t>{0, 1, 2, 0, 2, 3}));
}

TEST(Ply, FloatColoursAreLinear) {
    const std::string path = test_dir() + "/float.ply";
    write_file(path,
               "ply\nformat ascii 1.0\n"
               "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
               "property float red\nproperty float green\nproperty float blue\n"
               "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
               "0 0 0 0.25 0.5 0.75\n1 0 0 0 0 0\n0 1 0 1 1 1\n3 0 1 2\n");
    const mesh m = read_ply(path);
    expect_same_vec(m.colors[0], {0.25f, 0.5f, 0.75f});
    expect_same_vec(m.colors[2], {1, 1, 1});
}

TEST(Ply, ReadsBigEndian) {
    const std::string path = test_dir() + "/big.ply";
    bytes body{.data = {}, .big = true};
    const double coordinates[4][3] = {{0, 0, 0}, {1.5, 0, 0}, {1.5, 2, 0}, {0, 2, -1}};
    for (const auto& p : coordinates) body.put(p[0]).put(p[1]).put(p[2]).put(uint16_t(7));
    body.put(uint8_t(4)).put(int32_t(0)).put(int32_t(1)).put(int32_t(2)).put(int32_t(3));
    write_file(path,
               "ply\nformat binary_big_endian 1.0\n"
               "element vertex 4\nproperty double x\nproperty double y\nproperty double z\n"
               "property ushort flags\n"
               "element face 1\nproperty list uchar int vertex_indices\nend_header\n" +
                   body.data);
    const mesh m = read_ply(path);
    ASSERT_EQ(m.positions.size(), 4u);
    expect_same_vec(m.positions[1], {1.5f, 0, 0});
    expect_same_vec(m.positions[3], {0, 2, -1});
    EXPECT_EQ(m.face_indices, (std::vector<uint32_t>{0, 1, 2, 3}));
}

TEST(Ply, SkipsUnknownPropertiesAndElementsBinary) {
    const std::string path = test_dir() + "/extra.ply";
    bytes body;
    // element info (before the vertices): one entry with a list.
    body.put(uint8_t(2)).put(int16_t(5)).put(int16_t(6)).put(float(9));
    for (int i = 0; i < 3; ++i) {
        body.put(uint8_t(i));  // uchar id
        body.put(float(i)).put(float(2 * i)).put(float(-i));
        body.put(uint16_t(3)).put(double(1)).put(double(2)).put(double(3));  // list ushort double
        body.put(uint8_t(255)).put(uint8_t(0)).put(uint8_t(0)).put(uint8_t(77));  // rgb + alpha
    }
    body.put(uint32_t(3)).put(uint16_t(0)).put(uint16_t(1)).put(uint16_t(2));  // uint count, ushort
    body.put(int8_t(-1));                                                      // char flag
    body.put(int32_t(0)).put(int32_t(2)).put(uint8_t(1));                      // one edge
    write_file(path,
               "ply\nformat binary_little_endian 1.0\n"
               "element info 1\nproperty list uchar short codes\nproperty float weight\n"
               "element vertex 3\nproperty uchar id\n"
               "property float x\nproperty float y\nproperty float z\n"
               "property list ushort double extra\n"
               "property uchar red\nproperty uchar green\nproperty uchar blue\n"
               "property uchar alpha\n"
               "element face 1\nproperty list uint ushort vertex_indices\nproperty char flag\n"
               "element edge 1\nproperty int vertex1\nproperty int vertex2\nproperty uchar crease\n"
               "end_header\n" +
                   body.data);
    const mesh m = read_ply(path);
    ASSERT_EQ(m.positions.size(), 3u);
    expect_same_vec(m.positions[2], {2, 4, -2});
    expect_same_vec(m.colors[1], {1, 0, 0});
    EXPECT_EQ(m.face_indices, (std::vector<uint32_t>{0, 1, 2}));
}

TEST(Ply, SkipsUnknownPropertiesAndElementsAscii) {
    const std::string path = test_dir() + "/extra.ply";
    write_file(path,
               "ply\r\nformat ascii 1.0\r\n"
               "element vertex 3\r\nproperty float confidence\r\n"
               "property float x\r\nproperty float y\r\nproperty float z\r\n"
               "property list uchar int neighbours\r\n"
               "element face 1\r\nproperty uchar flag\r\nproperty list uchar int vertex_indices\r\n"
               "property list uchar float texcoord\r\n"
               "element material 2\r\nproperty list uchar uchar name\r\n"
               "end_header\r\n"
               "0.9 0 0 0 2 1 2\r\n"
               "0.8 1 0 0 0\r\n"
               "0.7 0 1 +1e0 1 0\r\n"
               "7 3 0 1 2 6 0 0 1 0 0 1\r\n"
               "2 65 66\r\n3 67 68 69\r\n");
    const mesh m = read_ply(path);
    ASSERT_EQ(m.positions.size(), 3u);
    expect_same_vec(m.positions[2], {0, 1, 1});
    EXPECT_EQ(m.face_indices, (std::vector<uint32_t>{0, 1, 2}));
}

// --- bad input ------------------------------------------------------------

TEST(PlyErrors, MissingFile) {
    const std::string path = test_dir() + "/absent.ply";
    const std::string message = error_message([&] { read_ply(path); });
    EXPECT_NE(message.find(path + ": cannot open"), std::string::npos) << message;
}

TEST(PlyErrors, NotAMesh) {
    const std::string path = test_dir() + "/notes.ply";
    write_file(path, "Dear diary, today I pruned a tree.\nIt was nice.\n");
    const std::string message = error_message([&] { read_ply(path); });
    EXPECT_EQ(message, path + ": not a PLY file (it does not start with 'ply')");
}

TEST(PlyErrors, TruncatedBinaryAtSeveralPlaces) {
    const std::string dir = test_dir();
    mesh m;
    m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    m.colors.assign(4, {1, 1, 1});
    m.face_sizes = {4, 3};
    m.face_indices = {0, 1, 2, 3, 0, 2, 3};
    write_ply(dir + "/whole.ply", m);
    const std::string whole = read_file(dir + "/whole.ply");
    const size_t header_end = whole.find("end_header\n") + 11;
    ASSERT_NE(header_end, std::string::npos + 11);
    const size_t vertex_bytes = 4 * 15;
    const size_t cuts[] = {0,                              // empty file
                           10,                             // inside the header
                           header_end - 3,                 // inside "end_header"
                           header_end,                     // no data at all
                           header_end + 7,                 // inside the first vertex
                           header_end + vertex_bytes,      // after the vertices
                           header_end + vertex_bytes + 3,  // inside the first face
                           whole.size() - 1};              // one byte short
    for (size_t cut : cuts) {
        const std::string path = dir + "/cut" + std::to_string(cut) + ".ply";
        write_file(path, whole.substr(0, cut));
        const std::string message = error_message([&] { read_ply(path); });
        EXPECT_EQ(message.rfind(path + ":", 0), 0u) << "cut at " << cut << ": " << message;
    }
    // Every other cut, byte by byte, is refused the same way.
    for (size_t cut = 0; cut < whole.size(); ++cut) {
        const std::string path = dir + "/every.ply";
        write_file(path, whole.substr(0, cut));
        const std::string message = error_message([&] { read_ply(path); });
        EXPECT_EQ(message.rfind(path + ":", 0), 0u) << "cut at " << cut << ": " << message;
    }
    // A cut inside the data says what was being read.
    const std::string path = dir + "/cut" + std::to_string(whole.size() - 1) + ".ply";
    EXPECT_EQ(error_message([&] { read_ply(path); }),
              path + ": truncated: the file ends in face 1 of 2");
}

TEST(PlyErrors, NanCoordinateAsciiNamesTheLine) {
    const std::string path = test_dir() + "/nan.ply";
    write_file(path,
               "ply\nformat ascii 1.0\n"
               "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
               "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
               "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n");
    EXPECT_EQ(error_message([&] { read_ply(path); }),
              path + ":11: vertex 1 has a non-finite coordinate");
}

TEST(PlyErrors, InfiniteCoordinateBinary) {
    const std::string path = test_dir() + "/inf.ply";
    bytes body;
    body.put(0.0f).put(0.0f).put(0.0f);
    body.put(1.0f).put(0.0f).put(0.0f);
    body.put(0.0f).put(INFINITY).put(0.0f);
    body.put(uint8_t(3)).put(uint32_t(0)).put(uint32_t(1)).put(uint32_t(2));
    write_file(path,
               "ply\nformat binary_little_endian 1.0\n"
               "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
               "element face 1\nproperty list uchar uint vertex_indices\nend_header\n" +
                   body.data);
    EXPECT_EQ(error_message([&] { read_ply(path); }),
              path + ": vertex 2 has a non-finite coordinate");
}

TEST(PlyErrors, IndexOutOfRange) {
    const std::string path = test_dir() + "/range.ply";
    write_file(path,
               "ply\nformat ascii 1.0\n"
               "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
               "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
               "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
    EXPECT_EQ(error_message([&] { read_ply(path); }),
              path + ": face 0 references vertex 3, but there are only 3 vertices");
    write_file(path,
               "ply\nformat ascii 1.0\n"
               "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
               "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
               "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n");
    EXPECT_EQ(error_message([&] { read_ply(path); }),
              path + ":13: face 0 has an invalid vertex index -1");
}

TEST(PlyErrors, CountsLargerThanTheFileAreRefusedBeforeAllocating) {
    const std::string dir = test_dir();
    // Binary: 4 billion faces in a file of a few bytes. Allocating them
    // would throw std::bad_alloc (or succeed and take 16 GB) instead.
    bytes body;
    body.put(0.0f).put(0.0f).put(0.0f);
    body.put(uint8_t(3)).put(uint32_t(0)).put(uint32_t(0)).put(uint32_t(0));
    write_file(dir + "/huge.ply",
               "ply\nformat binary_little_endian 1.0\n"
               "element vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
               "element face 4000000000\nproperty list uchar uint vertex_indices\nend_header\n" +
                   body.data);
    EXPECT_EQ(error_message([&] { read_ply(dir + "/huge.ply"); }),
              dir +
                  "/huge.ply:7: element 'face' claims 4000000000 entries, more than the file "
                  "can hold");
    // ASCII, and a vertex count beyond any memory.
    write_file(dir + "/huge_ascii.ply",
               "ply\nformat ascii 1.0\n"
               "element vertex 18000000000000000000\nproperty float x\nproperty float y\n"
               "property float z\nelement face 0\nproperty list uchar int vertex_indices\n"
               "end_header\n0 0 0\n");
    EXPECT_EQ(error_message([&] { read_ply(dir + "/huge_ascii.ply"); }),
              dir +
                  "/huge_ascii.ply:3: element 'vertex' claims 18000000000000000000 entries, "
                  "more than the file can hold");
}

TEST(PlyErrors, MeshWithNoFaces) {
    const std::string path = test_dir() + "/points.ply";
    write_file(path,
               "ply\nformat ascii 1.0\n"
               "element vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
               "end_header\n0 0 0\n1 1 1\n");
    EXPECT_EQ(error_message([&] { read_ply(path); }),
              path + ": no elements found: the mesh has no faces");
}

TEST(PlyErrors, MalformedHeaderAndValues) {
    const std::string dir = test_dir();
    write_file(dir + "/type.ply",
               "ply\nformat ascii 1.0\nelement vertex 1\nproperty quaternion x\nend_header\n");
    EXPECT_EQ(error_message([&] { read_ply(dir + "/type.ply"); }),
              dir + "/type.ply:4: unknown property type 'quaternion'");
    write_file(dir + "/word.ply",
               "ply\nformat ascii 1.0\n"
               "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
               "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
               "0 0 0\n1 0 0\n0 one 0\n3 0 1 2\n");
    EXPECT_EQ(error_message([&] { read_ply(dir + "/word.ply"); }),
              dir + "/word.ply:12: expected a number in vertex 2, found 'one'");
    write_file(dir + "/noxyz.ply",
               "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n");
    EXPECT_EQ(error_message([&] { read_ply(dir + "/noxyz.ply"); }),
              dir + "/noxyz.ply:3: vertex element lacks x, y or z");
    write_file(dir + "/short.ply",
               "ply\nformat ascii 1.0\n"
               "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
               "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
               "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1\n");
    EXPECT_EQ(error_message([&] { read_ply(dir + "/short.ply"); }),
              dir + "/short.ply:14: unexpected end of file in face 1 of 2");
}

TEST(PlyErrors, WriteFailureNamesTheFileAndLeavesNothing) {
    const std::string dir = test_dir();
    mesh m;
    m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    m.face_sizes = {3};
    m.face_indices = {0, 1, 2};
    const std::string path = dir + "/missing-folder/out.ply";
    const std::string message = error_message([&] { write_ply(path, m); });
    EXPECT_EQ(message.rfind(path + ": cannot create a temporary file", 0), 0u) << message;
    // Renaming onto a folder fails after the data is written: the temporary
    // file must be removed.
    fs::create_directories(dir + "/occupied");
    write_file(dir + "/occupied/keep", "x");
    const std::string onto = dir + "/occupied";
    EXPECT_EQ(error_message([&] { write_ply(onto, m); }).rfind(onto + ": cannot replace", 0), 0u);
    size_t entries = 0;
    for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir)) ++entries;
    EXPECT_EQ(entries, 1u);  // only "occupied"
    // A mesh that does not hold together is refused.
    m.face_indices = {0, 1, 5};
    EXPECT_EQ(error_message([&] { write_ply(dir + "/bad.ply", m); }).rfind(dir + "/bad.ply: ", 0),
              0u);
}
