// glTF reader and writer, the OBJ writer, write_mesh's dispatch, and
// `sprune prune -o` in every format.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_util.h"
#include "sprune/mesh.h"
#include "sprune/pipeline.h"
#include "sprune/prune.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace sprune;
using namespace sprune::testing;
using nlohmann::json;

namespace {

// Two groups: a quad and a triangle in "leaf", a pentagon in "petal", no
// vertex shared between groups (so every writer keeps every vertex once).
mesh sample_mesh() {
    mesh m;
    m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {2, 0, 0},
                   {5, 0, 1}, {6, 0, 1}, {6.5f, 1, 1}, {5.5f, 2, 1}, {4.5f, 1, 1}};
    for (size_t i = 0; i < m.positions.size(); ++i) {
        m.colors.push_back({0.05f * float(i), 1 - 0.07f * float(i), 0.5f});
        m.normals.push_back({0, 0, 1});
    }
    m.face_sizes = {4, 3, 5};
    m.face_indices = {0, 1, 2, 3, 1, 4, 2, 5, 6, 7, 8, 9};
    m.face_groups = {0, 0, 1};
    m.group_names = {"leaf", "petal"};
    return m;
}

// A corner of a triangle, after fan-splitting every polygon as the glTF
// writer does: what survives any of the formats.
struct corner {
    vec3f position, color, normal;
    uint32_t group;
};

std::vector<corner> fan_corners(const mesh& m) {
    std::vector<corner> out;
    size_t first = 0;
    for (size_t f = 0; f < m.face_count(); ++f) {
        for (uint32_t k = 1; k + 1 < m.face_sizes[f]; ++k)
            for (uint32_t c : {0u, k, k + 1}) {
                const uint32_t v = m.face_indices[first + c];
                out.push_back({m.positions[v], m.colors.empty() ? vec3f{} : m.colors[v],
                               m.normals.empty() ? vec3f{} : m.normals[v],
                               m.face_groups.empty() ? 0 : m.face_groups[f]});
            }
        first += m.face_sizes[f];
    }
    return out;
}

void expect_near(vec3f a, vec3f b, float tolerance, const std::string& what) {
    EXPECT_NEAR(a.x, b.x, tolerance) << what;
    EXPECT_NEAR(a.y, b.y, tolerance) << what;
    EXPECT_NEAR(a.z, b.z, tolerance) << what;
}

// Written then read back: the same triangles, corner by corner, in order.
void expect_round_trip(const std::string& path, float color_tolerance) {
    const mesh original = sample_mesh();
    write_mesh(path, original);
    const mesh back = read_mesh(path);
    EXPECT_EQ(back.group_names, original.group_names) << path;
    const std::vector<corner> want = fan_corners(original), got = fan_corners(back);
    ASSERT_EQ(got.size(), want.size()) << path;
    for (size_t i = 0; i < want.size(); ++i) {
        const std::string what = path + " corner " + std::to_string(i);
        expect_near(got[i].position, want[i].position, 0, what);  // float32 exactly
        expect_near(got[i].color, want[i].color, color_tolerance, what);
        expect_near(got[i].normal, want[i].normal, 1e-6f, what);
        EXPECT_EQ(got[i].group, want[i].group) << what;
    }
}

std::string base64(const std::vector<unsigned char>& bytes) {
    static const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    for (size_t i = 0; i < bytes.size(); i += 3) {
        uint32_t n = uint32_t(bytes[i]) << 16;
        if (i + 1 < bytes.size()) n |= uint32_t(bytes[i + 1]) << 8;
        if (i + 2 < bytes.size()) n |= bytes[i + 2];
        out += digits[(n >> 18) & 63];
        out += digits[(n >> 12) & 63];
        out += i + 1 < bytes.size() ? digits[(n >> 6) & 63] : '=';
        out += i + 2 < bytes.size() ? digits[n & 63] : '=';
    }
    return out;
}

template <class T>
void append(std::vector<unsigned char>& bytes, std::initializer_list<T> values) {
    for (T v : values) {
        const size_t at = bytes.size();
        bytes.resize(at + sizeof(T));
        std::memcpy(bytes.data() + at, &v, sizeof(T));
    }
}

// A hand-made glTF: one triangle (three float positions at offset 0), the
// given extra bytes after them in the same buffer, and JSON to edit.
struct gltf_builder {
    std::vector<unsigned char> bytes;
    json doc;

