// The .sprune file: writer (atomic, streamed) and memory-mapped reader.
//
// Layout, version 1. Little-endian; every section starts on a 4096-byte
// boundary and the gaps (and the end of the file) are padded with zeros.
//
//   offset 0     header, 4096 bytes (raw_header below, then zeros)
//   4096         type table: type_count records of 72 bytes (raw_type)
//   aligned      checksum table: chunk_count u64 checksums
//   aligned      elements: element_count element_records (48 bytes)   <- body starts here
//   aligned      faces: face_count faces (16 bytes)
//   aligned      vertices: vertex_count vertices (24 bytes)
//   aligned      normals: vertex_count vec3f (12 bytes) if has_normals, else 0 bytes
//   aligned      widths: vertex_count floats (4 bytes) if has_strands (version 3), else 0 bytes
//   file_bytes   end, a multiple of 4096
//
// Checksums are XXH3_64bits (seed 0), in three layers that together cover
// every byte of the file:
//   - header_checksum: the 4096 header bytes with that field zeroed;
//   - tables_checksum (in the header): bytes [4096, body_offset), i.e. the
//     type table, the checksum table and their padding; checked at open;
//   - one checksum per chunk of the body [body_offset, file_bytes): chunk k
//     covers [body_offset + k*chunk_bytes, min(that + chunk_bytes, file_bytes)),
//     so the last chunk is shorter (never padded beyond file_bytes).
//     Chunks are verified lazily, the first time a prefix exposes them.
//
// The section table in the header is redundant: the reader recomputes the
// layout from the counts and refuses a file whose table disagrees, so a
// damaged or malicious header cannot point anywhere but the computed layout.
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string_view>

#include "sprune/file.h"
#include "sprune/text_file.h"

