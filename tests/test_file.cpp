// Tests of the .sprune file: exact round trip, zero-copy prefixes, the
// on-disk layout, damage and malice detection, atomic replacement, and the
// page-touch bound of a small prefix of a large file.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <random>
#include <thread>

// Header-only, so the test recomputes checksums independently of the library.
#define XXH_INLINE_ALL
#include <xxhash.h>

#include "sprune/file.h"

namespace {

using sprune::element_record;
using sprune::element_set;
using sprune::element_type;
using sprune::face;
using sprune::vec3f;
using sprune::vertex;

// Header field offsets of format version 1 (see src/io/sprune_file.cpp).
constexpr size_t off_version = 8;
constexpr size_t off_element_count = 16;
constexpr size_t off_sections = 96;  // 6 x (offset u64, bytes u64)
constexpr size_t off_chunk_bytes = 80;
constexpr size_t off_chunk_count = 192;
constexpr size_t off_body_offset = 200;
constexpr size_t off_file_bytes = 208;
constexpr size_t off_tables_checksum = 216;
constexpr size_t off_header_checksum = 224;
constexpr size_t header_size = 4096;
enum { sec_types, sec_checksums, sec_elements, sec_faces, sec_vertices, sec_normals };

using bytes_t = std::vector<uint8_t>;

template <class T>
T load(const bytes_t& bytes, size_t offset) {
    T value;
    std::memcpy(&value, bytes.data() + offset, sizeof value);
    return value;
}
template <class T>
void store(bytes_t& bytes, size_t offset, T value) {
    std::memcpy(bytes.data() + offset, &value, sizeof value);
}
uint64_t section_offset(const bytes_t& b, int s) {
    return load<uint64_t>(b, off_sections + 16 * s);
}
uint64_t section_bytes(const bytes_t& b, int s) {
    return load<uint64_t>(b, off_sections + 16 * s + 8);
}

bytes_t read_bytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return bytes_t(std::istreambuf_iterator<char>(in), {});
}
void write_bytes(const std::string& path, const bytes_t& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
}

void reseal_header(bytes_t& b) {
    store<uint64_t>(b, off_header_checksum, 0);
    store<uint64_t>(b, off_header_checksum, XXH3_64bits(b.data(), header_size));
}
// Recomputes every checksum, as a malicious writer would.
void reseal(bytes_t& b) {
    const uint64_t body = load<uint64_t>(b, off_body_offset);
    const uint64_t chunk = load<uint64_t>(b, off_chunk_bytes);
    const uint64_t table = section_offset(b, sec_checksums);
    for (uint64_t k = 0; body + k * chunk < b.size(); ++k) {
        const uint64_t begin = body + k * chunk;
        const uint64_t end = std::min<uint64_t>(b.size(), begin + chunk);
        store<uint64_t>(b, table + 8 * k, XXH3_64bits(b.data() + begin, end - begin));
    }
    store<uint64_t>(b, off_tables_checksum,
                    XXH3_64bits(b.data() + header_size, body - header_size));
    reseal_header(b);
}

// Opens the file and reads every element; returns the error, or "".
std::string open_error(const std::string& path) {
    try {
        sprune::sprune_reader reader(path);
        reader.prefix(std::numeric_limits<uint64_t>::max());
        if (!reader.verify_all()) return "verify_all failed without prefix throwing";
        return "";
    } catch (const sprune::error& e) {
        return e.what();
    }
}

element_type make_type(const std::string& name, sprune::scale_mode mode, vec3f color,
                       uint64_t count) {
    element_type type;
    type.name = name;
    type.mode = mode;
    type.mean_color = color;
    type.mean_area = 0.25 * static_cast<double>(count) + 0.125;
    type.total_area = 1.5 * static_cast<double>(count);
    type.count = count;
    return type;
}

// Appends an element of the given faces, with local vertex indices.
void add_element(element_set& set, uint16_t type, int vertex_count,
                 std::initializer_list<std::array<uint32_t, 4>> local_faces) {
    element_record e{};
    e.first_vertex = static_cast<uint32_t>(set.vertices.size());
    e.first_face = static_cast<uint32_t>(set.faces.size());
    e.vertex_count = static_cast<uint32_t>(vertex_count);
    e.face_count = static_cast<uint32_t>(local_faces.size());
    e.type = type;
    const float k = static_cast<float>(set.elements.size());
    e.pivot = {k + 0.5f, -k, 2 * k};
    e.axis = type == 0 ? vec3f{0, 1, 0} : vec3f{};
    e.area = 0.75f + k;
    for (int v = 0; v < vertex_count; ++v) {
        const float t = static_cast<float>(set.vertices.size());
        set.vertices.push_back({{t, t * 0.5f - 3, -t}, {0.01f * t, 0.5f, 1 - 0.01f * t}});
    }
    for (const auto& f : local_faces)
        set.faces.push_back({{e.first_vertex + f[0], e.first_vertex + f[1], e.first_vertex + f[2],
                              e.first_vertex + f[3]}});
    set.elements.push_back(e);
}