    gltf_builder() {
        append<float>(bytes, {0, 0, 0, 1, 0, 0, 0, 1, 0});
        doc = {{"asset", {{"version", "2.0"}}},
               {"scenes", {{{"nodes", {0}}}}},
               {"scene", 0},
               {"nodes", {{{"mesh", 0}}}},
               {"meshes", {{{"name", "tri"},
                            {"primitives", {{{"attributes", {{"POSITION", 0}}}}}}}}},
               {"bufferViews", {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 36}}}},
               {"accessors",
                {{{"bufferView", 0}, {"componentType", 5126}, {"count", 3}, {"type", "VEC3"}}}}};
    }
    // Appends values as a new buffer view and accessor; returns its index.
    template <class T>
    int add(std::initializer_list<T> values, int component_type, const std::string& type,
            size_t count, bool normalized = false) {
        while (bytes.size() % 4) bytes.push_back(0);
        const size_t offset = bytes.size();
        append<T>(bytes, values);
        doc["bufferViews"].push_back(
            {{"buffer", 0}, {"byteOffset", offset}, {"byteLength", bytes.size() - offset}});
        json accessor = {{"bufferView", doc["bufferViews"].size() - 1},
                         {"componentType", component_type},
                         {"count", count},
                         {"type", type}};
        if (normalized) accessor["normalized"] = true;
        doc["accessors"].push_back(accessor);
        return int(doc["accessors"].size() - 1);
    }
    json& primitive() { return doc["meshes"][0]["primitives"][0]; }
    std::string write(const std::string& path) {
        doc["buffers"] = {{{"byteLength", bytes.size()},
                           {"uri", "data:application/octet-stream;base64," + base64(bytes)}}};
        write_file(path, doc.dump());
        return path;
    }
};

}  // namespace

TEST(MeshFormats, RoundTripsWithinSprune) {
    const std::string dir = test_dir();
    // OBJ: colours as 6-decimal sRGB; PLY: 8-bit sRGB codes (half a step
    // is at most 0.5/255 * the largest slope of the sRGB decoding, 1/12.92
    // near black ... 2.4/1.055 near white); glTF: float32, exact.
    expect_round_trip(dir + "/m.glb", 0);
    expect_round_trip(dir + "/m.gltf", 0);
    expect_round_trip(dir + "/m.obj", 1e-5f);
    const std::string ply = dir + "/m.ply";
    write_mesh(ply, sample_mesh());
    const mesh back = read_mesh(ply);
    const mesh original = sample_mesh();
    ASSERT_EQ(back.positions.size(), original.positions.size());
    for (size_t i = 0; i < back.positions.size(); ++i) {
        expect_near(back.positions[i], original.positions[i], 0, "ply");
        expect_near(back.colors[i], original.colors[i], 0.5f / 255 * 2.4f / 1.055f, "ply");
    }
    EXPECT_EQ(back.face_indices, original.face_indices);
}

TEST(MeshFormats, ObjWritesColouredVerticesAndGroups) {
    const std::string path = test_dir() + "/m.obj";
    mesh m = sample_mesh();
    m.normals.clear();
    m.face_groups = {1, 0, 1};  // groups interleaved: the writer makes one run of each
    write_obj(path, m);
    const std::string text = slurp(path);
    EXPECT_NE(text.find("\nv 0 0 0 0.000000 1.000000 0.735357\n"), std::string::npos) << text;
    EXPECT_NE(text.find("\ng leaf\nf 2 5 3\n"), std::string::npos) << text;
    EXPECT_NE(text.find("\ng petal\nf 1 2 3 4\nf 6 7 8 9 10\n"), std::string::npos) << text;
    const mesh back = read_obj(path);
    EXPECT_EQ(back.group_names, (std::vector<std::string>{"leaf", "petal"}));
    EXPECT_EQ(back.face_groups, (std::vector<uint32_t>{0, 1, 1}));
    EXPECT_EQ(back.face_sizes, (std::vector<uint32_t>{3, 4, 5}));
}

// Type names OBJ's `g` cannot hold as they are (prepare --type takes any
// name): white space becomes '_', an empty name a numbered one.
TEST(MeshFormats, ObjGroupNamesMadeOneWord) {
    const std::string path = test_dir() + "/names.obj";
    mesh m = sample_mesh();
    m.group_names = {"my leaf\nx", ""};
    write_obj(path, m);
    const std::string text = slurp(path);
    EXPECT_NE(text.find("\ng my_leaf_x\n"), std::string::npos) << text;
    EXPECT_NE(text.find("\ng group1\n"), std::string::npos) << text;
    EXPECT_EQ(read_obj(path).group_names, (std::vector<std::string>{"my_leaf_x", "group1"}));
}