namespace sprune {
namespace {

static_assert(std::endian::native == std::endian::little, "the .sprune format is little-endian");

constexpr uint64_t page_bytes = 4096;
constexpr uint32_t header_bytes = 4096;
// Catches text-mode damage the way PNG's signature does: a high-bit byte
// (7-bit transfer), CR LF (line-ending conversion), ^Z (DOS end of file), LF.
constexpr uint8_t file_magic[8] = {0x89, 'S', 'P', 'R', '\r', '\n', 0x1a, '\n'};
constexpr uint32_t flag_has_normals = 1;
constexpr uint32_t flag_has_strands = 2;  // version 3
constexpr uint64_t max_chunk_bytes = uint64_t{1} << 30;
constexpr uint64_t max_type_count = uint64_t{std::numeric_limits<uint16_t>::max()} + 1;
constexpr uint64_t max_u32_count = uint64_t{std::numeric_limits<uint32_t>::max()};

enum section_id { sec_types, sec_checksums, sec_elements, sec_faces, sec_vertices, sec_normals, sec_widths };
constexpr int section_count = 7;
constexpr int body_sections = section_count - sec_elements;

struct raw_section {
    uint64_t offset;
    uint64_t bytes;
};

struct raw_header {
    uint8_t magic[8];        // 0
    uint32_t version;        // 8
    uint32_t header_bytes;   // 12: 4096
    uint64_t element_count;  // 16
    uint64_t face_count;     // 24
    uint64_t vertex_count;   // 32
    uint32_t flags;          // 40: bit 0 has_normals; others zero
    uint32_t order;          // 44: order_method
    float bounds[6];         // 48: lo xyz, hi xyz of all vertices
    uint64_t seed;           // 72
    uint64_t chunk_bytes;    // 80: multiple of 4096
    uint32_t type_count;     // 88
    uint32_t reserved;       // 92: zero
    raw_section
        sections[sec_widths];     // 96: types, checksums, elements, faces, vertices, normals
    uint64_t chunk_count;         // 192
    uint64_t body_offset;         // 200: = sections[elements].offset
    uint64_t file_bytes;          // 208
    uint64_t tables_checksum;     // 216
    uint64_t header_checksum;     // 224
    raw_section calibration;      // 232: version 2: the calibration section (offset, bytes); version 1: zero
    uint64_t calibration_checksum;  // 248: XXH3-64 of the calibration section's bytes
    raw_section widths;           // 256: version 3: the widths section (offset, bytes); else zero
};
static_assert(sizeof(raw_header) == 272);
static_assert(offsetof(raw_header, sections) == 96);
static_assert(offsetof(raw_header, header_checksum) == 224);

struct raw_type {
    char name[32];  // NUL-padded, at most 31 bytes
    uint32_t mode;  // scale_mode
    float mean_color[3];
    double mean_area;
    double total_area;
    uint64_t count;
};
static_assert(sizeof(raw_type) == 72);

std::string system_error(const std::string& path, const char* what) {
    return path + ": " + what + ": " + std::strerror(errno);
}

// Overflow-checked arithmetic; returns false on overflow.
bool checked_mul(uint64_t a, uint64_t b, uint64_t& out) {
    return !__builtin_mul_overflow(a, b, &out);
}
bool checked_add(uint64_t a, uint64_t b, uint64_t& out) {
    return !__builtin_add_overflow(a, b, &out);
}
bool checked_align(uint64_t a, uint64_t& out) {
    if (!checked_add(a, page_bytes - 1, out)) return false;
    out &= ~(page_bytes - 1);
    return true;
}

struct file_layout {
    raw_section sections[section_count] = {};
    uint64_t chunk_count = 0;
    uint64_t body_offset = 0;
    uint64_t file_bytes = 0;
};

// The only layout a file with these counts may have. False on overflow.
// A file without strands has a widths section of 0 bytes at its end, so its
// other sections and its size are those of a version 1 or 2 file.
bool compute_layout(uint64_t type_count, uint64_t element_count, uint64_t face_count,
                    uint64_t vertex_count, bool has_normals, bool has_strands, uint64_t chunk_bytes,
                    file_layout& layout) {
    const uint64_t record_bytes[section_count] = {sizeof(raw_type),       sizeof(uint64_t),
                                                  sizeof(element_record), sizeof(face),
                                                  sizeof(vertex),         sizeof(vec3f),
                                                  sizeof(float)};
    const uint64_t counts[section_count] = {type_count,   0, element_count, face_count,
                                            vertex_count, has_normals ? vertex_count : 0,
                                            has_strands ? vertex_count : 0};
    uint64_t bytes[section_count];
    for (int s = 0; s < section_count; ++s)
        if (!checked_mul(counts[s], record_bytes[s], bytes[s])) return false;
    // The body's size does not depend on where it starts (it starts aligned),
    // so the chunk count, hence the checksum table's size, comes first.
    uint64_t body_bytes = 0;
    for (int s = sec_elements; s < section_count; ++s) {
        uint64_t aligned;
        if (!checked_align(bytes[s], aligned) || !checked_add(body_bytes, aligned, body_bytes))
            return false;
    }
    layout.chunk_count = body_bytes / chunk_bytes + (body_bytes % chunk_bytes != 0);
    bytes[sec_checksums] = layout.chunk_count * sizeof(uint64_t);  // <= body_bytes / 512
    uint64_t offset = header_bytes;
    for (int s = 0; s < section_count; ++s) {
        layout.sections[s] = {offset, bytes[s]};
        if (!checked_add(offset, bytes[s], offset) || !checked_align(offset, offset)) return false;
    }
    layout.body_offset = layout.sections[sec_elements].offset;
    layout.file_bytes = offset;
    return true;
}

bounds3f vertex_bounds(const std::vector<vertex>& vertices) {
    bounds3f bounds;
    for (const vertex& v : vertices) bounds.add(v.position);
    return bounds;
}

void validate_set(const std::string& path, const element_set& set, const write_params& params) {
    auto fail = [&](const std::string& why) { throw error(path + ": cannot write: " + why); };
    if (params.chunk_bytes == 0 || params.chunk_bytes % page_bytes != 0 ||
        params.chunk_bytes > max_chunk_bytes)
        fail("chunk_bytes " + std::to_string(params.chunk_bytes) +
             " is not a multiple of 4096 in [4096, 2^30]");
    if (params.order != order_method::random && params.order != order_method::stratified)
        fail("unknown order method");
    if (set.types.size() > max_type_count)
        fail(std::to_string(set.types.size()) + " element types (at most 65536)");
    for (const element_type& type : set.types) {
        if (type.name.size() > 31 || type.name.find('\0') != std::string::npos)
            fail("type name '" + type.name + "' is longer than 31 bytes or contains NUL");
        if (type.mode != scale_mode::uniform && type.mode != scale_mode::width &&
            type.mode != scale_mode::automatic)
            fail("type '" + type.name + "' has an unknown scale mode");
    }
    if (set.vertices.size() > max_u32_count + 1 || set.faces.size() > max_u32_count + 1)
        fail("more than 2^32 vertices or faces");
    if (!set.normals.empty() && set.normals.size() != set.vertices.size())
        fail(std::to_string(set.normals.size()) + " normals for " +
             std::to_string(set.vertices.size()) + " vertices");
    if (!set.widths.empty() && set.widths.size() != set.vertices.size())
        fail(std::to_string(set.widths.size()) + " widths for " + std::to_string(set.vertices.size()) + " vertices");
    uint64_t next_vertex = 0, next_face = 0, strands = 0;
    for (size_t i = 0; i < set.elements.size(); ++i) {
        const element_record& e = set.elements[i];
        const std::string name = "element " + std::to_string(i);
        if (e.first_vertex != next_vertex || e.first_face != next_face)
            fail(name + " does not follow the previous element's vertices and faces");
        const uint64_t end_vertex = next_vertex + e.vertex_count;
        const uint64_t end_face = next_face + e.face_count;
        if (end_vertex > set.vertices.size() || end_face > set.faces.size())
            fail(name + " runs past the end of the vertices or faces");
        if (e.type >= set.types.size())
            fail(name + " has type " + std::to_string(e.type) + " of " +
                 std::to_string(set.types.size()));
        if (e.kind > element_kind::bspline) fail(name + " has an unknown kind");
        if (e.strand()) {
            ++strands;
            if (set.widths.empty()) fail(name + " is a strand, but the object has no widths");
            if (e.face_count != 0) fail(name + " is a strand with faces");
            if (e.vertex_count < strand_min_points(e.kind) || e.vertex_count > strand_max_points)
                fail(name + " is a " + to_string(e.kind) + " strand of " + std::to_string(e.vertex_count) +
                     " points (" + std::to_string(strand_min_points(e.kind)) + " to " +
                     std::to_string(strand_max_points) + ")");
            for (uint64_t v = next_vertex; v < end_vertex; ++v)
                if (!(std::isfinite(set.widths[v]) && set.widths[v] > 0))
                    fail(name + " has a width that is not finite and > 0");
        }
        for (uint64_t f = next_face; f < end_face; ++f)
            for (uint32_t index : set.faces[f].v)
                if (index < next_vertex || index >= end_vertex)
                    fail("face " + std::to_string(f) + " of " + name +
                         " uses a vertex outside the element");
        next_vertex = end_vertex;
        next_face = end_face;
    }
    if (next_vertex != set.vertices.size() || next_face != set.faces.size())
        fail("vertices or faces not owned by any element");
    if (!set.widths.empty() && strands == 0) fail("widths, but no strands");
}

// Writes the body sequentially from the caller's arrays (no copy) and
// checksums it chunk by chunk on the way.
class body_writer {
public:
    body_writer(output_file& file, uint64_t body_offset, uint64_t chunk_bytes)
        : file_(file), offset_(body_offset), chunk_bytes_(chunk_bytes) {
        state_ = XXH3_createState();
        if (!state_) throw std::bad_alloc();
        XXH3_64bits_reset(state_);
    }
    ~body_writer() { XXH3_freeState(state_); }
    body_writer(const body_writer&) = delete;
    body_writer& operator=(const body_writer&) = delete;