// Four elements of two types: a quad, two quads sharing an edge, a
// triangle (stored as a quad) and a quad.
element_set make_small_set(bool normals) {
    element_set set;
    set.types.push_back(make_type("leaf", sprune::scale_mode::width, {0.1f, 0.6f, 0.05f}, 2));
    set.types.push_back(make_type("grass", sprune::scale_mode::uniform, {0.3f, 0.5f, 0.1f}, 2));
    add_element(set, 0, 4, {{0, 1, 2, 3}});
    add_element(set, 1, 6, {{0, 1, 2, 3}, {1, 4, 5, 2}});
    add_element(set, 0, 3, {{0, 1, 2, 2}});
    add_element(set, 1, 4, {{3, 2, 1, 0}});
    if (normals)
        for (size_t v = 0; v < set.vertices.size(); ++v)
            set.normals.push_back({0.0f, static_cast<float>(v) * 0.01f, 1.0f});
    return set;
}

// n single-quad elements on a grid.
element_set make_grid_set(uint32_t n, bool normals) {
    element_set set;
    set.types.push_back(make_type("blade", sprune::scale_mode::automatic, {0.2f, 0.4f, 0.1f}, n));
    set.elements.resize(n);
    set.faces.resize(n);
    set.vertices.resize(size_t{4} * n);
    if (normals) set.normals.resize(size_t{4} * n);
    for (uint32_t i = 0; i < n; ++i) {
        const float x = static_cast<float>(i % 1024), y = static_cast<float>(i / 1024);
        const vec3f color{0.001f * x, 0.5f, 0.001f * y};
        const vec3f corners[4] = {
            {x, y, 0}, {x + 0.5f, y, 0}, {x + 0.5f, y + 0.5f, 0}, {x, y + 0.5f, 0}};
        for (uint32_t c = 0; c < 4; ++c) {
            set.vertices[4 * i + c] = {corners[c], color};
            if (normals) set.normals[4 * i + c] = {0, 0, 1};
        }
        set.faces[i] = {{4 * i, 4 * i + 1, 4 * i + 2, 4 * i + 3}};
        element_record& e = set.elements[i];
        e = {};
        e.pivot = {x + 0.25f, y + 0.25f, 0};
        e.axis = {0, 1, 0};
        e.area = 0.25f;
        e.first_vertex = 4 * i;
        e.first_face = i;
        e.vertex_count = 4;
        e.face_count = 1;
    }
    return set;
}

template <class T>
bool same_bytes(std::span<const T> a, std::span<const T> b) {
    return a.size() == b.size() &&
           (a.empty() || std::memcmp(a.data(), b.data(), a.size_bytes()) == 0);
}
template <class T>
bool same_bytes(const std::vector<T>& a, std::span<const T> b) {
    return same_bytes(std::span<const T>(a), b);
}

void expect_same_types(const std::vector<element_type>& a, const std::vector<element_type>& b) {
    ASSERT_EQ(a.size(), b.size());
    for (size_t t = 0; t < a.size(); ++t) {
        EXPECT_EQ(a[t].name, b[t].name);
        EXPECT_EQ(a[t].mode, b[t].mode);
        EXPECT_EQ(std::memcmp(&a[t].mean_color, &b[t].mean_color, sizeof(vec3f)), 0);
        EXPECT_EQ(a[t].mean_area, b[t].mean_area);
        EXPECT_EQ(a[t].total_area, b[t].total_area);
        EXPECT_EQ(a[t].count, b[t].count);
    }
}

void expect_same_set(const element_set& a, const element_set& b) {
    expect_same_types(a.types, b.types);
    EXPECT_TRUE(same_bytes(a.elements, std::span<const element_record>(b.elements)));
    EXPECT_TRUE(same_bytes(a.faces, std::span<const face>(b.faces)));
    EXPECT_TRUE(same_bytes(a.vertices, std::span<const vertex>(b.vertices)));
    EXPECT_TRUE(same_bytes(a.normals, std::span<const vec3f>(b.normals)));
}

sprune::bounds3f bounds_of(const element_set& set) {
    sprune::bounds3f bounds;
    for (const vertex& v : set.vertices) bounds.add(v.position);
    return bounds;
}

std::vector<std::string> folder_entries(const std::string& folder) {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(folder))
        names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

std::string test_folder() {
    const auto* test = ::testing::UnitTest::GetInstance()->current_test_info();
    return "/tmp/sprune-tests-" + std::to_string(getpid()) + "-" + test->test_suite_name() + "." +
           test->name();
}

class File : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = test_folder();
        std::filesystem::remove_all(dir_);
        std::filesystem::create_directories(dir_);
    }
    void TearDown() override { std::filesystem::remove_all(dir_); }
    std::string path(const std::string& name) const { return dir_ + "/" + name; }
    std::string dir_;
};

TEST_F(File, RoundTripIsExact) {
    for (bool normals : {false, true}) {
        SCOPED_TRACE(normals ? "with normals" : "without normals");
        const element_set set = make_small_set(normals);
        const std::string file = path("small.sprune");
        sprune::write_params params;
        params.order = sprune::order_method::random;
        params.seed = 0x0123456789abcdefULL;
        params.chunk_bytes = 8192;
        sprune::write_sprune(file, set, params);

        expect_same_set(sprune::read_sprune(file), set);

        sprune::sprune_reader reader(file);
        const sprune::file_info& info = reader.info();
        EXPECT_EQ(info.version, 1u);  // no calibration section: written as version 1
        EXPECT_EQ(info.element_count, set.elements.size());
        EXPECT_EQ(info.face_count, set.faces.size());
        EXPECT_EQ(info.vertex_count, set.vertices.size());
        EXPECT_EQ(info.has_normals, normals);
        const sprune::bounds3f bounds = bounds_of(set);
        EXPECT_EQ(std::memcmp(&info.bounds, &bounds, sizeof bounds), 0);
        EXPECT_EQ(info.order, sprune::order_method::random);
        EXPECT_EQ(info.seed, params.seed);
        EXPECT_EQ(info.chunk_bytes, params.chunk_bytes);
        EXPECT_EQ(info.file_bytes, std::filesystem::file_size(file));
        EXPECT_EQ(info.file_bytes % 4096, 0u);
        expect_same_types(info.types, set.types);
        EXPECT_EQ(reader.path(), file);
        EXPECT_EQ(reader.size(), info.file_bytes);
        EXPECT_TRUE(reader.verify_all());
        EXPECT_EQ(reader.chunks_verified(), reader.chunk_total());
    }
}