// A mirroring node transform keeps faces counter-clockwise about their
// normals: the corners are swapped as glTF asks.
TEST(Gltf, MirroredNodesKeepTheWinding) {
    const std::string dir = test_dir();
    mesh m;
    m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    m.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
    m.face_sizes = {3};
    m.face_indices = {0, 1, 2};
    write_mesh(dir + "/tri.gltf", m);
    nlohmann::json doc = nlohmann::json::parse(slurp(dir + "/tri.gltf"));
    doc["nodes"][0]["scale"] = {-1, 1, 1};
    write_file(dir + "/mirror.gltf", doc.dump());
    const mesh back = read_gltf(dir + "/mirror.gltf");
    ASSERT_EQ(back.face_indices.size(), 3u);
    const vec3f a = back.positions[back.face_indices[0]], b = back.positions[back.face_indices[1]],
                c = back.positions[back.face_indices[2]];
    const vec3f e1 = b - a, e2 = c - a;
    const float geometric_z = e1.x * e2.y - e1.y * e2.x;  // z of the face's cross product
    EXPECT_GT(geometric_z * back.normals[0].z, 0) << "face winds against its normal";
}

// Every writer runs the same checks (check_faces and friends in mesh.h):
// a mesh that does not hold together gets the same message from each, and
// nothing is written.
TEST(MeshFormats, EveryWriterRefusesTheSameBrokenMeshes) {
    const std::string dir = test_dir();
    struct broken {
        void (*edit)(mesh&);
        const char* message;
    };
    const broken cases[] = {
        {[](mesh& m) { m.face_sizes[1] = 2, m.face_sizes[0] = 5; }, "face 1 has 2 vertices ("},
        {[](mesh& m) { m.face_indices.pop_back(); }, "face sizes add up to 12 indices but the mesh has 11"},
        {[](mesh& m) { m.face_indices[3] = 10; }, "index 10 out of range (10 vertices)"},
        {[](mesh& m) { m.colors.pop_back(); }, "mesh has 9 colours for 10 vertices"},
        {[](mesh& m) { m.face_groups[2] = 2; }, "face 2 names group 2 of 2"},
    };
    for (const char* ext : {".ply", ".obj", ".glb", ".gltf"}) {
        for (const broken& b : cases) {
            mesh m = sample_mesh();
            b.edit(m);
            const std::string path = dir + "/m" + ext;
            // PLY writes no groups, so a bad group is no error there.
            if (std::string(ext) == ".ply" && std::string(b.message).starts_with("face 2 names")) {
                EXPECT_NO_THROW(write_mesh(path, m));
                fs::remove(path);
                continue;
            }
            const std::string message = error_message([&] { write_mesh(path, m); });
            EXPECT_EQ(message.rfind(path + ": cannot write: " + b.message, 0), 0u) << ext << ": " << message;
            EXPECT_TRUE(fs::is_empty(dir)) << ext << ": " << b.message;
        }
    }
    mesh wide = sample_mesh();  // more corners than a uchar counts: PLY counts them in a uint
    wide.face_sizes = {256};
    wide.face_indices.assign(256, 0);
    wide.face_groups.clear();
    wide.face_colors.clear();
    write_ply(dir + "/w.ply", wide);
    EXPECT_EQ(read_ply(dir + "/w.ply").face_sizes, wide.face_sizes);
}

TEST(MeshFormats, WriteMeshRefusesUnknownExtensions) {
    const std::string dir = test_dir();
    EXPECT_EQ(error_message([&] { write_mesh(dir + "/m.stl", sample_mesh()); }),
              dir + "/m.stl: cannot write mesh format '.stl' (expected .ply, .obj, .glb or .gltf)");
    EXPECT_FALSE(fs::exists(dir + "/m.stl"));
    write_mesh(dir + "/UPPER.GLB", sample_mesh());  // case-insensitive
    EXPECT_EQ(read_mesh(dir + "/UPPER.GLB").face_count(), 6u);  // 2 + 1 + 3 triangles
    std::vector<std::string> files;  // the one file, no temporary left behind
    for (const auto& entry : fs::directory_iterator(dir)) files.push_back(entry.path().filename());
    EXPECT_EQ(files, (std::vector<std::string>{"UPPER.GLB"}));
}