    void append(const void* data, uint64_t bytes) {
        const auto* p = static_cast<const uint8_t*>(data);
        constexpr uint64_t piece_bytes = 8 << 20;
        while (bytes > 0) {
            const uint64_t n = std::min(bytes, piece_bytes);
            file_.write_at(p, n, offset_);
            hash(p, n);
            offset_ += n;
            p += n;
            bytes -= n;
        }
    }
    void pad_to(uint64_t offset) {
        static const uint8_t zeros[page_bytes] = {};
        while (offset_ < offset) append(zeros, std::min(offset - offset_, page_bytes));
    }
    std::vector<uint64_t> finish() {
        if (in_chunk_ > 0) checksums_.push_back(XXH3_64bits_digest(state_));
        return std::move(checksums_);
    }

private:
    void hash(const uint8_t* p, uint64_t bytes) {
        while (bytes > 0) {
            const uint64_t n = std::min(bytes, chunk_bytes_ - in_chunk_);
            XXH3_64bits_update(state_, p, n);
            in_chunk_ += n;
            p += n;
            bytes -= n;
            if (in_chunk_ == chunk_bytes_) {
                checksums_.push_back(XXH3_64bits_digest(state_));
                XXH3_64bits_reset(state_);
                in_chunk_ = 0;
            }
        }
    }
    output_file& file_;
    uint64_t offset_;
    uint64_t chunk_bytes_;
    uint64_t in_chunk_ = 0;
    XXH3_state_t* state_ = nullptr;
    std::vector<uint64_t> checksums_;
};

// write_sprune, set already validated.
void write_valid_set(output_file& file, const std::string& path, const element_set& set,
                     const write_params& params) {
    const bool has_normals = !set.normals.empty();
    const bool has_strands = set.has_strands();
    file_layout layout;
    if (!compute_layout(set.types.size(), set.elements.size(), set.faces.size(),
                        set.vertices.size(), has_normals, has_strands, params.chunk_bytes, layout))
        throw error(path + ": cannot write: the file would be too large");

    // The calibration section, if any, follows the body: its own offset, size
    // and checksum in the header, outside the chunked body.
    std::vector<uint8_t> calibration;
    if (params.calibration) calibration = serialize(*params.calibration);
    uint64_t total_bytes = layout.file_bytes;
    if (!calibration.empty() && (!checked_add(total_bytes, calibration.size(), total_bytes) ||
                                 !checked_align(total_bytes, total_bytes)))
        throw error(path + ": cannot write: the file would be too large");

    // Reserve the space up front so that a full disk fails early; not every
    // file system supports it, and then the writes report ENOSPC instead.
    if (::fallocate(file.fd(), 0, 0, static_cast<off_t>(total_bytes)) != 0 &&
        errno != EOPNOTSUPP && errno != ENOSYS && errno != EINVAL)
        throw error(system_error(path, "cannot reserve space"));

    body_writer body(file, layout.body_offset, params.chunk_bytes);
    const auto write_section = [&](section_id id, const void* data) {
        body.pad_to(layout.sections[id].offset);
        body.append(data, layout.sections[id].bytes);
    };
    write_section(sec_elements, set.elements.data());
    write_section(sec_faces, set.faces.data());
    write_section(sec_vertices, set.vertices.data());
    write_section(sec_normals, set.normals.data());
    write_section(sec_widths, set.widths.data());
    body.pad_to(layout.file_bytes);
    const std::vector<uint64_t> checksums = body.finish();
    if (checksums.size() != layout.chunk_count)
        throw error(path + ": cannot write: internal error, chunk count mismatch");

    // Everything before the body: header, type table, checksum table.
    std::vector<uint8_t> front(layout.body_offset, 0);
    for (size_t t = 0; t < set.types.size(); ++t) {
        const element_type& type = set.types[t];
        raw_type record{};
        std::memcpy(record.name, type.name.data(), type.name.size());
        record.mode = static_cast<uint32_t>(type.mode);
        record.mean_color[0] = type.mean_color.x;
        record.mean_color[1] = type.mean_color.y;
        record.mean_color[2] = type.mean_color.z;
        record.mean_area = type.mean_area;
        record.total_area = type.total_area;
        record.count = type.count;
        std::memcpy(front.data() + layout.sections[sec_types].offset + t * sizeof record, &record,
                    sizeof record);
    }
    if (!checksums.empty())
        std::memcpy(front.data() + layout.sections[sec_checksums].offset, checksums.data(),
                    checksums.size() * sizeof(uint64_t));

    raw_header header{};
    std::memcpy(header.magic, file_magic, sizeof file_magic);
    // Version 1 where there are no strands and no calibration, 2 with a
    // calibration, so that older readers read what they can.
    header.version = has_strands ? 3 : calibration.empty() ? 1 : 2;
    header.header_bytes = header_bytes;
    header.element_count = set.elements.size();
    header.face_count = set.faces.size();
    header.vertex_count = set.vertices.size();
    header.flags = (has_normals ? flag_has_normals : 0) | (has_strands ? flag_has_strands : 0);
    header.order = static_cast<uint32_t>(params.order);
    const bounds3f bounds = vertex_bounds(set.vertices);
    const float corners[6] = {bounds.lo.x, bounds.lo.y, bounds.lo.z,
                              bounds.hi.x, bounds.hi.y, bounds.hi.z};
    std::memcpy(header.bounds, corners, sizeof corners);
    header.seed = params.seed;
    header.chunk_bytes = params.chunk_bytes;
    header.type_count = static_cast<uint32_t>(set.types.size());
    std::memcpy(header.sections, layout.sections, sizeof header.sections);
    if (has_strands) header.widths = layout.sections[sec_widths];
    header.chunk_count = layout.chunk_count;
    header.body_offset = layout.body_offset;
    header.file_bytes = layout.file_bytes;
    if (!calibration.empty()) {
        header.calibration = {layout.file_bytes, calibration.size()};
        header.calibration_checksum = XXH3_64bits(calibration.data(), calibration.size());
    }
    header.tables_checksum =
        XXH3_64bits(front.data() + header_bytes, layout.body_offset - header_bytes);
    std::memcpy(front.data(), &header, sizeof header);
    header.header_checksum = XXH3_64bits(front.data(), header_bytes);
    std::memcpy(front.data(), &header, sizeof header);

    if (!calibration.empty()) {
        calibration.resize(total_bytes - layout.file_bytes, 0);  // zeros to the aligned end
        file.write_at(calibration.data(), calibration.size(), layout.file_bytes);
    }
    file.write_at(front.data(), front.size(), 0);
}

}  // namespace

void write_sprune(const std::string& path, const element_set& set, const write_params& params) {
    // Checked before the temporary is made: a refused set leaves no trace.
    validate_set(path, set, params);
    output_file file(path);
    write_valid_set(file, path, set, params);
    file.commit();
}

void write_sprune(output_file& file, const std::string& path, const element_set& set, const write_params& params) {
    validate_set(path, set, params);
    write_valid_set(file, path, set, params);
}

sprune_reader::sprune_reader(const std::string& path) : path_(path) {
    const int fd = open_regular_file(path);
    struct fd_closer {
        int fd;
        ~fd_closer() { ::close(fd); }
    } closer{fd};
    struct stat st;
    if (::fstat(fd, &st) != 0) throw error(system_error(path, "cannot stat"));
    if (!S_ISREG(st.st_mode)) throw error(path + ": not a regular file");
    const uint64_t actual_bytes = static_cast<uint64_t>(st.st_size);

    // The header is read (not mapped) so that even a tiny file is handled
    // before anything is mapped.
    uint8_t front[header_bytes] = {};
    const size_t header_read = static_cast<size_t>(std::min<uint64_t>(actual_bytes, header_bytes));
    for (size_t done = 0; done < header_read;) {
        const ssize_t n = ::pread(fd, front + done, header_read - done, static_cast<off_t>(done));
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) throw error(system_error(path, "cannot read"));
        if (n == 0) break;
        done += static_cast<size_t>(n);
    }
    const auto truncated = [&](uint64_t expected) {
        return error(path + ": truncated (expected " + std::to_string(expected) + " bytes, found " +
                     std::to_string(actual_bytes) + ")");
    };
    const size_t magic_present = std::min<size_t>(header_read, sizeof file_magic);
    if (std::memcmp(front, file_magic, magic_present) != 0)
        throw error(path + ": not a .sprune file");
    if (header_read < sizeof file_magic + sizeof(uint32_t)) throw truncated(header_bytes);
    raw_header header;
    std::memcpy(&header, front, sizeof header);
    if (header.version > file_format_version)
        throw error(path + ": format version " + std::to_string(header.version) +
                    " is newer than this sprune supports (" + std::to_string(file_format_version) +
                    ")");
    if (header.version == 0) throw error(path + ": invalid format version 0 (file damaged)");
    if (actual_bytes < header_bytes) throw truncated(header_bytes);
    const uint64_t stored_checksum = header.header_checksum;
    std::memset(front + offsetof(raw_header, header_checksum), 0, sizeof(uint64_t));
    if (XXH3_64bits(front, header_bytes) != stored_checksum)
        throw error(path + ": header checksum mismatch (file damaged)");