TEST_F(File, EmptySetRoundTrips) {
    element_set set;
    set.types.push_back(make_type("leaf", sprune::scale_mode::automatic, {}, 0));
    const std::string file = path("empty.sprune");
    sprune::write_sprune(file, set, {});
    expect_same_set(sprune::read_sprune(file), set);
    sprune::sprune_reader reader(file);
    EXPECT_EQ(reader.info().element_count, 0u);
    EXPECT_TRUE(reader.info().bounds.empty());
    EXPECT_EQ(reader.chunk_total(), 0u);
    const sprune::element_prefix p = reader.prefix(10);
    EXPECT_TRUE(p.elements.empty() && p.faces.empty() && p.vertices.empty() && p.normals.empty());
    EXPECT_TRUE(reader.verify_all());
}

TEST_F(File, PrefixSpansArePrefixesInTheMapping) {
    const uint32_t n = 2000;
    const element_set set = make_grid_set(n, true);
    const std::string file = path("grid.sprune");
    sprune::write_params params;
    params.chunk_bytes = 4096;
    sprune::write_sprune(file, set, params);

    sprune::sprune_reader reader(file);
    EXPECT_EQ(reader.chunks_verified(), 0u);
    const auto inside = [&](const void* p, size_t bytes) {
        const auto* b = static_cast<const uint8_t*>(p);
        return b >= reader.data() && b + bytes <= reader.data() + reader.size();
    };
    for (uint64_t k :
         {uint64_t{1}, uint64_t{2}, uint64_t{17}, uint64_t{85}, uint64_t{86}, uint64_t{1000},
          uint64_t{n - 1}, uint64_t{n}, uint64_t{5000}, std::numeric_limits<uint64_t>::max()}) {
        SCOPED_TRACE(k);
        const uint64_t m = std::min<uint64_t>(k, n);
        const sprune::element_prefix p = reader.prefix(k);
        ASSERT_EQ(p.elements.size(), m);
        ASSERT_EQ(p.faces.size(), m);
        ASSERT_EQ(p.vertices.size(), 4 * m);
        ASSERT_EQ(p.normals.size(), 4 * m);
        EXPECT_TRUE(same_bytes(p.elements, std::span(set.elements).first(m)));
        EXPECT_TRUE(same_bytes(p.faces, std::span(set.faces).first(m)));
        EXPECT_TRUE(same_bytes(p.vertices, std::span(set.vertices).first(4 * m)));
        EXPECT_TRUE(same_bytes(p.normals, std::span(set.normals).first(4 * m)));
        EXPECT_TRUE(inside(p.elements.data(), p.elements.size_bytes()));
        EXPECT_TRUE(inside(p.faces.data(), p.faces.size_bytes()));
        EXPECT_TRUE(inside(p.vertices.data(), p.vertices.size_bytes()));
        EXPECT_TRUE(inside(p.normals.data(), p.normals.size_bytes()));
        if (k == 1) {
            // One element, face, four vertices and normals: one chunk each.
            EXPECT_EQ(reader.chunks_verified(), 4u);
        }
    }
    EXPECT_EQ(reader.prefix(0).elements.size(), 0u);
    EXPECT_EQ(reader.chunks_verified(), reader.chunk_total());
}

TEST_F(File, PrefixOfMixedElementsOwnsTheirGeometry) {
    const element_set set = make_small_set(true);
    const std::string file = path("small.sprune");
    sprune::write_sprune(file, set, {});
    sprune::sprune_reader reader(file);
    // Vertices and faces owned by the first k elements of make_small_set.
    const uint64_t faces[] = {0, 1, 3, 4, 5}, vertices[] = {0, 4, 10, 13, 17};
    for (uint64_t k = 0; k <= 4; ++k) {
        const sprune::element_prefix p = reader.prefix(k);
        EXPECT_EQ(p.elements.size(), k);
        EXPECT_EQ(p.faces.size(), faces[k]);
        EXPECT_EQ(p.vertices.size(), vertices[k]);
        EXPECT_EQ(p.normals.size(), vertices[k]);
        EXPECT_TRUE(same_bytes(p.faces, std::span(set.faces).first(faces[k])));
        EXPECT_TRUE(same_bytes(p.vertices, std::span(set.vertices).first(vertices[k])));
    }
}