TEST(Gltf, ColourVariantsTimesBaseColourFactor) {
    const std::string dir = test_dir();
    struct variant {
        const char* name;
        int (*add)(gltf_builder&);
        vec3f expected[3];
    };
    const variant variants[] = {
        {"float vec3",
         [](gltf_builder& b) {
             return b.add<float>({1, 0.5f, 0, 0.25f, 0.25f, 0.25f, 0, 0, 1}, 5126, "VEC3", 3);
         },
         {{1, 0.5f, 0}, {0.25f, 0.25f, 0.25f}, {0, 0, 1}}},
        {"float vec4 (alpha dropped)",
         [](gltf_builder& b) {
             return b.add<float>({1, 0.5f, 0, 0.1f, 0.25f, 0.25f, 0.25f, 0.2f, 0, 0, 1, 0.3f}, 5126,
                                 "VEC4", 3);
         },
         {{1, 0.5f, 0}, {0.25f, 0.25f, 0.25f}, {0, 0, 1}}},
        {"unorm8 vec4",
         [](gltf_builder& b) {
             return b.add<uint8_t>({255, 51, 0, 255, 0, 102, 0, 255, 0, 0, 255, 255}, 5121, "VEC4",
                                   3, true);
         },
         {{1, 0.2f, 0}, {0, 0.4f, 0}, {0, 0, 1}}},
        {"unorm16 vec3",
         [](gltf_builder& b) {
             return b.add<uint16_t>({65535, 0, 13107, 0, 65535, 0, 0, 0, 65535, 0, 0}, 5123,
                                    "VEC3", 3, true);
         },
         {{1, 0, 0.2f}, {0, 1, 0}, {0, 0, 1}}},
    };
    for (const variant& v : variants) {
        for (bool with_factor : {false, true}) {
            gltf_builder b;
            b.primitive()["attributes"]["COLOR_0"] = v.add(b);
            const vec3f factor = with_factor ? vec3f{0.5f, 1, 0.25f} : vec3f{1, 1, 1};
            if (with_factor) {
                b.doc["materials"] = {
                    {{"pbrMetallicRoughness", {{"baseColorFactor", {0.5, 1, 0.25, 1}}}}}};
                b.primitive()["material"] = 0;
            }
            const mesh m = read_gltf(b.write(dir + "/c.gltf"));
            ASSERT_EQ(m.colors.size(), 3u) << v.name;
            for (int i = 0; i < 3; ++i) {
                const vec3f e = v.expected[i];
                expect_near(m.colors[size_t(i)], {e.x * factor.x, e.y * factor.y, e.z * factor.z},
                            1e-6f, std::string(v.name) + (with_factor ? " with factor" : ""));
            }
        }
    }
}

TEST(Gltf, BaseColourFactorAloneColoursEveryVertex) {
    const std::string dir = test_dir();
    gltf_builder b;
    b.doc["materials"] = {{{"pbrMetallicRoughness", {{"baseColorFactor", {0.2, 0.4, 0.6, 1}}}}}};
    b.primitive()["material"] = 0;
    const mesh m = read_gltf(b.write(dir + "/f.gltf"));
    ASSERT_EQ(m.colors.size(), 3u);
    for (const vec3f& c : m.colors) expect_near(c, {0.2f, 0.4f, 0.6f}, 1e-7f, "factor");

    gltf_builder plain;  // neither COLOR_0 nor a material: no colours invented
    EXPECT_TRUE(read_gltf(plain.write(dir + "/plain.gltf")).colors.empty());
}

TEST(Gltf, NodeTransformsAndIndexTypes) {
    const std::string dir = test_dir();
    for (int component : {5121, 5123, 5125}) {
        gltf_builder b;
        int indices = component == 5121   ? b.add<uint8_t>({2, 1, 0}, component, "SCALAR", 3)
                      : component == 5123 ? b.add<uint16_t>({2, 1, 0}, component, "SCALAR", 3)
                                          : b.add<uint32_t>({2, 1, 0}, component, "SCALAR", 3);
        b.primitive()["indices"] = indices;
        // Parent: translate (10, 0, 0); child: rotate 90 degrees about z, scale 2.
        b.doc["nodes"] = {{{"children", {1}}, {"translation", {10, 0, 0}}},
                          {{"mesh", 0}, {"rotation", {0, 0, 0.70710678, 0.70710678}}, {"scale", {2, 2, 2}}}};
        const mesh m = read_gltf(b.write(dir + "/t.gltf"));
        EXPECT_EQ(m.face_indices, (std::vector<uint32_t>{2, 1, 0})) << component;
        ASSERT_EQ(m.positions.size(), 3u);
        expect_near(m.positions[0], {10, 0, 0}, 1e-5f, "origin");
        expect_near(m.positions[1], {10, 2, 0}, 1e-5f, "x axis becomes y");
        expect_near(m.positions[2], {8, 0, 0}, 1e-5f, "y axis becomes -x");
        EXPECT_EQ(m.group_names, (std::vector<std::string>{"tri"}));
    }
    gltf_builder b;  // a matrix: mirror x
    b.doc["nodes"][0]["matrix"] = {-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 3, 1};
    const mesh m = read_gltf(b.write(dir + "/m.gltf"));
    expect_near(m.positions[1], {-1, 0, 3}, 1e-6f, "matrix");
}