    // A header with a valid checksum may still be crafted: check every field.
    const auto inconsistent = [&](const char* what) {
        return error(path + ": inconsistent header: " + what + " (file damaged)");
    };
    if (header.header_bytes != header_bytes) throw inconsistent("header size");
    const uint32_t known_flags = flag_has_normals | (header.version >= 3 ? flag_has_strands : 0);
    if ((header.flags & ~known_flags) != 0 || header.reserved != 0)
        throw inconsistent("unknown flags");
    if (header.order > static_cast<uint32_t>(order_method::stratified))
        throw inconsistent("unknown order method");
    if (header.chunk_bytes == 0 || header.chunk_bytes % page_bytes != 0 ||
        header.chunk_bytes > max_chunk_bytes)
        throw inconsistent("chunk size");
    if (header.type_count > max_type_count) throw inconsistent("type count");
    if (header.vertex_count > max_u32_count + 1 || header.face_count > max_u32_count + 1)
        throw inconsistent("vertex or face count");
    const bool has_normals = (header.flags & flag_has_normals) != 0;
    const bool has_strands = (header.flags & flag_has_strands) != 0;
    file_layout layout;
    if (!compute_layout(header.type_count, header.element_count, header.face_count,
                        header.vertex_count, has_normals, has_strands, header.chunk_bytes, layout))
        throw inconsistent("counts overflow");
    const raw_section no_section{};
    const raw_section& widths = has_strands ? layout.sections[sec_widths] : no_section;
    if (std::memcmp(layout.sections, header.sections, sizeof header.sections) != 0 ||
        std::memcmp(&widths, &header.widths, sizeof widths) != 0 ||
        layout.chunk_count != header.chunk_count || layout.body_offset != header.body_offset ||
        layout.file_bytes != header.file_bytes)
        throw inconsistent("section table");
    // Version 2 adds the calibration section right after the body; in
    // version 3 it is optional.
    uint64_t total_bytes = layout.file_bytes;
    const bool no_calibration =
        header.calibration.offset == 0 && header.calibration.bytes == 0 && header.calibration_checksum == 0;
    if (header.version < 2 || (header.version >= 3 && no_calibration)) {
        if (!no_calibration) throw inconsistent("calibration section in a version 1 file");
    } else {
        if (header.calibration.offset != layout.file_bytes || header.calibration.bytes == 0 ||
            header.calibration.bytes > (uint64_t{1} << 30) ||
            !checked_add(total_bytes, header.calibration.bytes, total_bytes) ||
            !checked_align(total_bytes, total_bytes))
            throw inconsistent("calibration section");
    }
    if (actual_bytes < total_bytes) throw truncated(total_bytes);
    if (actual_bytes > total_bytes)
        throw error(path + ": " + std::to_string(actual_bytes - total_bytes) +
                    " unexpected bytes after the end of the data (file damaged)");