TEST_F(File, ConcurrentPrefixesAgree) {
    const uint32_t n = 20000;
    const element_set set = make_grid_set(n, false);
    const std::string file = path("grid.sprune");
    sprune::write_params params;
    params.chunk_bytes = 4096;
    sprune::write_sprune(file, set, params);
    sprune::sprune_reader reader(file);
    std::vector<std::thread> threads;
    std::vector<int> good(8, 0);
    for (int t = 0; t < 8; ++t)
        threads.emplace_back([&, t] {
            for (uint64_t k = 1 + t; k <= n; k += 997 + t) {
                const sprune::element_prefix p = reader.prefix(k);
                if (p.elements.size() != k || p.vertices.size() != 4 * k ||
                    !same_bytes(p.vertices, std::span(set.vertices).first(4 * k)))
                    return;
            }
            good[t] = 1;
        });
    for (std::thread& thread : threads) thread.join();
    for (int t = 0; t < 8; ++t) EXPECT_EQ(good[t], 1) << "thread " << t;
    EXPECT_TRUE(reader.verify_all());
    EXPECT_EQ(reader.chunks_verified(), reader.chunk_total());
}

TEST_F(File, OutputIsDeterministic) {
    const element_set set = make_grid_set(3000, true);
    sprune::write_params params;
    params.seed = 42;
    sprune::write_sprune(path("a.sprune"), set, params);
    sprune::write_sprune(path("b.sprune"), set, params);
    const bytes_t a = read_bytes(path("a.sprune")), b = read_bytes(path("b.sprune"));
    ASSERT_FALSE(a.empty());
    EXPECT_TRUE(a == b);
}

TEST_F(File, LayoutMatchesTheFormat) {
    const element_set set = make_grid_set(3000, true);
    sprune::write_params params;
    params.chunk_bytes = 3 * 4096;
    const std::string file = path("grid.sprune");
    sprune::write_sprune(file, set, params);
    const bytes_t b = read_bytes(file);
    const uint8_t magic[8] = {0x89, 'S', 'P', 'R', '\r', '\n', 0x1a, '\n'};
    EXPECT_EQ(std::memcmp(b.data(), magic, 8), 0);
    EXPECT_EQ(load<uint32_t>(b, off_version), 1u);
    EXPECT_EQ(load<uint64_t>(b, off_element_count), 3000u);
    EXPECT_EQ(load<uint64_t>(b, off_file_bytes), b.size());
    EXPECT_EQ(b.size() % 4096, 0u);
    EXPECT_EQ(section_offset(b, sec_types), 4096u);
    EXPECT_EQ(section_bytes(b, sec_types), 72u);
    const uint64_t record_bytes[] = {72, 8, 48, 16, 24, 12};
    const uint64_t counts[] = {1, 0, 3000, 3000, 12000, 12000};
    for (int s = 0; s < 6; ++s) {
        SCOPED_TRACE(s);
        EXPECT_EQ(section_offset(b, s) % 4096, 0u);
        if (s != sec_checksums) {
            EXPECT_EQ(section_bytes(b, s), counts[s] * record_bytes[s]);
        }
        if (s > 0) {
            const uint64_t previous_end = section_offset(b, s - 1) + section_bytes(b, s - 1);
            EXPECT_EQ(section_offset(b, s), (previous_end + 4095) / 4096 * 4096);
        }
    }
    const uint64_t body = load<uint64_t>(b, off_body_offset);
    EXPECT_EQ(body, section_offset(b, sec_elements));
    const uint64_t chunks = load<uint64_t>(b, off_chunk_count);
    EXPECT_EQ(chunks, (b.size() - body + params.chunk_bytes - 1) / params.chunk_bytes);
    EXPECT_EQ(section_bytes(b, sec_checksums), 8 * chunks);
    // The data sections are the arrays, byte for byte.
    EXPECT_EQ(std::memcmp(b.data() + section_offset(b, sec_elements), set.elements.data(),
                          section_bytes(b, sec_elements)),
              0);
    EXPECT_EQ(std::memcmp(b.data() + section_offset(b, sec_vertices), set.vertices.data(),
                          section_bytes(b, sec_vertices)),
              0);
    // Resealing an intact file changes nothing: the checksums are as specified.
    bytes_t resealed = b;
    reseal(resealed);
    EXPECT_TRUE(resealed == b);
}

TEST_F(File, EveryByteFlipIsDetected) {
    const std::string file = path("small.sprune");
    sprune::write_params params;
    params.chunk_bytes = 4096;
    sprune::write_sprune(file, make_small_set(true), params);
    const bytes_t good = read_bytes(file);
    ASSERT_EQ(good.size(), 7u * 4096);  // header, 6 sections of one page
    const int fd = ::open(file.c_str(), O_WRONLY);
    ASSERT_GE(fd, 0);
    // Every byte of the header fields and the sections' data, and every
    // 61st byte of the zero padding (where all bytes are alike).
    const auto is_data = [&](size_t i) {
        if (i < 232) return true;
        for (int s = 0; s < 6; ++s)
            if (i >= section_offset(good, s) &&
                i < section_offset(good, s) + section_bytes(good, s))
                return true;
        return false;
    };
    size_t failures = 0, flips = 0;
    for (size_t i = 0; i < good.size(); ++i) {
        if (!is_data(i) && i % 61 != 0) continue;
        ++flips;
        const uint8_t flipped = good[i] ^ static_cast<uint8_t>(1u << (i % 8));
        ASSERT_EQ(::pwrite(fd, &flipped, 1, static_cast<off_t>(i)), 1);
        const std::string message = open_error(file);
        ASSERT_EQ(::pwrite(fd, &good[i], 1, static_cast<off_t>(i)), 1);
        const char* expected = i < 8 ? "not a .sprune file" : i < 12 ? "version" : "checksum";
        if (message.find(expected) == std::string::npos) {
            if (++failures <= 10)
                ADD_FAILURE() << "byte " << i << ": expected '" << expected << "', got '" << message
                              << "'";
        }
    }
    ::close(fd);
    EXPECT_EQ(failures, 0u) << "of " << flips << " flips";
    EXPECT_GT(flips, 1500u);
    EXPECT_EQ(open_error(file), "");
}