// NORMAL on one primitive of two: that one's kept, the other's computed
// from its triangle (rather than every normal dropped).
TEST(Gltf, MissingNormalsAreComputedFromTheFaces) {
    gltf_builder b;
    const int normals = b.add<float>({0, 0, 1, 0, 0, 1, 0, 0, 1}, 5126, "VEC3", 3);
    const int mirrored = b.add<float>({0, 0, 5, 0, 1, 5, 1, 0, 5}, 5126, "VEC3", 3);  // z = 5, wound clockwise
    b.primitive()["attributes"]["NORMAL"] = normals;
    b.doc["meshes"][0]["primitives"].push_back({{"attributes", {{"POSITION", mirrored}}}});
    const mesh m = read_gltf(b.write(test_dir() + "/some-normals.gltf"));
    ASSERT_EQ(m.positions.size(), 6u);
    ASSERT_EQ(m.normals.size(), 6u);
    for (size_t v = 0; v < 3; ++v) expect_near(m.normals[v], {0, 0, 1}, 0, "given");
    for (size_t v = 3; v < 6; ++v) expect_near(m.normals[v], {0, 0, -1}, 0, "computed");
}

TEST(Gltf, StripsFansAndSkippedModes) {
    const std::string dir = test_dir();
    gltf_builder b;
    b.bytes.clear();
    append<float>(b.bytes, {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0});
    b.doc["bufferViews"][0]["byteLength"] = 48;
    b.doc["accessors"][0]["count"] = 4;
    b.primitive()["mode"] = 5;  // strip of 4: two triangles, the second flipped back
    b.doc["meshes"][0]["primitives"].push_back({{"attributes", {{"POSITION", 0}}}, {"mode", 1}});
    mesh m = read_gltf(b.write(dir + "/s.gltf"));
    EXPECT_EQ(m.face_indices, (std::vector<uint32_t>{0, 1, 2, 2, 1, 3}));  // lines skipped
    b.primitive()["mode"] = 6;  // fan of 4
    m = read_gltf(b.write(dir + "/f.gltf"));
    EXPECT_EQ(m.face_indices, (std::vector<uint32_t>{0, 1, 2, 0, 2, 3}));
    b.primitive()["mode"] = 0;  // only points and a line loop: nothing to prune
    b.doc["meshes"][0]["primitives"][1]["mode"] = 2;
    EXPECT_NE(error_message([&] { read_gltf(b.write(dir + "/p.gltf")); })
                  .find("no elements found: the glTF scene has no triangles and no lines"),
              std::string::npos);
}

// Five points: a strand of 3 (0-2) and one of 2 (3-4), widths at each.
gltf_builder strand_builder() {
    gltf_builder b;
    b.bytes.clear();
    append<float>(b.bytes, {0, 0, 0, 0, 0, 1, 0, 0.1f, 2, 1, 0, 0, 1, 0, 1});
    b.doc["bufferViews"][0]["byteLength"] = 60;
    b.doc["accessors"][0]["count"] = 5;
    const int widths = b.add<float>({0.02f, 0.01f, 0.01f, 0.03f, 0.02f}, 5126, "SCALAR", 5);
    const int colours = b.add<float>({1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 0, 0, 1, 1}, 5126, "VEC3", 5);
    b.primitive() = {{"attributes", {{"POSITION", 0}, {"_WIDTH", widths}, {"COLOR_0", colours}}}};
    return b;
}