    void* mapping = ::mmap(nullptr, total_bytes, PROT_READ, MAP_SHARED, fd, 0);
    if (mapping == MAP_FAILED) throw error(system_error(path, "cannot map"));
    data_ = static_cast<const uint8_t*>(mapping);
    size_ = total_bytes;
    // From here on the destructor does not run if we throw: unmap by hand.
    try {
        // Access is by prefix: no speculative read-ahead; prefix() asks the
        // kernel for exactly the ranges it is about to read.
        ::madvise(mapping, size_, MADV_RANDOM);
        ::madvise(mapping, layout.body_offset, MADV_WILLNEED);
        if (XXH3_64bits(data_ + header_bytes, layout.body_offset - header_bytes) !=
            header.tables_checksum)
            throw error(path + ": type or checksum table checksum mismatch (file damaged)");

        info_.version = header.version;
        info_.element_count = header.element_count;
        info_.face_count = header.face_count;
        info_.vertex_count = header.vertex_count;
        info_.has_normals = has_normals;
        info_.has_strands = has_strands;
        info_.bounds.lo = {header.bounds[0], header.bounds[1], header.bounds[2]};
        info_.bounds.hi = {header.bounds[3], header.bounds[4], header.bounds[5]};
        info_.order = static_cast<order_method>(header.order);
        info_.seed = header.seed;
        info_.chunk_bytes = header.chunk_bytes;
        info_.file_bytes = total_bytes;
        if (header.calibration.bytes > 0) {
            const uint8_t* bytes = data_ + header.calibration.offset;
            if (XXH3_64bits(bytes, header.calibration.bytes) != header.calibration_checksum)
                throw error(path + ": calibration section checksum mismatch (file damaged)");
            // No checksum covers the zeros after it: they are checked as zeros.
            if (std::any_of(bytes + header.calibration.bytes, data_ + total_bytes, [](uint8_t b) { return b != 0; }))
                throw error(path + ": bytes other than zeros after the calibration section (file damaged)");
            info_.calibration = std::make_shared<const calibration_table>(
                parse_calibration({bytes, header.calibration.bytes}, path));
            info_.calibration_bytes = header.calibration.bytes;
        }
        info_.types.reserve(header.type_count);
        for (uint64_t t = 0; t < header.type_count; ++t) {
            raw_type record;
            std::memcpy(&record, data_ + layout.sections[sec_types].offset + t * sizeof record,
                        sizeof record);
            const void* nul = std::memchr(record.name, 0, sizeof record.name);
            if (!nul || record.mode > static_cast<uint32_t>(scale_mode::automatic))
                throw error(path + ": invalid type record " + std::to_string(t) +
                            " (file damaged)");
            element_type type;
            type.name.assign(record.name,
                             static_cast<size_t>(static_cast<const char*>(nul) - record.name));
            type.mode = static_cast<scale_mode>(record.mode);
            type.mean_color = {record.mean_color[0], record.mean_color[1], record.mean_color[2]};
            type.mean_area = record.mean_area;
            type.total_area = record.total_area;
            type.count = record.count;
            info_.types.push_back(std::move(type));
        }
        body_offset_ = layout.body_offset;
        body_end_ = layout.file_bytes;
        for (int s = 0; s < body_sections; ++s) {
            sections_[s][0] = layout.sections[sec_elements + s].offset;
            sections_[s][1] = layout.sections[sec_elements + s].bytes;
        }
        checksums_ =
            reinterpret_cast<const uint64_t*>(data_ + layout.sections[sec_checksums].offset);
        verified_ = std::make_unique<std::atomic<uint8_t>[]>(layout.chunk_count);  // zeroed
    } catch (...) {
        ::munmap(mapping, size_);
        throw;
    }
}