TEST_F(File, DamageInEachSectionIsReportedWhereItIsRead) {
    const std::string file = path("grid.sprune");
    sprune::write_params params;
    params.chunk_bytes = 4096;
    sprune::write_sprune(file, make_grid_set(2000, true), params);
    const bytes_t good = read_bytes(file);
    // Header and tables are checked at open.
    for (size_t offset : {size_t{off_element_count}, size_t{150}, size_t{3000},
                          size_t{section_offset(good, sec_types) + 3},
                          size_t{section_offset(good, sec_checksums) + 9}}) {
        bytes_t b = good;
        b[offset] ^= 0x40;
        write_bytes(file, b);
        try {
            sprune::sprune_reader reader(file);
            ADD_FAILURE() << "open accepted damage at " << offset;
        } catch (const sprune::error& e) {
            EXPECT_NE(std::string(e.what()).find("checksum"), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
        }
    }
    // Data sections are checked lazily: open succeeds, the prefix that
    // exposes the chunk fails, a shorter prefix (elements only) does not.
    for (int s : {sec_elements, sec_faces, sec_vertices, sec_normals}) {
        SCOPED_TRACE(s);
        bytes_t b = good;
        const uint64_t offset = section_offset(good, s) + section_bytes(good, s) / 2;
        b[offset] ^= 0x01;
        write_bytes(file, b);
        sprune::sprune_reader reader(file);
        if (s != sec_elements) {
            EXPECT_EQ(reader.prefix(1).elements.size(), 1u);
        }
        const uint64_t chunk = (offset - load<uint64_t>(b, off_body_offset)) / 4096;
        try {
            reader.prefix(2000);
            ADD_FAILURE() << "prefix accepted damage";
        } catch (const sprune::error& e) {
            EXPECT_NE(
                std::string(e.what()).find("chunk " + std::to_string(chunk) + " checksum mismatch"),
                std::string::npos)
                << e.what();
        }
        EXPECT_FALSE(reader.verify_all());
        EXPECT_THROW(sprune::read_sprune(file), sprune::error);
    }
    // Damage in the padding after the last section is caught too.
    bytes_t b = good;
    // Not empty, said to GCC as well: without it, GCC 12 warns, falsely, that
    // back() may index -1 (-Warray-bounds).
    ASSERT_FALSE(b.empty());
    b.back() ^= 0x80;
    write_bytes(file, b);
    sprune::sprune_reader reader(file);
    EXPECT_FALSE(reader.verify_all());
}

TEST_F(File, TruncationIsDetected) {
    const std::string file = path("grid.sprune");
    sprune::write_sprune(file, make_grid_set(700, true), {});
    const bytes_t good = read_bytes(file);
    std::vector<size_t> sizes = {
        0, 1, 7, 8, 11, 12, 100, 4095, 4096, 4097, good.size() - 4096, good.size() - 1};
    for (int s = 0; s < 6; ++s) {
        sizes.push_back(section_offset(good, s));
        sizes.push_back(section_offset(good, s) + section_bytes(good, s) / 2);
        sizes.push_back(section_offset(good, s) + section_bytes(good, s));
    }
    for (size_t size : sizes) {
        if (size >= good.size()) continue;
        SCOPED_TRACE(size);
        write_bytes(file, bytes_t(good.begin(), good.begin() + static_cast<ptrdiff_t>(size)));
        const std::string message = open_error(file);
        EXPECT_NE(message.find("truncated"), std::string::npos) << message;
        if (size >= 4096) {
            EXPECT_NE(message.find("expected " + std::to_string(good.size()) + " bytes, found " +
                                   std::to_string(size)),
                      std::string::npos)
                << message;
        }
    }
    bytes_t longer = good;
    longer.resize(good.size() + 4096);
    write_bytes(file, longer);
    EXPECT_NE(open_error(file), "");
}

TEST_F(File, NewerVersionIsRefused) {
    const std::string file = path("small.sprune");
    sprune::write_sprune(file, make_small_set(false), {});
    bytes_t b = read_bytes(file);
    store<uint32_t>(b, off_version, 4);
    reseal_header(b);
    write_bytes(file, b);
    EXPECT_EQ(open_error(file), file + ": format version 4 is newer than this sprune supports (3)");
}

TEST_F(File, VersionTwoNeedsItsCalibrationSectionAndVersionOneNone) {
    const std::string file = path("small.sprune");
    sprune::write_sprune(file, make_small_set(false), {});
    const bytes_t good = read_bytes(file);
    bytes_t b = good;
    store<uint32_t>(b, off_version, 2);  // a version 2 header with no section
    reseal_header(b);
    write_bytes(file, b);
    EXPECT_EQ(open_error(file), file + ": inconsistent header: calibration section (file damaged)");
    b = good;
    store<uint64_t>(b, 240, 64);  // a version 1 header naming a section
    reseal_header(b);
    write_bytes(file, b);
    EXPECT_EQ(open_error(file), file + ": inconsistent header: calibration section in a version 1 file (file damaged)");
}

TEST_F(File, OtherFilesAreNotSpruneFiles) {
    const std::string file = path("other");
    write_bytes(file, bytes_t{'p', 'l', 'y', '\n', 'f', 'o', 'r', 'm', 'a', 't', '\n'});
    EXPECT_EQ(open_error(file), file + ": not a .sprune file");
    bytes_t noise(10000);
    for (size_t i = 0; i < noise.size(); ++i)
        noise[i] = static_cast<uint8_t>(i * 2654435761u >> 13);
    write_bytes(file, noise);
    EXPECT_EQ(open_error(file), file + ": not a .sprune file");

    // Text-mode damage: CR LF turned into LF, or LF into CR LF.
    sprune::write_sprune(file, make_small_set(false), {});
    const bytes_t good = read_bytes(file);
    bytes_t unix_lines, dos_lines;
    for (size_t i = 0; i < good.size(); ++i) {
        if (!(good[i] == '\r' && i + 1 < good.size() && good[i + 1] == '\n'))
            unix_lines.push_back(good[i]);
        if (good[i] == '\n' && (i == 0 || good[i - 1] != '\r')) dos_lines.push_back('\r');
        dos_lines.push_back(good[i]);
    }
    write_bytes(file, unix_lines);
    EXPECT_EQ(open_error(file), file + ": not a .sprune file");
    write_bytes(file, dos_lines);
    EXPECT_EQ(open_error(file), file + ": not a .sprune file");

    EXPECT_NE(open_error(path("missing.sprune")).find("missing.sprune"), std::string::npos);
    EXPECT_NE(open_error(dir_).find("not a regular file"), std::string::npos);
}

// Files with valid checksums but records that would lead a reader out of
// bounds: the reader must refuse them, not trust them.
TEST_F(File, CraftedRecordsAreRejected) {
    const std::string file = path("grid.sprune");
    sprune::write_sprune(file, make_grid_set(300, false), {});
    const bytes_t good = read_bytes(file);
    const uint64_t records = section_offset(good, sec_elements);
    const uint64_t faces = section_offset(good, sec_faces);
    const auto record_field = [&](uint64_t element, size_t field) {
        return records + 48 * element + field;
    };
    constexpr size_t f_first_vertex = 28, f_first_face = 32, f_vertex_count = 36, f_face_count = 40,
                     f_type = 44;
    struct tamper {
        const char* what;
        uint64_t offset;
        uint32_t value;
        uint64_t first_bad;  // prefix(first_bad) succeeds, prefix(first_bad + 1) fails
    };
    const tamper tampers[] = {
        {"gap in vertices", record_field(120, f_first_vertex), 481, 120},
        {"overlapping faces", record_field(7, f_first_face), 6, 7},
        {"huge vertex count", record_field(299, f_vertex_count), 0xffffffffu, 299},
        {"huge face count", record_field(40, f_face_count), 0xfffffff0u, 40},
        {"bad type", record_field(3, f_type), 1, 3},
        {"face uses another element's vertex", faces + 16 * 50 + 8, 4 * 51, 50},
        {"face index out of range", faces + 16 * 0 + 4, 0xffffffffu, 0},
    };
    for (const tamper& t : tampers) {
        SCOPED_TRACE(t.what);
        bytes_t b = good;
        store<uint32_t>(b, t.offset, t.value);  // the type field: type = value, reserved = 0
        reseal(b);
        write_bytes(file, b);
        sprune::sprune_reader reader(file);
        EXPECT_EQ(reader.prefix(t.first_bad).elements.size(), t.first_bad);
        EXPECT_THROW(reader.prefix(t.first_bad + 1), sprune::error);
        EXPECT_THROW(reader.prefix(300), sprune::error);
        EXPECT_FALSE(reader.verify_all());
        EXPECT_THROW(sprune::read_sprune(file), sprune::error);
    }
    // Header counts that would overflow or point outside the file.
    const std::pair<size_t, uint64_t> header_tampers[] = {
        {off_element_count, uint64_t{1} << 60},
        {off_element_count, std::numeric_limits<uint64_t>::max()},
        {off_element_count, 301},
        {off_sections + 16 * sec_faces, 4096},
        {off_sections + 16 * sec_vertices + 8, uint64_t{1} << 40},
        {off_chunk_bytes, 4096 * 3 + 1},
        {off_chunk_bytes, 0},
        {off_file_bytes, 1u << 20},
    };
    for (const auto& [offset, value] : header_tampers) {
        SCOPED_TRACE(offset);
        bytes_t b = good;
        store<uint64_t>(b, offset, value);
        reseal_header(b);
        write_bytes(file, b);
        EXPECT_NE(open_error(file).find("inconsistent header"), std::string::npos)
            << open_error(file);
    }
}

// Random damage to records and faces, resealed so that every checksum
// passes: each prefix must either be refused or satisfy the invariants
// downstream code relies on. (Run under the sanitizer build, any read out
// of bounds is reported.)
TEST_F(File, RandomCraftedDamageIsRefusedOrHarmless) {
    const std::string file = path("grid.sprune");
    sprune::write_sprune(file, make_grid_set(200, true), {});
    const bytes_t good = read_bytes(file);
    const uint64_t records = section_offset(good, sec_elements);
    const uint64_t data_end = section_offset(good, sec_faces) + section_bytes(good, sec_faces);
    std::mt19937_64 random(12345);
    int refused = 0, accepted = 0;
    for (int trial = 0; trial < 400; ++trial) {
        bytes_t b = good;
        // Elements and faces, including the padding between them.
        for (int k = 0; k < 1 + trial % 4; ++k) {
            const uint64_t offset = records + random() % (data_end - records);
            b[offset] = static_cast<uint8_t>(random());
        }
        reseal(b);
        write_bytes(file, b);
        sprune::sprune_reader reader(file);
        const uint64_t count = random() % 201;
        try {
            const sprune::element_prefix p = reader.prefix(count);
            ++accepted;
            ASSERT_EQ(p.elements.size(), count);
            uint64_t next_vertex = 0, next_face = 0;
            for (const element_record& e : p.elements) {
                ASSERT_EQ(e.first_vertex, next_vertex);
                ASSERT_EQ(e.first_face, next_face);
                ASSERT_LT(e.type, reader.info().types.size());
                next_vertex += e.vertex_count;
                next_face += e.face_count;
                for (uint64_t f = e.first_face; f < next_face; ++f)
                    for (uint32_t index : p.faces[f].v) {
                        ASSERT_GE(index, e.first_vertex);
                        ASSERT_LT(index, next_vertex);
                    }
            }
            ASSERT_EQ(p.faces.size(), next_face);
            ASSERT_EQ(p.vertices.size(), next_vertex);
            ASSERT_EQ(p.normals.size(), next_vertex);
        } catch (const sprune::error& e) {
            ++refused;
            EXPECT_NE(std::string(e.what()).find("damaged"), std::string::npos) << e.what();
        }
    }
    // Both outcomes occur: damage past the prefix is harmless.
    EXPECT_GT(refused, 0);
    EXPECT_GT(accepted, 0);
}

TEST_F(File, WritingReplacesAnExistingFile) {
    const std::string file = path("plant.sprune");
    sprune::write_sprune(file, make_grid_set(100, false), {});
    const element_set second = make_small_set(true);
    sprune::write_sprune(file, second, {});
    expect_same_set(sprune::read_sprune(file), second);
    EXPECT_EQ(folder_entries(dir_), std::vector<std::string>{"plant.sprune"});
}

TEST_F(File, FailedWritesLeaveTheOldFile) {
    const std::string file = path("plant.sprune");
    sprune::write_sprune(file, make_small_set(false), {});
    const bytes_t old = read_bytes(file);
    const auto expect_untouched = [&] {
        EXPECT_TRUE(read_bytes(file) == old);
        EXPECT_EQ(folder_entries(dir_), std::vector<std::string>{"plant.sprune"});
    };

    // A set that fails validation.
    element_set bad = make_grid_set(100, false);
    bad.elements[50].type = 1;
    EXPECT_THROW(sprune::write_sprune(file, bad, {}), sprune::error);
    expect_untouched();

    // A write that fails half way: the file-size limit makes it fail with
    // EFBIG, as a full disk fails with ENOSPC.
    rlimit saved;
    ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
    auto old_handler = signal(SIGXFSZ, SIG_IGN);
    rlimit limited = saved;
    limited.rlim_cur = 64 * 1024;
    ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &limited), 0);
    std::string message;
    try {
        sprune::write_sprune(file, make_grid_set(5000, true), {});
    } catch (const sprune::error& e) {
        message = e.what();
    }
    setrlimit(RLIMIT_FSIZE, &saved);
    signal(SIGXFSZ, old_handler);
    EXPECT_NE(message.find(file), std::string::npos) << message;
    EXPECT_NE(message.find(std::strerror(EFBIG)), std::string::npos) << message;
    expect_untouched();

    // A destination that is a folder.
    std::filesystem::create_directory(path("folder"));
    EXPECT_THROW(sprune::write_sprune(path("folder"), make_small_set(false), {}), sprune::error);
    std::filesystem::remove(path("folder"));
    expect_untouched();

    // A destination in a missing folder.
    const std::string missing = path("missing/plant.sprune");
    try {
        sprune::write_sprune(missing, make_small_set(false), {});
        ADD_FAILURE() << "wrote into a missing folder";
    } catch (const sprune::error& e) {
        EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find(std::strerror(ENOENT)), std::string::npos) << e.what();
    }
    expect_untouched();
}