TEST(Gltf, LineStripsAndLinesBecomeStrands) {
    const std::string dir = test_dir();
    gltf_builder b = strand_builder();
    json strip = b.primitive();
    strip["mode"] = 3;
    strip["indices"] = b.add<uint16_t>({0, 1, 2}, 5123, "SCALAR", 3);
    json lines = b.primitive();
    lines["mode"] = 1;
    lines["indices"] = b.add<uint16_t>({3, 4}, 5123, "SCALAR", 2);
    b.doc["meshes"][0]["primitives"] = {strip, lines};
    b.doc["nodes"][0]["scale"] = {2, 2, 2};
    const mesh m = read_gltf(b.write(dir + "/hair.gltf"));
    EXPECT_EQ(m.face_count(), 0u);
    EXPECT_EQ(m.line_sizes, (std::vector<uint32_t>{3, 2}));
    EXPECT_EQ(m.line_indices, (std::vector<uint32_t>{0, 1, 2, 8, 9}));  // each primitive its own vertices
    ASSERT_EQ(m.widths.size(), 10u);
    EXPECT_FLOAT_EQ(m.widths[1], 0.02f);  // times the node's scale
    EXPECT_FLOAT_EQ(m.widths[8], 0.06f);
    EXPECT_FLOAT_EQ(m.positions[2].y, 0.2f);
    EXPECT_FLOAT_EQ(m.positions[2].z, 4);
    EXPECT_EQ(m.colors[9].x, 0);
    EXPECT_EQ(m.colors[9].z, 1);
    const element_set set = prepare_elements(m, {});
    ASSERT_EQ(set.elements.size(), 2u);
    EXPECT_NEAR(total_area(set.types), 4 * (0.015 + 0.01 * std::sqrt(1.01)) + 4 * 0.025, 1e-6);

    // LINES segments chain while each starts where the last ended.
    b.doc["meshes"][0]["primitives"] = json::array({lines});
    b.doc["meshes"][0]["primitives"][0]["indices"] = b.add<uint32_t>({0, 1, 1, 2, 3, 4}, 5125, "SCALAR", 6);
    EXPECT_EQ(read_gltf(b.write(dir + "/segments.gltf")).line_sizes, (std::vector<uint32_t>{3, 2}));
}

TEST(Gltf, BadStrandsRefused) {
    const std::string dir = test_dir();
    auto refusal = [&](gltf_builder& b, bool prepare = false) {
        const std::string path = b.write(dir + "/bad.gltf");
        return error_message([&] {
            const mesh m = read_gltf(path);
            if (prepare) prepare_elements(m, {});
        });
    };
    gltf_builder b = strand_builder();
    b.primitive()["mode"] = 1;
    b.primitive()["indices"] = b.add<uint16_t>({0, 1, 2}, 5123, "SCALAR", 3);
    EXPECT_NE(refusal(b).find("3 indices for LINES, not a multiple of 2"), std::string::npos);
    b.primitive()["mode"] = 3;
    b.primitive()["indices"] = b.add<uint16_t>({4}, 5123, "SCALAR", 1);
    EXPECT_EQ(refusal(b, true), "strand 0 has 1 point (a linear strand needs 2 to 64)");
    std::vector<uint16_t> long_strip(65);
    for (size_t i = 0; i < long_strip.size(); ++i) long_strip[i] = uint16_t(i % 5);
    b.primitive()["indices"] = b.add<uint16_t>({}, 5123, "SCALAR", 65);
    for (uint16_t v : long_strip) append<uint16_t>(b.bytes, {v});
    b.doc["bufferViews"].back()["byteLength"] = 130;
    EXPECT_EQ(refusal(b, true), "strand 0 has 65 points (a linear strand needs 2 to 64)");
    b = strand_builder();
    b.primitive()["mode"] = 3;
    b.primitive()["attributes"]["_WIDTH"] = b.add<float>({0.02f, 0, 0.01f, 0.03f, 0.02f}, 5126, "SCALAR", 5);
    EXPECT_EQ(refusal(b, true), "strand 0 has a width of 0 at point 1 (widths must be finite and > 0)");
    json bare = b.primitive();
    bare["attributes"].erase("_WIDTH");
    b.doc["meshes"][0]["primitives"].push_back(bare);
    EXPECT_NE(refusal(b).find("primitive 1: has no _WIDTH and an earlier line primitive has"), std::string::npos);
    b.doc["meshes"][0]["primitives"] = json::array({bare});
    EXPECT_EQ(refusal(b, true), "the strands have no widths: give --width");
    b.primitive()["attributes"]["_WIDTH"] = b.add<uint16_t>({1, 2, 3, 4, 5}, 5123, "SCALAR", 5);
    EXPECT_NE(refusal(b).find("_WIDTH (accessor"), std::string::npos);
}