sprune_reader::~sprune_reader() {
    if (data_) ::munmap(const_cast<uint8_t*>(data_), size_);
}

uint64_t sprune_reader::chunk_total() const {
    const uint64_t body_bytes = body_end_ - body_offset_;
    return body_bytes / info_.chunk_bytes + (body_bytes % info_.chunk_bytes != 0);
}

uint64_t sprune_reader::chunks_verified() const {
    uint64_t verified = 0;
    for (uint64_t k = 0, n = chunk_total(); k < n; ++k)
        verified += verified_[k].load(std::memory_order_relaxed);
    return verified;
}

void sprune_reader::verify_range(uint64_t begin, uint64_t end) {
    if (begin >= end) return;
    const uint64_t chunk_bytes = info_.chunk_bytes;
    const uint64_t first = (begin - body_offset_) / chunk_bytes;
    const uint64_t last = (end - 1 - body_offset_) / chunk_bytes;
    // Ask for the whole unverified stretch at once: one read-ahead, not a
    // page fault per page.
    uint64_t lo = first, hi = last + 1;
    while (lo < hi && verified_[lo].load(std::memory_order_acquire)) ++lo;
    while (hi > lo && verified_[hi - 1].load(std::memory_order_acquire)) --hi;
    if (lo == hi) return;
    const uint64_t advise_begin = body_offset_ + lo * chunk_bytes;
    const uint64_t advise_end = std::min(body_end_, body_offset_ + hi * chunk_bytes);
    ::madvise(const_cast<uint8_t*>(data_) + advise_begin, advise_end - advise_begin, MADV_WILLNEED);
    for (uint64_t k = lo; k < hi; ++k) {
        if (verified_[k].load(std::memory_order_acquire)) continue;
        const uint64_t chunk_begin = body_offset_ + k * chunk_bytes;
        const uint64_t chunk_end = std::min(body_end_, chunk_begin + chunk_bytes);
        if (XXH3_64bits(data_ + chunk_begin, chunk_end - chunk_begin) != checksums_[k])
            throw error(path_ + ": chunk " + std::to_string(k) +
                        " checksum mismatch (file damaged)");
        verified_[k].store(1, std::memory_order_release);
    }
}

