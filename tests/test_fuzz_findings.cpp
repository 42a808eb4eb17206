// What the fuzzers (fuzz/) found, one test each, on the input written from
// bytes; the same input is in fuzz/corpus/<target>/ as found-* or
// nasty-found-* (test_fuzz_corpus.cpp replays it there too).
#include <sys/stat.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "../fuzz/sprune_reseal.h"
#include "sprune/file.h"
#include "sprune/mesh.h"
#include "sprune/render/sequence.h"
#include "test_util.h"

namespace sprune {
namespace {

std::string write_input(const std::string& name, const std::string& bytes) {
    const std::string path = testing::test_dir() + "/" + name;
    testing::write_file(path, bytes);
    return path;
}

// fuzz_ply: an ASCII integer colour outside its type's range (uchar 304,
// char -200) was cast from double to the type unchecked: undefined. Now
// clamped to the type's range, as a float colour is to [0, 1].
TEST(FuzzFindings, PlyAsciiColourOutsideItsType) {
    const std::string path = write_input("colour.ply",
                                         "ply\nformat ascii 1.0\n"
                                         "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                                         "property uchar red\nproperty uchar green\nproperty char blue\n"
                                         "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                                         "0 0 0 304 -5 -200\n1 0 0 255 0 127\n0 1 0 99999 -99999 300\n3 0 1 2\n");
    const mesh m = read_ply(path);
    ASSERT_EQ(m.colors.size(), 3u);
    EXPECT_EQ(m.colors[0].x, 1.0f);                     // 304 -> 255
    EXPECT_EQ(m.colors[0].y, 0.0f);                     // -5 -> 0
    EXPECT_EQ(m.colors[0].z, srgb8_to_linear(128));     // char -200 -> -128, bits 0x80
    EXPECT_EQ(m.colors[1].z, srgb8_to_linear(127));
    EXPECT_EQ(m.colors[2].x, 1.0f);                     // 99999 -> 255
    EXPECT_EQ(m.colors[2].y, 0.0f);
    EXPECT_EQ(m.colors[2].z, srgb8_to_linear(127));     // char 300 -> 127
}

// fuzz_ply: a strand of one point (or none) was read, kept for prepare to
// name, and write_ply then refused the mesh the reader had returned (an
// uncaught error in the fuzzer's round trip). A strand needs two points, as
// a face needs three, so the reader refuses it where it reads it; a face or
// strand of more than 255 vertices, which the writer also refused, is now
// written with a uint count (Ply.LongFacesAndStrandsRoundTrip).
TEST(FuzzFindings, PlyStrandOfOnePoint) {
    const std::string found = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                              "property float z\nelement strand 1\nproperty list uchar int vertex_indices\n"
                              "end_header\n0 0 0\n1 1 1\n1 0\n";
    const std::string path = write_input("strand.ply", found);
    EXPECT_EQ(testing::error_message([&] { read_ply(path); }), path + ":12: strand 0 has 1 point (at least 2 needed)");
    const std::string none = write_input("none.ply", found.substr(0, found.size() - 4) + "0\n");
    EXPECT_EQ(testing::error_message([&] { read_ply(none); }), none + ":12: strand 0 has 0 points (at least 2 needed)");
    const std::string two = write_input("two.ply", found.substr(0, found.size() - 4) + "2 0 1\n");
    const mesh m = read_ply(two);
    EXPECT_EQ(m.line_sizes, std::vector<uint32_t>{2});
    write_ply(two + ".out.ply", m);  // what the reader returns, the writer writes
    EXPECT_EQ(read_ply(two + ".out.ply").line_indices, m.line_indices);
}

// Found reading tinyobjloader's material reader while writing fuzz_obj, not
// by the fuzzer: an OBJ whose material library is /dev/zero (a name climbing
// out of the OBJ's folder) or a FIFO made read_obj read forever (`sprune
// prepare` hung). Such a library is now skipped as a missing one is.
TEST(FuzzFindings, ObjMaterialLibraryThatIsNotAFile) {
    const std::string dir = testing::test_dir();
    std::string up;
    for (const auto& part : std::filesystem::path(dir).relative_path()) {
        (void)part;
        up += "../";
    }
    ASSERT_EQ(::mkfifo((dir + "/fifo.mtl").c_str(), 0600), 0);
    const auto read_with_library = [&](const std::string& library) {
        testing::write_file(dir + "/device.obj",
                            "mtllib " + library + "\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
        return read_obj(dir + "/device.obj");
    };
    const mesh missing = read_with_library("absent.mtl");
    for (const std::string& library : {up + "dev/zero", std::string("fifo.mtl")}) {
        ASSERT_TRUE(std::filesystem::exists(dir + "/" + library)) << library;
        const mesh m = read_with_library(library);
        EXPECT_EQ(m.face_count(), 1u) << library;
        ASSERT_EQ(m.face_colors.size(), missing.face_colors.size()) << library;
        for (size_t f = 0; f < m.face_colors.size(); ++f)
            EXPECT_EQ(m.face_colors[f].x, missing.face_colors[f].x) << library;
    }
}

// fuzz_scene (its first input, the seed nasty-syntax.json): a number too
// large for a double ("1e999") made nlohmann's parser throw out_of_range,
// which only parse_error was caught for: it escaped the library, and
// `sprune render` died with "internal error", exit 70.
TEST(FuzzFindings, SceneNumberOverflow) {
    const std::string dir = testing::test_dir();
    testing::write_file(dir + "/plant.sprune", "");
    testing::write_file(dir + "/scene.json", "{\"objects\":[{\"file\":\"plant.sprune\",\"z\":1e999}]}");
    const std::string message = testing::error_message([&] { read_sequence_json(dir + "/scene.json"); });
    EXPECT_EQ(message, dir + "/scene.json: number overflow parsing '1e999'");
}

// Found reading the scene reader while fixing the above: an integer key took
// get<int>() of any JSON integer, so a width of 2^32 + 100 read as 100.
TEST(FuzzFindings, SceneIntegerOutsideInt) {
    const std::string dir = testing::test_dir();
    testing::write_file(dir + "/plant.sprune", "");
    testing::write_file(dir + "/scene.json",
                        "{\"image\":{\"width\":4294967396},\"objects\":[{\"file\":\"plant.sprune\"}]}");
    const std::string message = testing::error_message([&] { read_sequence_json(dir + "/scene.json"); });
    EXPECT_NE(message.find("image.width: integer out of range"), std::string::npos)
        << message;
    testing::write_file(dir + "/scene.json",
                        "{\"image\":{\"spp\":-4294967295},\"objects\":[{\"file\":\"plant.sprune\"}]}");
    EXPECT_NE(testing::error_message([&] { read_sequence_json(dir + "/scene.json"); }).find("image.spp: integer out of range"),
              std::string::npos);
}

// fuzz_sprune, in the fuzzer's own resealer (fuzz/sprune_reseal.h), not the
// library: a chunk size near 2^64 made begin + chunk_bytes wrap, so the
// checksum of the last chunk was taken over an end before its begin (a read
// far past the input, SEGV). The resealer now takes at most what is left.
TEST(FuzzFindings, ResealOfAChunkSizeThatWraps) {
    std::ifstream in(std::string(SPRUNE_SOURCE_DIR) + "/fuzz/corpus/sprune/plant12-reseal.sprune", std::ios::binary);
    std::vector<uint8_t> bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    ASSERT_GE(bytes.size(), 4096u + 4096u);
    const uint64_t chunk_bytes = ~uint64_t{0} - 4095;  // header offset 80 (docs/format.md)
    std::memcpy(bytes.data() + 80, &chunk_bytes, sizeof chunk_bytes);
    ASSERT_TRUE(fuzz::wants_reseal(bytes));
    fuzz::reseal(bytes);
    const std::string path = write_input("wrap.sprune", std::string(bytes.begin(), bytes.end()));
    const std::string message = testing::error_message([&] { sprune_reader reader(path); });
    EXPECT_EQ(message, path + ": inconsistent header: chunk size (file damaged)");
}

// fuzz_gltf: a GLB whose BIN chunk gives as its length the bytes left after
// the chunk's length field (its 8-byte header counted in) passed tinygltf
// 2.7's check, which leaves the header out, and tinygltf then copied the
// buffer 8 bytes past the end of the file's bytes (a heap overflow). The
// chunks are now checked against the file before tinygltf reads them.
TEST(FuzzFindings, GlbBinChunkThatCountsItsHeader) {
    std::string json = R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":12}]})";
    while (json.size() % 4) json += ' ';
    auto u32 = [](uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
    const auto glb = [&](const std::string& bin) {
        const uint32_t total = uint32_t(20 + json.size() + bin.size());
        return "glTF" + u32(2) + u32(total) + u32(uint32_t(json.size())) + "JSON" + json + bin;
    };
    const std::string overrun = write_input(
        "overrun.glb", glb(u32(12) + std::string("BIN\0", 4) + std::string(4, '\0')));
    EXPECT_EQ(testing::error_message([&] { read_gltf(overrun); }),
              overrun + ": not a glTF file: its GLB BIN chunk (12 bytes) runs past its end (92 bytes)");
    const std::string no_header = write_input("no_header.glb", glb(u32(4)));
    EXPECT_EQ(testing::error_message([&] { read_gltf(no_header); }),
              no_header + ": not a glTF file: its GLB BIN chunk's header lies past its end");
    // The same file with the BIN chunk's length right reaches glTF's own
    // checks (its buffer is longer than the chunk).
    const std::string right = write_input(
        "right.glb", glb(u32(4) + std::string("BIN\0", 4) + std::string(4, '\0')));
    const std::string message = testing::error_message([&] { read_gltf(right); });
    EXPECT_EQ(message.find("runs past its end"), std::string::npos) << message;
    EXPECT_EQ(message.rfind(right + ": ", 0), 0u) << message;
}

}  // namespace
}  // namespace sprune
