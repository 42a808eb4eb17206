// sprune: the .sprune file, elements stored in reverse pruning order.
//
// Layout (little-endian; docs/format.md has every field):
//   [header 4096 B][type table][chunk checksums][elements][faces][vertices][normals][widths]
// Each section starts on a 4096-byte boundary. Sections after the checksum
// table form the body, which is cut into chunks of chunk_bytes; each chunk
// has an XXH3-64 checksum. A prefix of N elements lies in a prefix of each of
// the elements, faces, vertices and normals sections, so reading it touches
// only those bytes (plus the header, type table and checksum table).
#pragma once

#include <atomic>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "sprune/calibration_table.h"
#include "sprune/elements.h"
#include "sprune/order.h"

namespace sprune {

class output_file;  // text_file.h

// The newest version this sprune reads and writes: 2 adds the calibration
// section, 3 strands (the widths section; the calibration section optional).
// A file without strands is written as version 2 with a calibration
// section, else 1, as before.
inline constexpr uint32_t file_format_version = 3;

struct file_info {
    uint32_t version = file_format_version;
    uint64_t element_count = 0;
    uint64_t face_count = 0;
    uint64_t vertex_count = 0;
    bool has_normals = false;
    bool has_strands = false;  // the widths section, one float per vertex
    bounds3f bounds;
    order_method order = order_method::stratified;
    uint64_t seed = 0;
    uint64_t chunk_bytes = 0;
    uint64_t file_bytes = 0;
    uint64_t calibration_bytes = 0;  // 0: no calibration section
    std::shared_ptr<const calibration_table> calibration;  // its table, or null
    std::vector<element_type> types;
};

// Writes set (already in reverse pruning order) to path. Atomic: a temporary
// file beside path, fsync, rename, fsync of the folder; an existing file is
// replaced only by a complete new one, and a failure leaves it untouched.
struct write_params {
    order_method order = order_method::stratified;  // recorded in the header
    uint64_t seed = 0;                              // recorded in the header
    uint64_t chunk_bytes = 1 << 16;                 // checksum granularity, multiple of 4096
    const calibration_table* calibration = nullptr; // stored as the calibration section, if given
};
void write_sprune(const std::string& path, const element_set& set, const write_params& params);
// The same bytes into file's temporary, not committed: for a file that is
// read back (at file.temp_path()) before it is renamed into place, or
// dropped with file. path is the destination, named in errors.
void write_sprune(output_file& file, const std::string& path, const element_set& set, const write_params& params);

// The first `count` elements of a file and the geometry they own, as spans
// into the read-only mapping: no copy. Valid while the reader lives.
struct element_prefix {
    std::span<const element_record> elements;
    std::span<const face> faces;
    std::span<const vertex> vertices;
    std::span<const vec3f> normals;  // empty if the file has none
    std::span<const float> widths;   // empty if the file has no strands
};

// A .sprune file opened through a read-only memory map. Opening checks the
// magic, the version (a newer one is refused), the header checksum and that
// every section lies inside the file. Chunk checksums are verified lazily:
// prefix() verifies each chunk it exposes the first time (thread-safe).
// All failures throw error naming the file.
class sprune_reader {
public:
    explicit sprune_reader(const std::string& path);
    ~sprune_reader();
    sprune_reader(const sprune_reader&) = delete;
    sprune_reader& operator=(const sprune_reader&) = delete;

    const file_info& info() const { return info_; }
    // The calibration section's table (checked when the file was opened), or null.
    const calibration_table* calibration() const { return info_.calibration.get(); }
    const std::string& path() const { return path_; }

    // The first count elements (clamped to element_count), checksums verified.
    element_prefix prefix(uint64_t count);
    // Verifies every chunk; returns false (does not throw) if any fails.
    bool verify_all();
    // Number of chunks verified so far, and in all.
    uint64_t chunks_verified() const;
    uint64_t chunk_total() const;

    // The mapping, for tests and tools that measure residency.
    const uint8_t* data() const { return data_; }
    uint64_t size() const { return size_; }

private:
    void verify_range(uint64_t begin, uint64_t end);  // file offsets
    std::string path_;
    file_info info_;
    const uint8_t* data_ = nullptr;
    uint64_t size_ = 0;
    uint64_t body_offset_ = 0;
    uint64_t body_end_ = 0;  // the body's end: the calibration section, if any, follows
    uint64_t sections_[5][2] = {};  // offset, bytes: elements, faces, vertices, normals, widths
    const uint64_t* checksums_ = nullptr;
    std::unique_ptr<std::atomic<uint8_t>[]> verified_;  // per chunk: 0 unknown, 1 good
    std::atomic<uint64_t> validated_elements_{0};  // records [0, this) checked by prefix()
};

// The layout's arithmetic, from a header's counts alone (for estimates of
// what a reader will touch before it reads anything):
// the bytes that are not the body (header, type table, checksum table and
// the calibration section: read at open);
uint64_t table_bytes(const file_info& info);
// the file's size without its calibration section (a version 1 file's: where
// the body ends);
uint64_t uncalibrated_bytes(const file_info& info);
// and the bytes a prefix touches (what sprune_reader::prefix maps and
// verifies): those, and each checksum chunk of the body that the prefix's
// part of a section reaches; the prefix is `elements` elements owning
// `faces` faces and `vertices` vertices. At most the file's size.
uint64_t prefix_bytes(const file_info& info, uint64_t elements, uint64_t faces, uint64_t vertices);

// Reads the whole file into an element_set (copy), verifying everything.
element_set read_sprune(const std::string& path);

}  // namespace sprune