element_prefix sprune_reader::prefix(uint64_t count) {
    count = std::min(count, info_.element_count);
    element_prefix result;
    if (count == 0) return result;
    const auto* records = reinterpret_cast<const element_record*>(data_ + sections_[0][0]);
    const auto* faces = reinterpret_cast<const face*>(data_ + sections_[1][0]);
    const auto* vertices = reinterpret_cast<const vertex*>(data_ + sections_[2][0]);
    const auto* normals = reinterpret_cast<const vec3f*>(data_ + sections_[3][0]);
    const auto* widths = reinterpret_cast<const float*>(data_ + sections_[4][0]);
    const auto damaged = [&](uint64_t element, const char* what) {
        return error(path_ + ": element " + std::to_string(element) + " " + what +
                     " (file damaged)");
    };

    verify_range(sections_[0][0], sections_[0][0] + count * sizeof(element_record));
    const element_record& last = records[count - 1];
    const uint64_t face_end = uint64_t{last.first_face} + last.face_count;
    const uint64_t vertex_end = uint64_t{last.first_vertex} + last.vertex_count;
    if (face_end > info_.face_count || vertex_end > info_.vertex_count)
        throw damaged(count - 1, "runs past the end of the faces or vertices");
    verify_range(sections_[1][0], sections_[1][0] + face_end * sizeof(face));
    verify_range(sections_[2][0], sections_[2][0] + vertex_end * sizeof(vertex));
    if (info_.has_normals)
        verify_range(sections_[3][0], sections_[3][0] + vertex_end * sizeof(vec3f));
    if (info_.has_strands)
        verify_range(sections_[4][0], sections_[4][0] + vertex_end * sizeof(float));

    // Checksums catch damage, not malice: check that the records exposed
    // are contiguous, typed and index only their own vertices. Records
    // checked once stay checked (the mapping is read-only); concurrent
    // callers may repeat work but agree on the result.
    const uint64_t type_count = info_.types.size();
    uint64_t start = validated_elements_.load(std::memory_order_acquire);
    if (start < count) {
        uint64_t next_vertex = 0, next_face = 0;
        if (start > 0) {
            next_vertex =
                uint64_t{records[start - 1].first_vertex} + records[start - 1].vertex_count;
            next_face = uint64_t{records[start - 1].first_face} + records[start - 1].face_count;
        }
        for (uint64_t i = start; i < count; ++i) {
            const element_record& e = records[i];
            if (e.first_vertex != next_vertex || e.first_face != next_face)
                throw damaged(i, "does not follow the previous element");
            const uint64_t end_v = next_vertex + e.vertex_count;
            const uint64_t end_f = next_face + e.face_count;
            if (end_v > vertex_end || end_f > face_end)
                throw damaged(i, "runs past the end of the prefix");
            if (e.type >= type_count) throw damaged(i, "has an invalid type");
            // Written as zero before version 3: a file without strands has only polygons.
            if (e.kind > element_kind::bspline || (e.strand() && !info_.has_strands))
                throw damaged(i, "has an unknown kind");
            if (e.strand()) {
                if (e.face_count != 0) throw damaged(i, "is a strand with faces");
                if (e.vertex_count < strand_min_points(e.kind) || e.vertex_count > strand_max_points)
                    throw damaged(i, "is a strand of too few or too many points");
                for (uint64_t v = next_vertex; v < end_v; ++v)
                    if (!(std::isfinite(widths[v]) && widths[v] > 0))
                        throw damaged(i, "has a width that is not finite and > 0");
            }
            for (uint64_t f = next_face; f < end_f; ++f) {
                const face& q = faces[f];
                for (uint32_t index : q.v)
                    if (index < next_vertex || index >= end_v)
                        throw damaged(i, "has a face using a vertex outside the element");
            }
            next_vertex = end_v;
            next_face = end_f;
        }
        while (start < count && !validated_elements_.compare_exchange_weak(
                                    start, count, std::memory_order_acq_rel)) {
        }
    }

    result.elements = {records, count};
    result.faces = {faces, face_end};
    result.vertices = {vertices, vertex_end};
    if (info_.has_normals) result.normals = {normals, vertex_end};
    if (info_.has_strands) result.widths = {widths, vertex_end};
    return result;
}