TEST(Gltf, MalformedFilesRefused) {
    const std::string dir = test_dir();
    struct bad {
        const char* name;
        void (*edit)(gltf_builder&);
        const char* message;
    };
    const bad cases[] = {
        {"accessor past its view", [](gltf_builder& b) { b.doc["accessors"][0]["count"] = 4; },
         "4 values do not fit in buffer view 0 (36 bytes)"},
        {"offset past its view", [](gltf_builder& b) { b.doc["accessors"][0]["byteOffset"] = 4; },
         "do not fit in buffer view 0"},
        {"huge count", [](gltf_builder& b) { b.doc["accessors"][0]["count"] = 4294967295u; },
         "do not fit in buffer view 0"},
        {"view past its buffer",
         [](gltf_builder& b) { b.doc["bufferViews"][0]["byteLength"] = 4000; },
         "lies outside its buffer"},
        {"index out of range",
         [](gltf_builder& b) {
             b.primitive()["indices"] = b.add<uint16_t>({0, 1, 3}, 5123, "SCALAR", 3);
         },
         "index 3 out of range (3 vertices)"},
        {"indices not a multiple of 3",
         [](gltf_builder& b) {
             b.primitive()["indices"] = b.add<uint16_t>({0, 1, 2, 0}, 5123, "SCALAR", 4);
         },
         "4 indices for TRIANGLES, not a multiple of 3"},
        {"missing accessor", [](gltf_builder& b) { b.primitive()["attributes"]["POSITION"] = 7; },
         "names accessor 7, which does not exist"},
        {"quantised positions",
         [](gltf_builder& b) { b.doc["accessors"][0]["componentType"] = 5123; },
         "unsupported component type 5123"},
        {"sparse accessor",
         [](gltf_builder& b) {
             b.doc["accessors"][0]["sparse"] = {
                 {"count", 1},
                 {"indices", {{"bufferView", 0}, {"componentType", 5125}}},
                 {"values", {{"bufferView", 0}}}};
         },
         "is sparse, which sprune does not read"},
        {"compressed geometry",
         [](gltf_builder& b) { b.doc["extensionsRequired"] = {"KHR_draco_mesh_compression"}; },
         "requires extension KHR_draco_mesh_compression, which sprune does not read"},
        {"instanced geometry",
         [](gltf_builder& b) { b.doc["extensionsRequired"] = {"EXT_mesh_gpu_instancing"}; },
         "requires extension EXT_mesh_gpu_instancing, which sprune does not read"},
        {"node cycle", [](gltf_builder& b) { b.doc["nodes"][0]["children"] = {0}; },
         "node 0 is reached twice"},
        {"colour count differs",
         [](gltf_builder& b) {
             b.primitive()["attributes"]["COLOR_0"] = b.add<float>({1, 1, 1}, 5126, "VEC3", 1);
         },
         "COLOR_0 has 1 values for 3 vertices"},
        {"nan position",
         [](gltf_builder& b) {
             const float nan = std::nanf("");
             std::memcpy(b.bytes.data() + 4, &nan, 4);
         },
         "vertex 0 has a non-finite coordinate"},
    };
    for (const bad& c : cases) {
        gltf_builder b;
        c.edit(b);
        const std::string path = b.write(dir + "/bad.gltf");
        const std::string message = error_message([&] { read_mesh(path); });
        EXPECT_EQ(message.rfind(path + ": ", 0), 0u) << c.name << ": " << message;
        EXPECT_NE(message.find(c.message), std::string::npos) << c.name << ": " << message;
        EXPECT_EQ(message.find('\n'), std::string::npos) << c.name << ": " << message;
    }

    // Files that are not glTF at all, or lack their buffers.
    write_file(dir + "/text.gltf", "{ not json");
    EXPECT_NE(error_message([&] { read_gltf(dir + "/text.gltf"); }).find(dir + "/text.gltf: "),
              std::string::npos);
    gltf_builder external;
    external.doc["buffers"] = {{{"byteLength", 36}, {"uri", "missing.bin"}}};
    write_file(dir + "/external.gltf", external.doc.dump());
    EXPECT_NE(error_message([&] { read_gltf(dir + "/external.gltf"); }).find(dir + "/external.gltf: "),
              std::string::npos);
    write_mesh(dir + "/good.glb", sample_mesh());
    const std::string glb = slurp(dir + "/good.glb");
    for (size_t cut : {size_t(12), size_t(20), glb.size() / 2, glb.size() - 4}) {
        write_file(dir + "/cut.glb", glb.substr(0, cut));
        EXPECT_NE(error_message([&] { read_mesh(dir + "/cut.glb"); }).find(dir + "/cut.glb: "),
                  std::string::npos)
            << cut;
    }
    EXPECT_NE(error_message([&] { read_gltf(dir + "/absent.glb"); }).find("cannot open"),
              std::string::npos);
}

