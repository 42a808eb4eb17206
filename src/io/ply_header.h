// The PLY header (ply.cpp's reader, ply_header.cpp's parser): its elements
// and properties, what each property means to sprune, and where the data
// starts. Internal to the reader.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "sprune/common.h"

namespace sprune::ply_detail {

[[noreturn]] inline void fail(const std::string& path, const std::string& message) {
    throw error(path + ": " + message);
}

[[noreturn]] inline void fail_at(const std::string& path, size_t line, const std::string& message) {
    throw error(path + ":" + std::to_string(line) + ": " + message);
}

enum class scalar : uint8_t { int8, uint8, int16, uint16, int32, uint32, float32, float64 };

inline size_t scalar_size(scalar type) {
    switch (type) {
        case scalar::int8:
        case scalar::uint8:
            return 1;
        case scalar::int16:
        case scalar::uint16:
            return 2;
        case scalar::int32:
        case scalar::uint32:
        case scalar::float32:
            return 4;
        case scalar::float64:
            return 8;
    }
    return 0;
}

inline bool is_float(scalar type) { return type == scalar::float32 || type == scalar::float64; }

// What a property means to us.
enum class role : uint8_t { skip, x, y, z, nx, ny, nz, red, green, blue, indices, width };

struct property {
    std::string name;
    scalar type = scalar::float32;  // the value type (of the items, for a list)
    bool is_list = false;
    scalar count_type = scalar::uint8;
    role meaning = role::skip;
};

struct element_desc {
    std::string name;
    uint64_t count = 0;
    std::vector<property> properties;
    size_t line = 0;  // header line that declared it
};

enum class ply_format { ascii, binary_little_endian, binary_big_endian };

struct ply_header {
    ply_format format = ply_format::ascii;
    std::vector<element_desc> elements;
    size_t data_offset = 0;  // first byte after end_header's newline
    size_t data_line = 0;    // line number of the first data line (ASCII)
    bool bspline_lines = false;  // "obj_info curve bspline" (sprune's writer; "curve linear" the default)
};

// Parses the header of the PLY file whose bytes are data; throws error
// naming path (and the line) on anything malformed or unsupported.
ply_header parse_header(const std::string& path, std::string_view data);

}  // namespace sprune::ply_detail