TEST_F(File, WriterRejectsInvalidSetsAndLeavesInputAlone) {
    const element_set base = make_small_set(true);
    const std::vector<
        std::pair<const char*, std::function<void(element_set&, sprune::write_params&)>>>
        cases = {
            {"type out of range", [](element_set& s, auto&) { s.elements[2].type = 2; }},
            {"gap in vertices", [](element_set& s, auto&) { s.elements[1].first_vertex += 1; }},
            {"gap in faces", [](element_set& s, auto&) { s.elements[3].first_face = 3; }},
            {"first element not at 0",
             [](element_set& s, auto&) { s.elements[0].first_vertex = 1; }},
            {"face outside its element", [](element_set& s, auto&) { s.faces[0].v[2] = 5; }},
            {"face index past the end", [](element_set& s, auto&) { s.faces[4].v[3] = 1000; }},
            {"vertex not owned",
             [](element_set& s, auto&) {
                 s.vertices.push_back({});
                 s.normals.push_back({});
             }},
            {"face not owned",
             [](element_set& s, auto&) {
                 s.faces.push_back({{0, 1, 2, 3}});
             }},
            {"element past the end", [](element_set& s, auto&) { s.elements[3].vertex_count = 5; }},
            {"normals count", [](element_set& s, auto&) { s.normals.pop_back(); }},
            {"long type name",
             [](element_set& s, auto&) { s.types[0].name = std::string(32, 'x'); }},
            {"NUL in type name",
             [](element_set& s, auto&) { s.types[1].name = std::string("a\0b", 3); }},
            {"unknown scale mode",
             [](element_set& s, auto&) { s.types[0].mode = static_cast<sprune::scale_mode>(7); }},
            {"too many types", [](element_set& s, auto&) { s.types.resize(65537); }},
            {"chunk size not a page multiple", [](element_set&, auto& p) { p.chunk_bytes = 5000; }},
            {"chunk size zero", [](element_set&, auto& p) { p.chunk_bytes = 0; }},
            {"unknown order",
             [](element_set&, auto& p) { p.order = static_cast<sprune::order_method>(5); }},
        };
    for (const auto& [what, mutate] : cases) {
        SCOPED_TRACE(what);
        element_set set = base;
        sprune::write_params params;
        mutate(set, params);
        const element_set copy = set;
        EXPECT_THROW(sprune::write_sprune(path("bad.sprune"), set, params), sprune::error);
        expect_same_set(set, copy);
        EXPECT_TRUE(folder_entries(dir_).empty());
    }
    // A 31-byte name is fine; and writing does not modify its input.
    element_set set = base;
    set.types[0].name = std::string(31, 'y');
    const element_set copy = set;
    sprune::write_sprune(path("good.sprune"), set, {});
    expect_same_set(set, copy);
    expect_same_set(sprune::read_sprune(path("good.sprune")), set);
}

