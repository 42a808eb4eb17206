// The table of bad inputs (docs/reliability.md): every kind
// of bad mesh, .sprune file, scene and flag, run through the command line.
// Each must give exactly one line on standard error, "sprune: error: ..."
// holding a stable part of the message, and its exit code (1 bad input, 2 a
// flag refused at parsing), leave every file it was given unchanged and
// create nothing; or, where the input is usable, exit 0 with one
// "sprune: warning: ..." line saying what was skipped. The bad files are
// made here from good ones.
//
// SPRUNE_RELIABILITY_TABLE=FILE writes the table's rows (the messages as
// this run printed them) to FILE, for docs/reliability.md.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

// Header-only: the test reseals crafted headers independently of the library.
#define XXH_INLINE_ALL
#include <xxhash.h>

#include "cli_util.h"
#include "sprune/file.h"
#include "sprune/plant.h"
#include "sprune/mesh.h"
#include "sprune/pipeline.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

struct bad_input {
    std::string kind;    // what is wrong, the table's first column
    std::string args;    // sprune's arguments, paths relative to the case folder
    int code;            // 1 bad input, 2 flag refused, 0 usable (a warning)
    std::string needle;  // a distinctive full phrase of the message (the whole message is the doc's row)
};

// Header fields of format version 1 (docs/format.md).
constexpr size_t off_version = 8, off_element_count = 16, off_face_count = 24,
                 off_vertex_count = 32, off_sections = 96, off_chunk_count = 192,
                 off_body_offset = 200, off_file_bytes = 208, off_header_checksum = 224;
enum { sec_types, sec_checksums, sec_elements, sec_faces, sec_vertices, sec_normals };

uint64_t load_u64(const std::string& b, size_t offset) {
    uint64_t v;
    std::memcpy(&v, b.data() + offset, 8);
    return v;
}
void store_u64(std::string& b, size_t offset, uint64_t v) { std::memcpy(b.data() + offset, &v, 8); }
uint64_t section_offset(const std::string& b, int s) { return load_u64(b, off_sections + 16 * s); }
uint64_t section_middle(const std::string& b, int s) {
    return section_offset(b, s) + load_u64(b, off_sections + 16 * s + 8) / 2;
}
void reseal_header(std::string& b) {
    store_u64(b, off_header_checksum, 0);
    store_u64(b, off_header_checksum, XXH3_64bits(b.data(), 4096));
}
std::string flipped(std::string b, uint64_t offset) {
    b[offset] = static_cast<char>(b[offset] ^ 0x10);
    return b;
}

// Counts the file cannot hold, with a section table that agrees with them
// (as docs/format.md lays them out) and a valid header checksum: only the
// file's size gives the lie.
std::string claims_huge_counts(std::string b) {
    const uint64_t page = 4096, chunk = 1 << 16;
    const auto align = [&](uint64_t x) { return (x + page - 1) / page * page; };
    const uint64_t n = uint64_t{1} << 32;  // elements, faces and vertices: the most allowed
    const uint64_t bytes[6] = {72, 0, n * 48, n * 16, n * 24, 0};
    const uint64_t body = align(bytes[2]) + align(bytes[3]) + align(bytes[4]);
    const uint64_t chunks = (body + chunk - 1) / chunk;
    uint64_t offset = 4096;
    for (int s = 0; s < 6; ++s) {
        const uint64_t size = s == sec_checksums ? chunks * 8 : bytes[s];
        store_u64(b, off_sections + 16 * s, offset);
        store_u64(b, off_sections + 16 * s + 8, size);
        offset = align(offset + size);
    }
    for (size_t field : {off_element_count, off_face_count, off_vertex_count})
        store_u64(b, field, n);
    store_u64(b, off_chunk_count, chunks);
    store_u64(b, off_body_offset, section_offset(b, sec_elements));
    store_u64(b, off_file_bytes, offset);
    reseal_header(b);
    return b;
}

// An ASCII PLY of three vertices and the given face lines.
std::string ascii_ply(const std::string& vertices, int faces, const std::string& face_lines) {
    return "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
           "property float z\nelement face " +
           std::to_string(faces) + "\nproperty list uchar int vertex_indices\nend_header\n" +
           vertices + face_lines;
}
const std::string tri = "0 0 0\n1 0 0\n0 1 0\n";

// Every file in the folder and its bytes.
std::map<std::string, std::string> snapshot(const std::filesystem::path& dir) {
    std::map<std::string, std::string> files;
    for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
        if (e.is_regular_file() && e.path().filename() != ".stdout" &&
            e.path().filename() != ".stderr")
            files[e.path().lexically_relative(dir).string()] = slurp(e.path().string());
    return files;
}

#if defined(__SANITIZE_ADDRESS__)
#define SPRUNE_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SPRUNE_TEST_ASAN 1
#endif
#endif

// Runs sprune in the case folder. Commands other than render run with 2 GB
// of address space: a reader that allocated what a lying header claims
// would fail with "out of memory" instead of the message expected. (render
// is left unlimited: Embree and TBB reserve address space up front.) Under
// AddressSanitizer, whose shadow memory reserves terabytes of address space
// at start-up, the same limit is ASan's largest allocation instead (2000
// MB: a bigger one is reported, and the report fails test-sanitized), added
// to the options test-sanitized exports.
run_result run_in(const temp_dir& dir, const std::string& args) {
#ifdef SPRUNE_TEST_ASAN
    const std::string limit =
        "export ASAN_OPTIONS=\"${ASAN_OPTIONS:+$ASAN_OPTIONS:}max_allocation_size_mb=2000\" && ";
#else
    const std::string limit = args.rfind("render", 0) == 0 ? "" : "ulimit -v 2000000 && ";
#endif
    // A run that hangs (a reader blocked on a FIFO) fails its row, as exit 124.
    return run_sprune_command("cd '" + dir.path.string() + "' && " + limit + "timeout -k 5 60 ", args, dir);
}

}  // namespace