bool sprune_reader::verify_all() {
    try {
        // The chunks not verified yet, a window at a time, each window's
        // pages handed back after its checksums (they stay in the page cache,
        // a later read maps them again): checking a large file keeps a few MiB
        // of it resident, not all of it (`sprune info` on a large file).
        const uint64_t page = static_cast<uint64_t>(::sysconf(_SC_PAGESIZE));
        const uint64_t window = std::max<uint64_t>(1, (uint64_t{4} << 20) / info_.chunk_bytes) * info_.chunk_bytes;
        for (uint64_t begin = body_offset_; begin < body_end_; begin += window) {
            const uint64_t end = std::min(body_end_, begin + window);
            const uint64_t first = (begin - body_offset_) / info_.chunk_bytes;
            const uint64_t last = (end - 1 - body_offset_) / info_.chunk_bytes;
            bool fresh = false;
            for (uint64_t k = first; k <= last && !fresh; ++k)
                fresh = !verified_[k].load(std::memory_order_acquire);
            if (!fresh) continue;
            verify_range(begin, end);
            const uint64_t release_begin = (begin + page - 1) / page * page;
            const uint64_t release_end = end / page * page;
            if (release_begin < release_end)
                ::madvise(const_cast<uint8_t*>(data_) + release_begin, release_end - release_begin, MADV_DONTNEED);
        }
        // Then the records, checked once (prefix keeps their pages).
        prefix(info_.element_count);
        return true;
    } catch (const error&) {
        return false;
    }
}

namespace {
// A file's layout from its header's counts (a file that opened has one).
file_layout layout_of(const file_info& info) {
    file_layout layout;
    compute_layout(info.types.size(), info.element_count, info.face_count, info.vertex_count, info.has_normals,
                   info.has_strands, std::max(page_bytes, info.chunk_bytes), layout);
    return layout;
}
}  // namespace

uint64_t table_bytes(const file_info& info) {
    const file_layout layout = layout_of(info);
    return info.file_bytes - std::min(info.file_bytes, layout.file_bytes - layout.body_offset);
}

uint64_t uncalibrated_bytes(const file_info& info) { return layout_of(info).file_bytes; }

uint64_t prefix_bytes(const file_info& info, uint64_t elements, uint64_t faces, uint64_t vertices) {
    const file_layout layout = layout_of(info);
    const uint64_t prefix_section_bytes[body_sections] = {elements * sizeof(element_record), faces * sizeof(face),
                                                          vertices * sizeof(vertex),
                                                          info.has_normals ? vertices * sizeof(vec3f) : 0,
                                                          info.has_strands ? vertices * sizeof(float) : 0};
    const uint64_t chunk = std::max(page_bytes, info.chunk_bytes);
    uint64_t chunks = 0, last_chunk = UINT64_MAX;  // the last chunk counted
    for (int i = 0; i < body_sections; ++i) {
        if (prefix_section_bytes[i] == 0) continue;
        const uint64_t offset = layout.sections[sec_elements + i].offset - layout.body_offset;
        uint64_t first = offset / chunk, end = (offset + prefix_section_bytes[i] - 1) / chunk + 1;
        if (first == last_chunk) ++first;  // shared with the previous section's prefix
        if (end > first) chunks += end - first;
        last_chunk = end - 1;
    }
    return std::min(info.file_bytes, table_bytes(info) + chunks * chunk);
}

element_set read_sprune(const std::string& path) {
    sprune_reader reader(path);
    // prefix() of every element verifies every chunk that holds data (a
    // chunk of padding alone cannot exist: padding follows data within its
    // 4096-byte page) and checks every record.
    const element_prefix all = reader.prefix(reader.info().element_count);
    if (!reader.verify_all()) throw error(path + ": checksum mismatch (file damaged)");
    // vertex and vec3f have default member initializers, so assign() would
    // copy element by element; a block copy is several times faster.
    const auto copy = [](auto source, auto& target) {
        target.resize(source.size());
        if (!source.empty()) std::memcpy(target.data(), source.data(), source.size_bytes());
    };
    element_set set;
    set.types = reader.info().types;
    copy(all.elements, set.elements);
    copy(all.faces, set.faces);
    copy(all.vertices, set.vertices);
    copy(all.normals, set.normals);
    copy(all.widths, set.widths);
    return set;
}

}  // namespace sprune