// The requirement: a prefix of u = 0.01 of a file of ten million
// elements touches at most 2% of its pages.
TEST(FileLarge, PrefixTouchesFewPages) {
    const std::string dir = test_folder();
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    struct cleanup {
        std::string dir;
        ~cleanup() { std::filesystem::remove_all(dir); }
    } remove_at_end{dir};
    struct statvfs fs;
    ASSERT_EQ(statvfs(dir.c_str(), &fs), 0);
    if (static_cast<double>(fs.f_bavail) * fs.f_frsize < 4e9)
        GTEST_SKIP() << "needs 4 GB free in /tmp";

    const uint32_t n = 10'000'000;
    const uint64_t kept = n / 100;  // u = 0.01
    const std::string file = dir + "/large.sprune";
    double write_seconds = 0;
    {
        const element_set set = make_grid_set(n, false);
        const auto start = std::chrono::steady_clock::now();
        sprune::write_sprune(file, set, {});
        write_seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    const uint64_t file_bytes = std::filesystem::file_size(file);
    std::cout << "[ sprune ] wrote " << n << " elements, " << file_bytes << " bytes, in "
              << write_seconds << " s\n";
    RecordProperty("write_seconds", std::to_string(write_seconds));

    const uint64_t pages = (file_bytes + 4095) / 4096;
    const auto resident_pages = [&](const uint8_t* data) {
        std::vector<unsigned char> residency(pages);
        EXPECT_EQ(mincore(const_cast<uint8_t*>(data), file_bytes, residency.data()), 0);
        uint64_t resident = 0;
        for (unsigned char r : residency) resident += r & 1;
        return resident;
    };
    {
        // Drop the file from the page cache, and check that it is gone.
        const int fd = ::open(file.c_str(), O_RDONLY);
        ASSERT_GE(fd, 0);
        ASSERT_EQ(fdatasync(fd), 0);
        ASSERT_EQ(posix_fadvise(fd, 0, 0, POSIX_FADV_DONTNEED), 0);
        void* map = mmap(nullptr, file_bytes, PROT_READ, MAP_SHARED, fd, 0);
        ASSERT_NE(map, MAP_FAILED);
        const uint64_t resident = resident_pages(static_cast<const uint8_t*>(map));
        munmap(map, file_bytes);
        ::close(fd);
        if (resident > pages / 1000)
            GTEST_SKIP() << "the kernel kept " << resident << " of " << pages
                         << " pages cached after POSIX_FADV_DONTNEED";
    }

    sprune::sprune_reader reader(file);
    const sprune::element_prefix p = reader.prefix(kept);
    ASSERT_EQ(p.elements.size(), kept);
    ASSERT_EQ(p.faces.size(), kept);
    ASSERT_EQ(p.vertices.size(), 4 * kept);
    uint64_t sum = 0;
    const auto touch = [&sum](const void* data, size_t bytes) {
        const auto* b = static_cast<const uint8_t*>(data);
        for (size_t i = 0; i < bytes; ++i) sum += b[i];
    };
    touch(p.elements.data(), p.elements.size_bytes());
    touch(p.faces.data(), p.faces.size_bytes());
    touch(p.vertices.data(), p.vertices.size_bytes());
    EXPECT_NE(sum, 0u);

    const uint64_t resident = resident_pages(reader.data());
    const double percent = 100.0 * static_cast<double>(resident) / static_cast<double>(pages);
    std::cout << "[ sprune ] prefix of " << kept << " of " << n << " elements: " << resident
              << " of " << pages << " pages resident (" << percent << "%)\n";
    RecordProperty("resident_percent", std::to_string(percent));
    EXPECT_LE(resident, pages / 50);
}

}  // namespace