TEST(BadInputs, Table) {
    temp_dir dir("bad-inputs");
    const auto put = [&](const std::string& name, const std::string& bytes) {
        std::ofstream(dir / name, std::ios::binary) << bytes;
    };

    // The good inputs the bad ones are made from.
    plant_params plant;
    plant.leaves = 300;
    const mesh leaves = generate_plant(plant);
    write_ply(dir / "plant.ply", leaves);
    write_sprune(dir / "plant.sprune", prepare_elements(leaves, {}), {});
    mesh triangle;
    triangle.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    triangle.face_sizes = {3};
    triangle.face_indices = {0, 1, 2};
    write_sprune(dir / "one.sprune", prepare_elements(triangle, {}), {});
    const std::string ply = slurp(dir / "plant.ply"), file = slurp(dir / "plant.sprune");
    const size_t header_end = ply.find("end_header\n") + 11;
    const size_t face_start = header_end + leaves.positions.size() * 15;  // xyz floats, rgb bytes
    std::filesystem::create_directory(dir / "folder");
    std::filesystem::create_directory(dir / "folder.obj");
    std::filesystem::create_directory(dir / "folder.sprune");
    std::filesystem::create_directory(dir / "folder.json");
    std::filesystem::create_directory(dir / "folder.png");
    // Inputs that are not regular files: each is refused at once (a FIFO
    // opened to read would block until a writer came; a device never ends).
    for (const char* name : {"fifo.sprune", "fifo.ply", "fifo.obj", "fifo.gltf", "fifo.glb", "fifo.json",
                             "fifo.png", "fifo.bin"})
        ASSERT_EQ(::mkfifo((dir / name).c_str(), 0600), 0) << name;
    for (const char* name : {"socket.sprune", "socket.ply", "socket.json", "socket.png"}) {
        const int sock = ::socket(AF_UNIX, SOCK_STREAM, 0);
        ASSERT_GE(sock, 0);
        sockaddr_un address{};
        address.sun_family = AF_UNIX;
        const std::string path = dir / name;
        ASSERT_LT(path.size(), sizeof address.sun_path) << path;
        std::memcpy(address.sun_path, path.c_str(), path.size() + 1);
        ASSERT_EQ(::bind(sock, reinterpret_cast<const sockaddr*>(&address), sizeof address), 0) << name;
        ::close(sock);
    }
    for (const char* name : {"device.sprune", "device.ply", "device.obj", "device.json", "device.png"})
        std::filesystem::create_symlink("/dev/zero", dir / name);

    // Meshes.
    put("text.ply", "this is not a mesh\n");
    put("cut-header.ply", ply.substr(0, header_end - 20));
    put("cut-vertices.ply", ply.substr(0, header_end + 100));
    put("cut-faces.ply", ply.substr(0, face_start + 50));
    put("cut-last-face.ply", ply.substr(0, ply.size() - 7));
    std::string renamed = ply;
    renamed.replace(renamed.find("element face"), 12, "elemenu face");
    put("flipped-header.ply", renamed);
    put("huge-vertices.ply",
        "ply\nformat binary_little_endian 1.0\nelement vertex 1099511627776\nproperty float x\n"
        "property float y\nproperty float z\nelement face 1\nproperty list uchar int "
        "vertex_indices\n"
        "end_header\n" +
            std::string(100, '\0'));
    put("huge-faces.ply",
        "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\nproperty float "
        "y\n"
        "property float z\nelement face 4611686018427387904\nproperty list uchar int "
        "vertex_indices\n"
        "end_header\n" +
            std::string(100, '\0'));
    put("huge-list.ply",
        "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
        "property float y\nproperty float z\nelement face 1\n"
        "property list uint int vertex_indices\nend_header\n" +
            std::string(36, '\0') + std::string("\xff\xff\xff\xff", 4) + std::string(12, '\0'));
    put("index-past.ply", ascii_ply(tri, 1, "3 0 1 7\n"));
    put("index-negative.ply", ascii_ply(tri, 1, "3 0 -1 2\n"));
    put("nan.ply", ascii_ply("0 0 0\n1 nan 0\n0 1 0\n", 1, "3 0 1 2\n"));
    put("inf.ply", ascii_ply("0 0 0\n1 0 inf\n0 1 0\n", 1, "3 0 1 2\n"));
    put("two-corners.ply", ascii_ply(tri, 1, "2 0 1\n"));
    put("no-faces.ply", ascii_ply(tri, 0, ""));
    put("format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n");
    put("degenerate.ply",
        "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\n"
        "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
        "end_header\n0 0 0\n1 0 0\n0 1 0\n5 5 5\n6 6 6\n7 7 7\n3 0 1 2\n3 3 4 5\n");
    put("all-degenerate.ply", ascii_ply("0 0 0\n1 0 0\n2 0 0\n", 1, "3 0 1 2\n"));
    put("overflow.ply",
        "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\n"
        "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
        "end_header\n0 0 0\n1 0 0\n0 1 0\n0 0 0\n1e30 0 0\n0 1e30 0\n3 0 1 2\n3 3 4 5\n");
    put("index-past.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    put("index-negative.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -5\n");
    put("index-zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
    put("nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
    put("word.obj", "v 0 0 0\nv 1 abc 0\nv 0 1 0\nf 1 2 3\n");
    put("no-faces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    // Strands: OBJ "l" lines.
    put("hair.obj", "v 0 0 0\nv 0 0 1\nv 0 0 2\nl 1 2 3\nl 2 3\n");
    put("one-point.obj", "v 0 0 0\nv 0 0 1\nl 1 2\nl 2\n");
    {
        std::string long_line = "l", points;
        for (int i = 1; i <= 65; ++i) {
            const std::string n = std::to_string(i);
            points.append("v 0 0 ").append(n).append("\n");
            long_line.append(" ").append(n);
        }
        put("long-strand.obj", points.append(long_line).append("\n"));
    }
    put("faces-and-lines.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nl 1 2\n");
    // Strands: the PLY strand element, widths per vertex.
    const std::string strand_header =
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "property float width\nelement strand 1\nproperty list uchar uint vertex_indices\nend_header\n";
    put("zero-width.ply", strand_header + "0 0 0 0.01\n0 0 1 0\n0 0 2 0.01\n3 0 1 2\n");
    put("negative-width.ply", strand_header + "0 0 0 0.01\n0 0 1 -0.01\n0 0 2 0.01\n3 0 1 2\n");
    put("nan-width.ply", strand_header + "0 0 0 nan\n0 0 1 0.01\n0 0 2 0.01\n3 0 1 2\n");
    put("no-strands.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                          "property float z\nelement strand 0\nproperty list uchar uint vertex_indices\nend_header\n0 0 0\n");
    // Strands: glTF line primitives over three points, buffers beside the files.
    // Widths empty: the points' widths are in the buffer, but no primitive names them.
    const auto put_strand_gltf = [&](const std::string& name, int mode, std::vector<float> widths,
                                     const std::vector<uint16_t>& indices, bool second_without_widths = false) {
        const bool named = !widths.empty();
        if (!named) widths = {0.01f, 0.01f, 0.01f};
        std::string bin;
        const auto add = [&bin](const void* data, size_t bytes) {
            bin.append(static_cast<const char*>(data), bytes);
            while (bin.size() % 4) bin.push_back(0);
        };
        const float positions[9] = {0, 0, 0, 0, 0, 1, 0, 0, 2};
        add(positions, sizeof positions);
        add(widths.data(), widths.size() * 4);
        const size_t index_at = bin.size();
        add(indices.data(), indices.size() * 2);
        put(name + ".bin", bin);
        const std::string width = named ? ", \"_WIDTH\": 1" : "";
        const std::string primitive =
            "{\"mode\": " + std::to_string(mode) + ", \"indices\": 2, \"attributes\": {\"POSITION\": 0" + width + "}}";
        const std::string bare = "{\"mode\": " + std::to_string(mode) + ", \"indices\": 2, \"attributes\": {\"POSITION\": 0}}";
        put(name + ".gltf",
            "{\"asset\": {\"version\": \"2.0\"}, \"buffers\": [{\"uri\": \"" + name + ".bin\", \"byteLength\": " +
                std::to_string(bin.size()) + "}], \"bufferViews\": [" +
                "{\"buffer\": 0, \"byteOffset\": 0, \"byteLength\": 36}, {\"buffer\": 0, \"byteOffset\": 36, "
                "\"byteLength\": " + std::to_string(widths.size() * 4) +
                "}, {\"buffer\": 0, \"byteOffset\": " + std::to_string(index_at) + ", \"byteLength\": " +
                std::to_string(indices.size() * 2) + "}], \"accessors\": [" +
                "{\"bufferView\": 0, \"componentType\": 5126, \"count\": 3, \"type\": \"VEC3\"}, " +
                "{\"bufferView\": 1, \"componentType\": 5126, \"count\": " + std::to_string(widths.size()) +
                ", \"type\": \"SCALAR\"}, {\"bufferView\": 2, \"componentType\": 5123, \"count\": " +
                std::to_string(indices.size()) + ", \"type\": \"SCALAR\"}], \"meshes\": [{\"primitives\": [" + primitive +
                (second_without_widths ? ", " + bare : "") + "]}]}\n");
    };
    const std::vector<float> widths3 = {0.02f, 0.01f, 0.01f};
    put_strand_gltf("one-point-strip", 3, widths3, {2});
    put_strand_gltf("long-strip", 3, widths3, std::vector<uint16_t>(65, 1));
    put_strand_gltf("zero-width-strip", 3, {0.02f, 0, 0.01f}, {0, 1, 2});
    put_strand_gltf("odd-lines", 1, widths3, {0, 1, 2});
    put_strand_gltf("some-widths", 3, widths3, {0, 1, 2}, true);
    put_strand_gltf("no-widths", 3, {}, {0, 1, 2});
    put_strand_gltf("points-only", 0, widths3, {0, 1, 2});
    put("empty.obj", "");
    put("plant.stl", "solid\n");

    // .sprune files.
    put("empty.sprune", "");
    put("cut-header.sprune", file.substr(0, 100));
    put("cut-types.sprune", file.substr(0, section_offset(file, sec_types) + 30));
    put("cut-checksums.sprune", file.substr(0, section_offset(file, sec_checksums) + 4));
    put("cut-elements.sprune", file.substr(0, section_middle(file, sec_elements)));
    put("cut-faces.sprune", file.substr(0, section_middle(file, sec_faces)));
    put("cut-vertices.sprune", file.substr(0, section_middle(file, sec_vertices)));
    put("cut-last-byte.sprune", file.substr(0, file.size() - 1));
    put("trailing.sprune", file + std::string(10, '\0'));
    put("magic.sprune", flipped(file, 1));
    std::string future = file;
    future[off_version] = 4;
    put("future.sprune", future);
    std::string zero_version = file;
    zero_version[off_version] = 0;
    put("version0.sprune", zero_version);
    put("flip-header.sprune", flipped(file, 40));
    put("flip-types.sprune", flipped(file, section_offset(file, sec_types) + 3));
    put("flip-checksums.sprune", flipped(file, section_offset(file, sec_checksums) + 2));
    put("flip-elements.sprune", flipped(file, section_middle(file, sec_elements)));
    put("flip-faces.sprune", flipped(file, section_middle(file, sec_faces)));
    put("flip-vertices.sprune", flipped(file, section_middle(file, sec_vertices)));
    std::string overflow = file;
    store_u64(overflow, off_element_count, uint64_t{1} << 60);
    reseal_header(overflow);
    put("overflow.sprune", overflow);
    std::string disagrees = file;
    store_u64(disagrees, off_element_count, uint64_t{1} << 40);
    reseal_header(disagrees);
    put("table.sprune", disagrees);
    put("huge.sprune", claims_huge_counts(file));

    // Scenes.
    const std::string object = "{\"file\": \"plant.sprune\"}";
    put("syntax.json", "{\n  \"objects\": [\n    {\"file\": \"plant.sprune\",}\n  ]\n}\n");
    put("array.json", "[1, 2]\n");
    put("no-objects.json", "{\"camera\": {}}\n");
    put("no-file.json", "{\"objects\": [{\"u\": 0.5}]}\n");
    put("missing-file.json", "{\"objects\": [{\"file\": \"nothere.sprune\"}]}\n");
    put("not-sprune.json", "{\"objects\": [{\"file\": \"plant.ply\"}]}\n");
    put("wrong-type.json", "{\"objects\": [{\"file\": \"plant.sprune\", \"u\": \"half\"}]}\n");
    put("unknown-key.json", "{\"objects\": [{\"file\": \"plant.sprune\", \"trasform\": []}]}\n");
    put("int-range.json", "{\"image\": {\"width\": 10000000000}, \"objects\": [" + object + "]}\n");
    put("scene-u.json", "{\"objects\": [{\"file\": \"plant.sprune\", \"u\": 2}]}\n");
    put("transform.json",
        "{\"objects\": [{\"file\": \"plant.sprune\", \"transform\": [1, 2, 3]}]}\n");
    put("fifo-object.json", "{\"objects\": [{\"file\": \"fifo.sprune\"}]}\n");
    put("folder-object.json", "{\"objects\": [{\"file\": \"folder.sprune\"}]}\n");
    put("fifo-buffer.gltf",
        "{\"asset\": {\"version\": \"2.0\"}, \"buffers\": [{\"uri\": \"fifo.bin\", \"byteLength\": 12}]}\n");
    put("width-negative.json", "{\"image\": {\"width\": -16}, \"objects\": [" + object + "]}\n");
    put("spp-zero.json", "{\"image\": {\"spp\": 0}, \"objects\": [" + object + "]}\n");
    put("fov-zero.json", "{\"camera\": {\"fov\": 0}, \"objects\": [" + object + "]}\n");
    put("sun-zero.json", "{\"sun\": {\"direction\": [0, 0, 0]}, \"objects\": [" + object + "]}\n");
    put("float-range.json",
        "{\"camera\": {\"position\": [0, -1e39, 1]}, \"objects\": [" + object + "]}\n");
    put("transform-range.json",
        "{\"objects\": [{\"file\": \"plant.sprune\", \"transform\": [1e39, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0]}]}\n");
    put("transform-scale.json",
        "{\"objects\": [{\"file\": \"plant.sprune\", \"transform\": [3e38, 0, 0, 0, 0, 3e38, 0, 0, 0, 0, 3e38, 0]}]}\n");
    // The camera reaches its look-at point at frame 3 of 1 to 5.
    put("path.json",
        "{\"camera\": {\"keyframes\": [{\"frame\": 1, \"position\": [0, -10, 1], \"look_at\": [0, 0, 1]},"
        " {\"frame\": 5, \"position\": [0, 10, 1], \"look_at\": [0, 0, 1]}]},"
        " \"image\": {\"width\": 16, \"height\": 16, \"spp\": 1}, \"objects\": [" +
            object + "]}\n");
    put("budget.json",
        "{\"image\": {\"width\": 16, \"height\": 16, \"memory_budget\": \"1K\"}, \"objects\": [" +
            object + "]}\n");

    const std::string render = "render plant.sprune --distance 5 --width 16 --height 16 --spp 1 ";
    const std::string prune = "prune plant.sprune -o out.ply ";
    const std::vector<bad_input> table = {
        // Meshes.
        {"mesh file missing", "prepare missing.ply -o out.sprune", 1, "missing.ply: cannot open"},
        {"mesh path is a folder", "prepare folder -o out.sprune", 1, "folder: not a regular file"},
        {"mesh path is a folder named .obj", "prepare folder.obj -o out.sprune", 1,
         "not a regular file"},
        {"mesh of an unknown format", "prepare plant.stl -o out.sprune", 1,
         "unsupported mesh format '.stl'"},
        {"PLY that is text", "prepare text.ply -o out.sprune", 1, "not a PLY file (it does not start with 'ply')"},
        {"PLY truncated in its header", "prepare cut-header.ply -o out.sprune", 1,
         "truncated PLY header"},
        {"PLY truncated in its vertices", "prepare cut-vertices.ply -o out.sprune", 1,
         "element 'vertex' claims 1200 entries, more than the file can hold"},
        {"PLY truncated in its faces", "prepare cut-faces.ply -o out.sprune", 1,
         "element 'face' claims 300 entries, more than the file can hold"},
        {"PLY truncated in its last face", "prepare cut-last-face.ply -o out.sprune", 1,
         "truncated: the file ends in face 299 of 300"},
        {"PLY header keyword damaged", "prepare flipped-header.ply -o out.sprune", 1,
         "unknown header keyword 'elemenu'"},
        {"PLY of an unknown format", "prepare format.ply -o out.sprune", 1, "unknown PLY format 'binary_middle_endian'"},
        {"PLY claiming 2^40 vertices in 281 bytes", "prepare huge-vertices.ply -o out.sprune", 1,
         "claims 1099511627776 entries, more than the file can hold"},
        {"PLY claiming 2^62 faces", "prepare huge-faces.ply -o out.sprune", 1,
         "element 'face' claims 4611686018427387904 entries, more than the file can hold"},
        {"PLY face list claiming 2^32-1 indices", "prepare huge-list.ply -o out.sprune", 1,
         "truncated: the file ends in face 0 of 1"},
        {"PLY face indexing past the vertices", "prepare index-past.ply -o out.sprune", 1,
         "references vertex 7, but there are only 3 vertices"},
        {"PLY negative face index", "prepare index-negative.ply -o out.sprune", 1,
         "invalid vertex index -1"},
        {"PLY NaN coordinate", "prepare nan.ply -o out.sprune", 1,
         "nan.ply:11: vertex 1 has a non-finite coordinate"},
        {"PLY infinite coordinate", "prepare inf.ply -o out.sprune", 1,
         "inf.ply:11: vertex 1 has a non-finite"},
        {"PLY face of 2 vertices", "prepare two-corners.ply -o out.sprune", 1,
         "has 2 vertices (at least 3 needed)"},
        {"PLY with no faces", "prepare no-faces.ply -o out.sprune", 1,
         "no elements found: the mesh has no faces"},
        {"mesh with a zero-area element (usable)", "prepare degenerate.ply -o out.sprune", 0,
         "skipped 1 elements of zero or overflowing area"},
        {"mesh with an element whose area overflows (usable)",
         "prepare overflow.ply -o out2.sprune", 0,
         "skipped 1 elements of zero or overflowing area"},
        {"mesh whose every element has zero area", "prepare all-degenerate.ply -o out.sprune", 1,
         "every element has zero or overflowing area (1 elements): nothing to draw"},
        {"OBJ face index past the vertices", "prepare index-past.obj -o out.sprune", 1,
         "references a vertex that does not exist"},
        {"OBJ negative index before the first vertex", "prepare index-negative.obj -o out.sprune",
         1, "references a vertex that does not exist"},
        {"OBJ face index 0", "prepare index-zero.obj -o out.sprune", 1,
         "zero value for face index"},
        {"OBJ NaN coordinate", "prepare nan.obj -o out.sprune", 1,
         "nan.obj:2: vertex 2 has a non-finite coordinate"},
        {"OBJ coordinate that is not a number", "prepare word.obj -o out.sprune", 1,
         "has a bad coordinate 'abc'"},
        {"OBJ with no faces and no lines", "prepare no-faces.obj -o out.sprune", 1,
         "no elements found: the mesh has no faces"},
        {"OBJ empty", "prepare empty.obj -o out.sprune", 1, "not an OBJ mesh (no vertices)"},
        {"OBJ strand of one point", "prepare one-point.obj -o out.sprune --width 0.01", 1,
         "one-point.obj: strand 1 has 1 point (a linear strand needs 2 to 64)"},
        {"OBJ strand of 65 points", "prepare long-strand.obj -o out.sprune --width 0.01", 1,
         "strand 0 has 65 points (a linear strand needs 2 to 64)"},
        {"OBJ B-spline strand of 3 points", "prepare hair.obj -o out.sprune --width 0.01 --curve bspline", 1,
         "strand 0 has 3 points (a bspline strand needs 4 to 64)"},
        {"OBJ strands without widths", "prepare hair.obj -o out.sprune", 1,
         "hair.obj: the strands have no widths: give --width"},
        {"strand width zero", "prepare hair.obj -o out.sprune --width 0", 1, "--width must be finite and > 0 (got 0)"},
        {"strand width negative", "prepare hair.obj -o out.sprune --width -0.5", 1,
         "--width must be finite and > 0 (got -0.5)"},
        {"strand width not finite", "prepare hair.obj -o out.sprune --width nan", 1,
         "--width must be finite and > 0 (got nan)"},
        {"strand basis unknown", "prepare hair.obj -o out.sprune --width 0.01 --curve spiral", 1,
         "--curve must be auto, linear or bspline (got 'spiral')"},
        {"PLY strand of zero width", "prepare zero-width.ply -o out.sprune", 1,
         "zero-width.ply: strand 0 has a width of 0 at point 1 (widths must be finite and > 0)"},
        {"PLY strand of negative width", "prepare negative-width.ply -o out.sprune", 1,
         "strand 0 has a width of -0.01 at point 1 (widths must be finite and > 0)"},
        {"PLY strand of non-finite width", "prepare nan-width.ply -o out.sprune", 1,
         "strand 0 has a width of nan at point 0 (widths must be finite and > 0)"},
        {"PLY strand element with no strands", "prepare no-strands.ply -o out.sprune", 1,
         "no-strands.ply: no elements found: the file has no faces and no strands"},
        {"glTF LINE_STRIP of one point", "prepare one-point-strip.gltf -o out.sprune", 1,
         "one-point-strip.gltf: strand 0 has 1 point (a linear strand needs 2 to 64)"},
        {"glTF LINE_STRIP of 65 points", "prepare long-strip.gltf -o out.sprune", 1,
         "long-strip.gltf: strand 0 has 65 points (a linear strand needs 2 to 64)"},
        {"glTF strand of zero _WIDTH", "prepare zero-width-strip.gltf -o out.sprune", 1,
         "zero-width-strip.gltf: strand 0 has a width of 0 at point 1 (widths must be finite and > 0)"},
        {"glTF LINES of an odd number of indices", "prepare odd-lines.gltf -o out.sprune", 1,
         "odd-lines.gltf: mesh 0 primitive 0: 3 indices for LINES, not a multiple of 2"},
        {"glTF line primitives with and without _WIDTH", "prepare some-widths.gltf -o out.sprune", 1,
         "some-widths.gltf: mesh 0 primitive 1: has no _WIDTH and an earlier line primitive has"},
        {"glTF strands without widths", "prepare no-widths.gltf -o out.sprune", 1,
         "no-widths.gltf: the strands have no widths: give --width"},
        {"glTF of points only (no strands, no faces)", "prepare points-only.gltf -o out.sprune", 1,
         "points-only.gltf: no elements found: the glTF scene has no triangles and no lines"},
        {"OBJ with faces and lines", "prepare faces-and-lines.obj -o out.sprune", 1,
         "the mesh has both faces (1) and lines (1): prepare each into a file of its own"},
        // .sprune files (info verifies every checksum; prune reads a prefix).
        {".sprune empty", "info empty.sprune", 1, "truncated (expected 4096 bytes, found 0)"},
        {".sprune truncated in the header", "info cut-header.sprune", 1,
         "truncated (expected 4096 bytes, found 100)"},
        {".sprune truncated in the type table", "info cut-types.sprune", 1,
         "truncated (expected 69632 bytes, found 4126)"},
        {".sprune truncated in the checksum table", "info cut-checksums.sprune", 1,
         "truncated (expected 69632 bytes, found 8196)"},
        {".sprune truncated in the elements", "info cut-elements.sprune", 1,
         "truncated (expected 69632 bytes, found 19488)"},
        {".sprune truncated in the faces", "prune cut-faces.sprune --u 1 -o out.ply", 1,
         "truncated (expected 69632 bytes, found 31072)"},
        {".sprune truncated in the vertices", "info cut-vertices.sprune", 1,
         "truncated (expected 69632 bytes, found 51264)"},
        {".sprune missing its last byte", "info cut-last-byte.sprune", 1,
         "truncated (expected 69632 bytes, found 69631)"},
        {".sprune with bytes after the end", "info trailing.sprune", 1,
         "10 unexpected bytes after the end"},
        {".sprune with a wrong magic", "info magic.sprune", 1, "magic.sprune: not a .sprune file"},
        {".sprune of a future version", "info future.sprune", 1,
         "format version 4 is newer than this sprune supports (3)"},
        {".sprune of version 0", "info version0.sprune", 1, "invalid format version 0"},
        {".sprune flipped byte in the header", "info flip-header.sprune", 1,
         "header checksum mismatch"},
        {".sprune flipped byte in the type table", "info flip-types.sprune", 1,
         "type or checksum table checksum mismatch"},
        {".sprune flipped byte in the checksum table", "info flip-checksums.sprune", 1,
         "type or checksum table checksum mismatch"},
        {".sprune flipped byte in the elements", "prune flip-elements.sprune --u 1 -o out.ply", 1,
         "checksum mismatch (file damaged)"},
        {".sprune flipped byte in the faces", "info --verify flip-faces.sprune", 1,
         "checksum mismatch (file damaged)"},
        {".sprune flipped byte in the vertices", "info --verify flip-vertices.sprune", 1,
         "checksum mismatch (file damaged)"},
        {".sprune claiming 2^60 elements (sizes overflow)", "info overflow.sprune", 1,
         "inconsistent header: counts overflow"},
        {".sprune claiming 2^40 elements, table unchanged", "info table.sprune", 1,
         "inconsistent header: section table"},
        {".sprune claiming 2^32 elements, table consistent", "info huge.sprune", 1,
         "truncated (expected 378003267584 bytes, found 69632)"},
        {".sprune path is a folder", "info folder.sprune", 1, "folder.sprune: not a regular file"},
        {".sprune given a mesh", "info plant.ply", 1, "plant.ply: not a .sprune file"},
        {".sprune missing", "info missing.sprune", 1, "missing.sprune: cannot open"},
        // Scenes.
        {"scene JSON syntax error", "render syntax.json -o out.png", 1,
         "syntax.json:3: syntax error while parsing object key"},
        {"scene not an object", "render array.json -o out.png", 1, "scene: expected an object"},
        {"scene without objects", "render no-objects.json -o out.png", 1,
         "objects: expected a non-empty array"},
        {"scene object without a file", "render no-file.json -o out.png", 1,
         "objects[0]: missing key 'file'"},
        {"scene referencing a missing file", "render missing-file.json -o out.png", 1,
         "objects[0].file: 'nothere.sprune' does not exist"},
        {"scene referencing a mesh, not a .sprune", "render not-sprune.json -o out.png", 1,
         "plant.ply: not a .sprune file"},
        {"scene value of the wrong type", "render wrong-type.json -o out.png", 1,
         "objects[0].u: expected a number"},
        {"scene key unknown", "render unknown-key.json -o out.png", 1,
         "objects[0]: unknown key 'trasform'"},
        {"scene integer out of range", "render int-range.json -o out.png", 1,
         "image.width: integer out of range"},
        {"scene u out of range", "render scene-u.json -o out.png", 1,
         "scene-u.json: objects[0].u: must be in (0, 1] (got 2)"},
        {"scene image width negative", "render width-negative.json -o out.png", 1,
         "width-negative.json: image.width: must be in [1, 65536] (got -16)"},
        {"scene spp 0", "render spp-zero.json -o out.png", 1, "spp-zero.json: image.spp: must be in [1, 64] (got 0)"},
        {"scene fov 0", "render fov-zero.json -o out.png", 1,
         "fov-zero.json: camera.fov: must be in (0, 180) degrees (got 0)"},
        {"scene sun direction zero", "render sun-zero.json -o out.png", 1, "sun-zero.json: sun.direction: must not be zero"},
        {"scene number beyond a float", "render float-range.json -o out.png", 1,
         "float-range.json: camera.position: numbers must be within a float's range"},
        {"scene transform beyond a float", "render transform-range.json -o out.png", 1,
         "transform-range.json: objects[0].transform: must be finite"},
        {"scene transform taking the object past a float's range", "render transform-scale.json -o out.png", 1,
         "transform-scale.json: objects[0].transform: takes the object's bounds beyond a float's range"},
        {"scene camera path reaching its look-at point at frame 3", "render path.json -o frame.%02d.png", 1,
         "path.json: camera.keyframes: frame 3: camera look_at must differ from its position"},
        {"scene transform of 3 numbers", "render transform.json -o out.png", 1,
         "expected 12 or 16 numbers"},
        {"scene path is a folder", "render folder.json -o out.png", 1,
         "folder.json: not a regular file"},
        {"scene naming a FIFO", "render fifo-object.json -o out.png", 1,
         "objects[0].file: 'fifo.sprune' is not a regular file (a FIFO)"},
        {"scene naming a folder", "render folder-object.json -o out.png", 1,
         "objects[0].file: 'folder.sprune' is not a regular file (a folder)"},
        {"scene over its memory budget", "render budget.json -o out.png", 1,
         "needs an estimated 176.6 KiB (1 object, 0.0006 million triangles kept) "
         "over the memory budget of 1.0 KiB; skip it with --area on --contrast albedo, lower the resolution, or raise --memory-budget"},
        // Paths that are not regular files, each refused at once.
        {".sprune path is a FIFO (info)", "info fifo.sprune", 1, "fifo.sprune: not a regular file (a FIFO)"},
        {".sprune path is a FIFO (prune)", "prune fifo.sprune --u 0.5 -o out.ply", 1,
         "fifo.sprune: not a regular file (a FIFO)"},
        {".sprune path is a FIFO (render)", "render fifo.sprune --u 0.5 --height 16 -o out.png", 1,
         "fifo.sprune: not a regular file (a FIFO)"},
        {".sprune path is a socket", "info socket.sprune", 1, "socket.sprune: not a regular file (a socket)"},
        {".sprune path is a character device", "info device.sprune", 1,
         "device.sprune: not a regular file (a character device)"},
        {"PLY path is a FIFO", "prepare fifo.ply -o out.sprune", 1, "fifo.ply: not a regular file (a FIFO)"},
        {"PLY path is a socket", "prepare socket.ply -o out.sprune", 1,
         "socket.ply: not a regular file (a socket)"},
        {"PLY path is a character device", "prepare device.ply -o out.sprune", 1,
         "device.ply: not a regular file (a character device)"},
        {"OBJ path is a FIFO", "prepare fifo.obj -o out.sprune", 1, "fifo.obj: not a regular file (a FIFO)"},
        {"OBJ path is a character device", "prepare device.obj -o out.sprune", 1,
         "device.obj: not a regular file (a character device)"},
        {"glTF path is a FIFO", "prepare fifo.gltf -o out.sprune", 1, "fifo.gltf: not a regular file (a FIFO)"},
        {"GLB path is a FIFO", "prepare fifo.glb -o out.sprune", 1, "fifo.glb: not a regular file (a FIFO)"},
        {"glTF buffer is a FIFO", "prepare fifo-buffer.gltf -o out.sprune", 1,
         "fifo.bin: not a regular file (a FIFO)"},
        {"scene path is a FIFO", "render fifo.json -o out.png", 1, "fifo.json: not a regular file (a FIFO)"},
        {"scene path is a socket", "render socket.json -o out.png", 1,
         "socket.json: not a regular file (a socket)"},
        {"scene path is a character device", "render device.json -o out.png", 1,
         "device.json: not a regular file (a character device)"},
        {"image to compare is a FIFO", "compare fifo.png fifo.png", 1, "fifo.png: not a regular file (a FIFO)"},
        {"image to compare is a socket", "compare socket.png socket.png", 1,
         "socket.png: not a regular file (a socket)"},
        {"image to compare is a character device", "compare device.png device.png", 1,
         "device.png: not a regular file (a character device)"},
        {"image to compare is a folder", "compare folder.png folder.png", 1,
         "folder.png: not a regular file (a folder)"},
        // Flags.
        {"--u 0", prune + "--u 0", 2, "u must be in (0, 1] (got 0)"},
        {"--u 2", prune + "--u 2", 2, "u must be in (0, 1] (got 2)"},
        {"--u not a number", prune + "--u abc", 2, "u must be a number (got 'abc')"},
        {"--z negative", prune + "--z -1", 2, "z must be a finite number > 0 (got -1)"},
        {"--distance negative", prune + "--distance -3", 2, "distance must be a finite number > 0"},
        {"--u and --z together", prune + "--u 0.5 --z 3", 2, "--u excludes --z (see --help)"},
        {"--h 1", prune + "--u 0.5 --h 1", 1, "h must be a finite number greater than 1 (got 1)"},
        {"--transition 0.6", prune + "--u 0.5 --transition 0.6", 1,
         "transition must be in [0, 0.5] (got 0.6)"},
        {"--kmax 0.5", prune + "--u 0.5 --kmax 0.5", 1, "kmax must be a finite number >= 1 (got 0.5)"},
        {"--spp 2.5 (spp is M of M x M: square by construction)",
         "render plant.sprune --distance 5 --spp 2.5 -o out.png", 2,
         "Could not convert: --spp = 2.5"},
        {"--spp 0", "render plant.sprune --distance 5 --spp 0 -o out.png", 1,
         "spp must be in [1, 64] (got 0)"},
        {"--spp 65", "render plant.sprune --distance 5 --spp 65 -o out.png", 1,
         "spp must be in [1, 64] (got 65)"},
        {"--width 0", "render plant.sprune --distance 5 --width 0 -o out.png", 1,
         "width must be in [1, 65536]"},
        {"--memory-budget not a size", render + "--memory-budget lots -o out.png", 1,
         "memory size must be a number of bytes, optionally with K, M, G or T (got 'lots')"},
        {"--memory-budget under the render's estimate", render + "--memory-budget 1K -o out.png", 1,
         "over the memory budget of 1.0 KiB; skip it with --area on --contrast albedo, lower the resolution, or raise --memory-budget"},
        {"--weld -1", "prepare plant.ply -o out.sprune --weld -1", 1, "--weld must be >= 0"},
        {"--order unknown", "prepare plant.ply -o out.sprune --order sorted", 1,
         "order must be stratified or random (got 'sorted')"},
        {"prepare --no-calibrate with a calibration flag",
         "prepare plant.ply -o out.sprune --no-calibrate --directions 6", 2,
         "--no-calibrate excludes --directions"},
        {"subcommand unknown", "prepar plant.ply", 2, "unknown command 'prepar' (sprune has generate, prepare,"},
        {"subcommand of generate unknown", "generate bush -o out.ply", 2,
         "unknown command 'bush' (sprune generate has plant, landscape, field, meadow, fur)"},
        {"negative count (--leaves -5)", "generate plant --leaves -5 -o out.ply", 2,
         "--leaves: must not be negative (got -5)"},
        {"negative seed (--seed -1)", "prepare plant.ply -o out.sprune --seed -1", 2,
         "--seed: must not be negative (got -1)"},
        {"--u subnormal, every element pruned (usable)", prune + "--u 1e-310", 0,
         "plant.sprune: u = 1e-310 prunes every element (300 in the file): nothing is drawn"},
        {"one-element object pruned whole by prune (usable)", "prune one.sprune --u 0.3 -o out.ply", 0,
         "one.sprune: u = 0.3 prunes every element (1 in the file): nothing is drawn"},
        {"one-element object pruned whole by render (usable)",
         "render one.sprune --u 0.3 --height 16 --spp 1 -o out.png", 0,
         "one.sprune: u = 0.3 prunes every element (1 in the file): nothing is drawn"},
        // Outputs.
        {"prepare output is the input", "prepare plant.ply -o plant.ply", 1,
         "plant.ply: the output is the input; refusing to overwrite it"},
        {"prune output is the input", "prune plant.sprune --u 0.5 -o plant.sprune", 1,
         "plant.sprune: the output is the input; refusing to overwrite it"},
        {"prepare output folder missing", "prepare plant.ply -o nowhere/out.sprune", 1,
         "nowhere/out.sprune: cannot create a temporary file: No such file or directory"},
        {"prune output folder missing",
         prune.substr(0, prune.find("-o")) + "--u 0.5 -o nowhere/out.ply", 1,
         "nowhere/out.ply: cannot create a temporary file: No such file or directory"},
        {"render output folder missing", render + "-o nowhere/out.png", 1,
         "folder 'nowhere' does not exist"},
        {"prepare output is a folder", "prepare plant.ply -o folder", 1,
         "folder: cannot replace: Is a directory"},
        {"render output of an unknown format", render + "-o out.xyz", 1,
         "unsupported image format '.xyz'"},
        // Tiles.
        {"--tile past the last", render + "--tile 5/4 -o tile.exr", 1, "I must be in [1, 4]"},
        {"--tile 0", render + "--tile 0/4 -o tile.exr", 1, "tiles count from 1"},
        {"--tile not I/N", render + "--tile x/y -o tile.exr", 1, "expected I/N"},
        {"--tile finer than the frame", render + "--tile 1/17 -o tile.exr", 1, "cannot hold a grid"},
        {"assemble a folder without tiles", "assemble folder -o frame.png", 1, "no tile sidecars"},
        {"assemble a file that is not a sidecar", "assemble plant.ply -o frame.png", 1, "not a tile sidecar"},
    };

    std::ofstream rows;
    if (const char* table_path = std::getenv("SPRUNE_RELIABILITY_TABLE")) rows.open(table_path);
    int count = 0;
    std::map<std::string, std::pair<std::string, int>> printed;  // kind: the one line and the exit code
    for (const bad_input& row : table) {
        SCOPED_TRACE(row.kind + ": sprune " + row.args);
        const auto before = snapshot(dir.path);
        const run_result r = run_in(dir, row.args);
        EXPECT_EQ(r.code, row.code) << r.err;
        const std::string prefix = row.code == 0 ? "sprune: warning: " : "sprune: error: ";
        EXPECT_EQ(r.err.rfind(prefix, 0), 0u) << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
        EXPECT_NE(r.err.find(row.needle), std::string::npos) << r.err;
        // Nothing given is changed; a refused run creates nothing (no
        // output, no temporary).
        auto after = snapshot(dir.path);
        for (const auto& [name, bytes] : before) {
            auto it = after.find(name);
            EXPECT_TRUE(it != after.end() && it->second == bytes) << name << " changed";
        }
        for (const auto& [name, bytes] : after) {
            if (before.count(name)) continue;
            EXPECT_EQ(row.code, 0) << "a refused run created " << name;
            std::filesystem::remove(dir / name);
        }
        ++count;
        const std::string message = r.err.substr(0, r.err.find('\n'));
        printed[row.kind] = {message, r.code};
        if (rows.is_open()) {
            // A message holding a backtick is quoted with two.
            const std::string quoted = message.find('`') == std::string::npos
                                           ? "`" + message + "`"
                                           : "`` " + message + " ``";
            rows << "| " << row.kind << " | `sprune " << row.args << "` | " << quoted << " | "
                 << r.code << " | test_bad_inputs.cpp:BadInputs.Table |\n";
        }
    }
    // docs/reliability.md's table is this one: a row for every kind tried,
    // whose message (in `...`, or `` ... `` where it holds a backtick) and
    // exit code are the ones this run printed.
    const std::string doc = slurp(std::string(SPRUNE_SOURCE_DIR) + "/docs/reliability.md");
    for (const bad_input& row : table) {
        SCOPED_TRACE("docs/reliability.md, row: " + row.kind);
        const std::string start = "\n| " + row.kind + " | `sprune " + row.args + "` | ";
        const size_t at = doc.find(start);
        if (at == std::string::npos) {
            ADD_FAILURE() << "docs/reliability.md has no row for: " << row.kind;
            continue;
        }
        const size_t cell = at + start.size();
        const std::string line = doc.substr(cell, doc.find('\n', cell) - cell);
        const bool doubled = line.rfind("`` ", 0) == 0;
        const std::string open = doubled ? "`` " : "`", close = doubled ? " `` | " : "` | ";
        const size_t end = line.find(close, open.size());
        if (line.rfind(open, 0) != 0 || end == std::string::npos) {
            ADD_FAILURE() << "not a message in backticks and an exit code: " << line;
            continue;
        }
        const std::string documented = line.substr(open.size(), end - open.size());
        const std::string rest = line.substr(end + close.size());
        const std::string documented_code = rest.substr(0, rest.find(" |"));
        EXPECT_EQ(documented, printed[row.kind].first);
        EXPECT_EQ(documented_code, std::to_string(printed[row.kind].second));
    }
    EXPECT_NE(doc.find(std::to_string(count) + " kinds of bad input"), std::string::npos) << count;
}

// The usable mesh's warning holds: the zero-area element is gone from the
// file, the other kept; the one whose area overflows a float likewise.
TEST(BadInputs, ZeroAreaElementsAreSkipped) {
    temp_dir dir("zero-area");
    std::ofstream(dir / "m.ply")
        << "ply\nformat ascii 1.0\nelement vertex 9\nproperty float x\n"
           "property float y\nproperty float z\nelement face 3\n"
           "property list uchar int vertex_indices\nend_header\n"
           "0 0 0\n1 0 0\n0 1 0\n5 5 5\n6 6 6\n7 7 7\n0 0 0\n1e30 0 0\n0 1e30 0\n"
           "3 0 1 2\n3 3 4 5\n3 6 7 8\n";
    const run_result r = run_in(dir, "prepare m.ply -o m.sprune --json");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.err,
              "sprune: warning: m.ply: skipped 2 elements of zero or overflowing area (they draw "
              "nothing)\n");
    const element_set set = read_sprune(dir / "m.sprune");
    ASSERT_EQ(set.elements.size(), 1u);
    EXPECT_EQ(set.faces.size(), 1u);
    EXPECT_EQ(set.vertices.size(), 3u);
    EXPECT_FLOAT_EQ(set.elements[0].area, 0.5f);
    EXPECT_EQ(set.types[0].count, 1u);
    EXPECT_DOUBLE_EQ(set.types[0].total_area, 0.5);
}