// Required extensions that leave the geometry alone (materials, textures,
// lights) are read through.
TEST(Gltf, RequiredMaterialExtensionsRead) {
    const std::string dir = test_dir();
    gltf_builder b;
    b.doc["extensionsUsed"] = {"KHR_materials_unlit", "KHR_texture_transform"};
    b.doc["extensionsRequired"] = {"KHR_materials_unlit", "KHR_texture_transform"};
    EXPECT_EQ(read_gltf(b.write(dir + "/unlit.gltf")).positions.size(), 3u);
}

TEST(Gltf, ExternalBufferBesideTheFile) {
    const std::string dir = test_dir();
    gltf_builder b;
    write_file(dir + "/tri.bin", std::string(b.bytes.begin(), b.bytes.end()));
    b.doc["buffers"] = {{{"byteLength", b.bytes.size()}, {"uri", "tri.bin"}}};
    write_file(dir + "/tri.gltf", b.doc.dump());
    const mesh m = read_mesh(dir + "/tri.gltf");
    ASSERT_EQ(m.positions.size(), 3u);
    expect_near(m.positions[2], {0, 1, 0}, 0, "external buffer");
}

// A buffer, or the file itself, that is a FIFO or a device: refused before
// it is opened (opening a FIFO with no writer would block for ever).
TEST(Gltf, BuffersThatAreNotRegularFilesRefused) {
    const std::string dir = test_dir();
    ASSERT_EQ(::mkfifo((dir + "/fifo.bin").c_str(), 0600), 0);
    // A FIFO beside the file, and a device named by its absolute path (which
    // tinygltf looks for inside the file's folder, and does not find).
    for (const auto& [uri, expected] : {std::pair{"fifo.bin", "fifo.bin: not a regular file"},
                                        std::pair{"/dev/zero", "File not found"}}) {
        SCOPED_TRACE(uri);
        gltf_builder b;
        b.doc["buffers"] = {{{"byteLength", b.bytes.size()}, {"uri", uri}}};
        write_file(dir + "/special.gltf", b.doc.dump());
        const std::string message = error_message([&] { read_mesh(dir + "/special.gltf"); });
        EXPECT_EQ(message.rfind(dir + "/special.gltf: ", 0), 0u) << message;
        EXPECT_NE(message.find(expected), std::string::npos) << message;
    }
    ASSERT_EQ(::mkfifo((dir + "/fifo.glb").c_str(), 0600), 0);
    EXPECT_NE(error_message([&] { read_gltf(dir + "/fifo.glb"); }).find("fifo.glb: not a regular file"),
              std::string::npos);
}

TEST(CliPrune, WritesEveryFormatByName) {
    temp_dir dir("prune-formats");
    ASSERT_EQ(run_sprune("generate plant --leaves 60 --seed 3 -o " + (dir / "p.ply"), dir).code, 0);
    ASSERT_EQ(run_sprune("prepare " + (dir / "p.ply") + " -o " + (dir / "p.sprune"), dir).code, 0);
    for (const char* name : {"o.ply", "o.obj", "o.glb", "o.gltf"}) {
        const run_result r = run_sprune("prune " + (dir / "p.sprune") + " --u 0.5 -o " + (dir / name), dir);
        ASSERT_EQ(r.code, 0) << name << r.err;
    }
    const mesh ply = read_mesh(dir / "o.ply"), obj = read_mesh(dir / "o.obj"),
               glb = read_mesh(dir / "o.glb"), gltf = read_mesh(dir / "o.gltf");
    EXPECT_EQ(obj.face_sizes, ply.face_sizes);
    EXPECT_EQ(obj.group_names, (std::vector<std::string>{"leaf"}));  // the element type
    EXPECT_EQ(glb.group_names, (std::vector<std::string>{"leaf"}));
    size_t triangles = 0;
    for (uint32_t size : ply.face_sizes) triangles += size - 2;
    EXPECT_EQ(glb.face_count(), triangles);
    EXPECT_EQ(gltf.positions.size(), glb.positions.size());
    EXPECT_EQ(glb.positions.size(), ply.positions.size());
    for (size_t i = 0; i < ply.positions.size(); ++i) {
        expect_near(glb.positions[i], ply.positions[i], 0, "glb");
        expect_near(obj.positions[i], ply.positions[i], 0, "obj");
        expect_near(obj.colors[i], glb.colors[i], 1e-5f, "obj colour");
    }
    const run_result bad = run_sprune("prune " + (dir / "p.sprune") + " --u 0.5 -o " + (dir / "o.stl"), dir);
    expect_one_line_error(bad, "cannot write mesh format '.stl'");
    EXPECT_FALSE(fs::exists(dir / "o.stl"));
}
