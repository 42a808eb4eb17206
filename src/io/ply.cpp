// PLY reader (ASCII, binary little- and big-endian); its header parser is
// ply_header.cpp, the writer ply_write.cpp.
//
// The reader maps the whole file and parses from memory, no iostreams per
// value. Every count in the header is
// checked against the bytes left before anything is allocated for it, so a
// corrupt header cannot make us allocate gigabytes.
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "ply_header.h"
#include "sprune/mesh.h"
#include "sprune/text_file.h"

namespace sprune {
namespace {

using namespace ply_detail;

std::string system_message() { return std::strerror(errno); }

// A whole file, mapped read-only: no copy, and no zero-filled buffer to
// fault in first.
class mapped_file {
public:
    explicit mapped_file(const std::string& path) {
        int fd = open_regular_file(path);
        struct stat info {};
        if (::fstat(fd, &info) != 0) {
            std::string message = system_message();
            ::close(fd);
            fail(path, "cannot stat: " + message);
        }
        size_ = static_cast<size_t>(info.st_size);
        if (size_ > 0) {
            void* address = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
            if (address == MAP_FAILED) {
                std::string message = system_message();
                ::close(fd);
                fail(path, "cannot read: " + message);
            }
            data_ = static_cast<const char*>(address);
        }
        ::close(fd);
    }
    ~mapped_file() {
        if (data_) ::munmap(const_cast<char*>(data_), size_);
    }
    mapped_file(const mapped_file&) = delete;
    mapped_file& operator=(const mapped_file&) = delete;

    std::string_view view() const { return {data_ ? data_ : "", size_}; }

private:
    const char* data_ = nullptr;
    size_t size_ = 0;
};


// Colour channels are used only when all three are present.
struct channel_use {
    bool position = false, normal = false, color = false;
};

bool has_roles(const element_desc& element, role a, role b, role c) {
    bool found[3] = {false, false, false};
    for (const property& prop : element.properties) {
        if (prop.is_list) continue;
        if (prop.meaning == a) found[0] = true;
        if (prop.meaning == b) found[1] = true;
        if (prop.meaning == c) found[2] = true;
    }
    return found[0] && found[1] && found[2];
}

// A colour channel value of the given type, to linear [0, 1]. An ASCII file
// may give any number for an integer channel (304 for a uchar): clamped to
// the type's range first (a cast of an out-of-range double is undefined).
float decode_channel(double value, scalar type) {
    switch (type) {
        case scalar::uint8:
            return srgb8_to_linear(static_cast<uint8_t>(std::clamp(value, 0.0, 255.0)));
        case scalar::int8:  // a signed char colour: the same bits as uchar
            return srgb8_to_linear(
                static_cast<uint8_t>(static_cast<int8_t>(std::clamp(value, -128.0, 127.0))));
        case scalar::uint16:
            return srgb_to_linear(static_cast<float>(std::clamp(value / 65535.0, 0.0, 1.0)));
        case scalar::float32:
        case scalar::float64:
            return static_cast<float>(std::clamp(value, 0.0, 1.0));
        default:
            return srgb8_to_linear(static_cast<uint8_t>(std::clamp(value, 0.0, 255.0)));
    }
}

// ---------------------------------------------------------------------------
// Value sources: binary (either byte order) and ASCII. Each offers
// number(type) and index(type); each throws error on truncation, naming the
// element and entry being read.

struct read_context {
    const std::string& path;
    const char* element = "";
    uint64_t entry = 0;
    uint64_t count = 0;
};

class binary_source {
public:
    binary_source(read_context& context, const char* begin, const char* end, bool swap)
        : context_(context), cursor_(begin), end_(end), swap_(swap) {}

    size_t left() const { return static_cast<size_t>(end_ - cursor_); }
    const char* cursor() const { return cursor_; }
    void advance(size_t bytes) { cursor_ += bytes; }

    void require(size_t bytes) {
        if (left() < bytes)
            fail(context_.path, "truncated: the file ends in " + std::string(context_.element) +
                                    " " + std::to_string(context_.entry) + " of " +
                                    std::to_string(context_.count));
    }

    double number(scalar type) {
        require(scalar_size(type));
        return unchecked_number(type);
    }

    int64_t integer(scalar type) {
        require(scalar_size(type));
        return unchecked_integer(type);
    }

    // Callers have checked that the bytes are there.
    double unchecked_number(scalar type) {
        switch (type) {
            case scalar::float32:
                return load<float>();
            case scalar::float64:
                return load<double>();
            default:
                return static_cast<double>(unchecked_integer(type));
        }
    }

    int64_t unchecked_integer(scalar type) {
        switch (type) {
            case scalar::int8:
                return load<int8_t>();
            case scalar::uint8:
                return load<uint8_t>();
            case scalar::int16:
                return load<int16_t>();
            case scalar::uint16:
                return load<uint16_t>();
            case scalar::int32:
                return load<int32_t>();
            case scalar::uint32:
                return load<uint32_t>();
            case scalar::float32:
                return static_cast<int64_t>(load<float>());
            case scalar::float64:
                return static_cast<int64_t>(load<double>());
        }
        return 0;
    }

private:
    template <class T>
    T load() {
        char bytes[sizeof(T)];
        std::memcpy(bytes, cursor_, sizeof(T));
        if (swap_) std::reverse(bytes, bytes + sizeof(T));
        cursor_ += sizeof(T);
        T value;
        std::memcpy(&value, bytes, sizeof(T));
        return value;
    }

    read_context& context_;
    const char* cursor_;
    const char* end_;
    bool swap_;
};

class ascii_source {
public:
    ascii_source(read_context& context, const char* begin, const char* end, size_t first_line)
        : context_(context), cursor_(begin), end_(end), line_(first_line) {}

    size_t line() const { return token_line_; }  // of the last token read

    // Skips whitespace and returns the next token; throws at end of file.
    std::string_view token() {
        while (cursor_ < end_) {
            char c = *cursor_;
            if (c == '\n') {
                ++line_;
            } else if (c != ' ' && c != '\t' && c != '\r') {
                break;
            }
            ++cursor_;
        }
        if (cursor_ == end_)
            fail_at(context_.path, token_line_,
                    "unexpected end of file in " + std::string(context_.element) + " " +
                        std::to_string(context_.entry) + " of " + std::to_string(context_.count));
        const char* start = cursor_;
        token_line_ = line_;
        while (cursor_ < end_ && *cursor_ != ' ' && *cursor_ != '\t' && *cursor_ != '\r' &&
               *cursor_ != '\n')
            ++cursor_;
        return {start, static_cast<size_t>(cursor_ - start)};
    }

    double number(scalar type) {
        if (!is_float(type)) return static_cast<double>(integer(type));
        std::string_view text = token();
        const char* first = text.data();
        const char* last = first + text.size();
        if (first < last && *first == '+') ++first;
        double value = 0;
        auto [end, status] = std::from_chars(first, last, value);
        // Out of range parses to an error; report it as non-finite (infinite).
        if (status == std::errc::result_out_of_range) return INFINITY;
        if (status != std::errc{} || end != last) bad_number(text);
        return value;
    }

    int64_t integer(scalar) {
        std::string_view text = token();
        const char* first = text.data();
        const char* last = first + text.size();
        if (first < last && *first == '+') ++first;
        int64_t value = 0;
        auto [end, status] = std::from_chars(first, last, value);
        if (status == std::errc{} && end == last) return value;
        // Some writers print integers as "3.0": accept integral values.
        double real = 0;
        auto [real_end, real_status] = std::from_chars(first, last, real);
        if (real_status == std::errc{} && real_end == last && std::isfinite(real) &&
            real == std::floor(real) && std::fabs(real) < 9.0e15)
            return static_cast<int64_t>(real);
        bad_number(text);
    }

private:
    [[noreturn]] void bad_number(std::string_view text) {
        fail_at(context_.path, line_,
                "expected a number in " + std::string(context_.element) + " " +
                    std::to_string(context_.entry) + ", found '" + std::string(text.substr(0, 32)) +
                    "'");
    }

    read_context& context_;
    const char* cursor_;
    const char* end_;
    size_t line_;
    size_t token_line_ = line_;  // line of the last token, for end-of-file messages
};

// Where in the file we are, for messages: "plant.ply:14: " for ASCII.
template <class Source>
std::string where(const std::string& path, const Source& source) {
    if constexpr (std::is_same_v<Source, ascii_source>)
        return path + ":" + std::to_string(source.line()) + ": ";
    else
        return path + ": ";
}

// The body reader, shared by both sources.
template <class Source>
void read_body(const std::string& path, const ply_header& header, Source& source,
               read_context& context, mesh& result) {
    constexpr bool binary = std::is_same_v<Source, binary_source>;
    for (const element_desc& element : header.elements) {
        context.element = element.name == "vertex" ? "vertex"
                          : element.name == "face" ? "face"
                                                   : element.name.c_str();
        context.count = element.count;
        if (element.properties.empty()) continue;  // occupies no bytes

        if (element.name == "vertex") {
            const bool with_normals = has_roles(element, role::nx, role::ny, role::nz);
            const bool with_colors = has_roles(element, role::red, role::green, role::blue);
            const bool with_widths = has_roles(element, role::width, role::width, role::width);
            result.positions.resize(element.count);
            if (with_widths) result.widths.resize(element.count);
            if (with_normals) result.normals.resize(element.count);
            if (with_colors) result.colors.resize(element.count);
            // Fixed-size entries: one bounds check per vertex.
            size_t entry_bytes = 0;
            bool fixed = true;
            for (const property& prop : element.properties) {
                if (prop.is_list)
                    fixed = false;
                else
                    entry_bytes += scalar_size(prop.type);
            }
            for (uint64_t i = 0; i < element.count; ++i) {
                context.entry = i;
                double values[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
                scalar color_types[3] = {scalar::uint8, scalar::uint8, scalar::uint8};
                if constexpr (binary) {
                    if (fixed) source.require(entry_bytes);
                }
                for (const property& prop : element.properties) {
                    if (prop.is_list) {
                        int64_t items = source.integer(prop.count_type);
                        if (items < 0)
                            throw error(where(path, source) + "negative list length in vertex " +
                                        std::to_string(i));
                        for (int64_t k = 0; k < items; ++k) source.number(prop.type);
                        continue;
                    }
                    double value;
                    if constexpr (binary) {
                        value =
                            fixed ? source.unchecked_number(prop.type) : source.number(prop.type);
                    } else {
                        value = source.number(prop.type);
                    }
                    values[static_cast<int>(prop.meaning)] = value;
                    if (prop.meaning >= role::red && prop.meaning <= role::blue)
                        color_types[static_cast<int>(prop.meaning) - static_cast<int>(role::red)] =
                            prop.type;
                }
                vec3f p{static_cast<float>(values[1]), static_cast<float>(values[2]),
                        static_cast<float>(values[3])};
                if (!is_finite(p))
                    throw error(where(path, source) + "vertex " + std::to_string(i) +
                                " has a non-finite coordinate");
                result.positions[i] = p;
                // Checked where strands are made (prepare names the strand and point).
                if (with_widths) result.widths[i] = static_cast<float>(values[static_cast<int>(role::width)]);
                if (with_normals) {
                    vec3f n{static_cast<float>(values[4]), static_cast<float>(values[5]),
                            static_cast<float>(values[6])};
                    if (!is_finite(n))
                        throw error(where(path, source) + "vertex " + std::to_string(i) +
                                    " has a non-finite normal");
                    result.normals[i] = n;
                }
                if (with_colors) {
                    if (!std::isfinite(values[7]) || !std::isfinite(values[8]) ||
                        !std::isfinite(values[9]))
                        throw error(where(path, source) + "vertex " + std::to_string(i) +
                                    " has a non-finite colour");
                    result.colors[i] = {decode_channel(values[7], color_types[0]),
                                        decode_channel(values[8], color_types[1]),
                                        decode_channel(values[9], color_types[2])};
                }
            }
        } else if (element.name == "face") {
            const bool with_colors = has_roles(element, role::red, role::green, role::blue);
            result.face_sizes.resize(element.count);
            if (with_colors) result.face_colors.resize(element.count);
            // Most faces are quads or triangles: reserve for quads, but never
            // more indices than the file could hold.
            if constexpr (binary) {
                size_t index_bytes = 1;
                for (const property& prop : element.properties)
                    if (prop.meaning == role::indices) index_bytes = scalar_size(prop.type);
                result.face_indices.reserve(
                    std::min<uint64_t>(element.count * 4, source.left() / index_bytes));
            } else {
                result.face_indices.reserve(element.count * 3);
            }
            for (uint64_t i = 0; i < element.count; ++i) {
                context.entry = i;
                double channels[3] = {0, 0, 0};
                scalar color_types[3] = {scalar::uint8, scalar::uint8, scalar::uint8};
                int64_t corners = -1;
                for (const property& prop : element.properties) {
                    if (!prop.is_list) {
                        double value = source.number(prop.type);
                        if (prop.meaning >= role::red && prop.meaning <= role::blue) {
                            int channel =
                                static_cast<int>(prop.meaning) - static_cast<int>(role::red);
                            channels[channel] = value;
                            color_types[channel] = prop.type;
                        }
                        continue;
                    }
                    int64_t items = source.integer(prop.count_type);
                    if (items < 0)
                        throw error(where(path, source) + "negative list length in face " +
                                    std::to_string(i));
                    if (prop.meaning != role::indices || corners >= 0) {
                        for (int64_t k = 0; k < items; ++k) source.number(prop.type);
                        continue;
                    }
                    if (items < 3)
                        throw error(where(path, source) + "face " + std::to_string(i) + " has " +
                                    std::to_string(items) + " vertices (at least 3 needed)");
                    corners = items;
                    const size_t base = result.face_indices.size();
                    if constexpr (binary) {
                        const size_t item_bytes = scalar_size(prop.type);
                        source.require(static_cast<size_t>(items) * item_bytes);
                        result.face_indices.resize(base + static_cast<size_t>(items));
                        uint32_t* out = result.face_indices.data() + base;
                        for (int64_t k = 0; k < items; ++k) {
                            int64_t index = source.unchecked_integer(prop.type);
                            if (index < 0 || index > UINT32_MAX)
                                throw error(path + ": face " + std::to_string(i) +
                                            " has an invalid vertex index " +
                                            std::to_string(index));
                            out[k] = static_cast<uint32_t>(index);
                        }
                    } else {
                        for (int64_t k = 0; k < items; ++k) {
                            int64_t index = source.integer(prop.type);
                            if (index < 0 || index > UINT32_MAX)
                                throw error(where(path, source) + "face " + std::to_string(i) +
                                            " has an invalid vertex index " +
                                            std::to_string(index));
                            result.face_indices.push_back(static_cast<uint32_t>(index));
                        }
                    }
                }
                if (corners < 0)
                    throw error(where(path, source) + "face " + std::to_string(i) +
                                " has no vertex_indices");
                result.face_sizes[i] = static_cast<uint32_t>(corners);
                if (with_colors) {
                    if (!std::isfinite(channels[0]) || !std::isfinite(channels[1]) ||
                        !std::isfinite(channels[2]))
                        throw error(where(path, source) + "face " + std::to_string(i) +
                                    " has a non-finite colour");
                    result.face_colors[i] = {decode_channel(channels[0], color_types[0]),
                                             decode_channel(channels[1], color_types[1]),
                                             decode_channel(channels[2], color_types[2])};
                }
            }
        } else if (element.name == "strand") {
            for (uint64_t i = 0; i < element.count; ++i) {
                context.entry = i;
                int64_t points = -1;
                for (const property& prop : element.properties) {
                    if (!prop.is_list) {
                        source.number(prop.type);
                        continue;
                    }
                    const int64_t items = source.integer(prop.count_type);
                    if (items < 0)
                        throw error(where(path, source) + "negative list length in strand " + std::to_string(i));
                    const bool used = prop.meaning == role::indices && points < 0;
                    if (used && items < 2)
                        throw error(where(path, source) + "strand " + std::to_string(i) + " has " +
                                    std::to_string(items) + (items == 1 ? " point" : " points") +
                                    " (at least 2 needed)");
                    for (int64_t k = 0; k < items; ++k) {
                        if (!used) {
                            source.number(prop.type);
                            continue;
                        }
                        const int64_t index = source.integer(prop.type);
                        if (index < 0 || index > UINT32_MAX)
                            throw error(where(path, source) + "strand " + std::to_string(i) +
                                        " has an invalid vertex index " + std::to_string(index));
                        result.line_indices.push_back(static_cast<uint32_t>(index));
                    }
                    if (used) points = items;
                }
                if (points < 0)
                    throw error(where(path, source) + "strand " + std::to_string(i) + " has no vertex_indices");
                result.line_sizes.push_back(static_cast<uint32_t>(points));
            }
        } else {
            // An element we don't use: read past it.
            for (uint64_t i = 0; i < element.count; ++i) {
                context.entry = i;
                for (const property& prop : element.properties) {
                    if (!prop.is_list) {
                        source.number(prop.type);
                        continue;
                    }
                    int64_t items = source.integer(prop.count_type);
                    if (items < 0)
                        throw error(where(path, source) + "negative list length in " +
                                    element.name + " " + std::to_string(i));
                    for (int64_t k = 0; k < items; ++k) source.number(prop.type);
                }
            }
        }
    }
}

// Refuses counts the file cannot hold, before anything is allocated: every
// entry of an element takes at least min_bytes (binary: its scalars and list
// counts; ASCII: a character and a separator per value).
void check_counts(const std::string& path, const ply_header& header, size_t data_bytes) {
    const bool ascii = header.format == ply_format::ascii;
    long double needed = 0;
    for (const element_desc& element : header.elements) {
        if (element.properties.empty()) continue;
        uint64_t min_bytes = 0;
        for (const property& prop : element.properties) {
            if (ascii)
                min_bytes += 2;
            else
                min_bytes += prop.is_list ? scalar_size(prop.count_type) : scalar_size(prop.type);
        }
        needed += static_cast<long double>(element.count) * static_cast<long double>(min_bytes);
        // ASCII: the last value of the file may lack its separator.
        if (needed > static_cast<long double>(data_bytes) + (ascii ? 1 : 0))
            fail_at(path, element.line,
                    "element '" + element.name + "' claims " + std::to_string(element.count) +
                        " entries, more than the file can hold");
        if ((element.name == "vertex" || element.name == "face" || element.name == "strand") &&
            element.count > UINT32_MAX)
            fail_at(
                path, element.line,
                "too many " + element.name + " entries (" + std::to_string(element.count) + ")");
    }
}

}  // namespace

mesh read_ply(const std::string& path) {
    const mapped_file file(path);
    const std::string_view data = file.view();
    const ply_header header = parse_header(path, data);

    const element_desc* vertices = nullptr;
    const element_desc* faces = nullptr;
    const element_desc* strands = nullptr;
    for (const element_desc& element : header.elements) {
        if (element.name == "vertex" && !vertices) vertices = &element;
        if (element.name == "face" && !faces) faces = &element;
        if (element.name == "strand" && !strands) strands = &element;
    }
    for (const element_desc& element : header.elements) {
        if ((element.name == "vertex" && &element != vertices) ||
            (element.name == "face" && &element != faces) || (element.name == "strand" && &element != strands))
            fail_at(path, element.line, "duplicate element '" + element.name + "'");
    }
    if (!vertices) fail(path, "not a mesh: the PLY file has no vertex element");
    if (!has_roles(*vertices, role::x, role::y, role::z))
        fail_at(path, vertices->line, "vertex element lacks x, y or z");
    if (faces) {
        bool indexed = false;
        for (const property& prop : faces->properties) indexed |= prop.meaning == role::indices;
        if (!indexed && faces->count > 0)
            fail_at(path, faces->line, "face element has no vertex_indices list");
    }
    const size_t data_bytes = data.size() - header.data_offset;
    check_counts(path, header, data_bytes);

    mesh result;
    result.bspline_lines = header.bspline_lines;
    read_context context{path};
    const char* begin = data.data() + header.data_offset;
    const char* end = data.data() + data.size();
    if (header.format == ply_format::ascii) {
        ascii_source source(context, begin, end, header.data_line);
        read_body(path, header, source, context, result);
    } else {
        const bool big = header.format == ply_format::binary_big_endian;
        const bool swap = big != (std::endian::native == std::endian::big);
        binary_source source(context, begin, end, swap);
        read_body(path, header, source, context, result);
    }

    if (result.face_sizes.empty() && result.line_sizes.empty())
        fail(path, strands ? "no elements found: the file has no faces and no strands"
                           : "no elements found: the mesh has no faces");
    const size_t vertex_count = result.positions.size();
    for (size_t l = 0, k = 0; l < result.line_sizes.size(); ++l)
        for (uint32_t p = 0; p < result.line_sizes[l]; ++p, ++k)
            if (result.line_indices[k] >= vertex_count)
                fail(path, "strand " + std::to_string(l) + " references vertex " +
                               std::to_string(result.line_indices[k]) + ", but there are only " +
                               std::to_string(vertex_count) + " vertices");
    size_t corner = 0;
    for (size_t f = 0; f < result.face_sizes.size(); ++f) {
        for (uint32_t k = 0; k < result.face_sizes[f]; ++k, ++corner) {
            if (result.face_indices[corner] >= vertex_count)
                fail(path, "face " + std::to_string(f) + " references vertex " +
                               std::to_string(result.face_indices[corner]) +
                               ", but there are only " + std::to_string(vertex_count) +
                               " vertices");
        }
    }
    return result;
}

}  // namespace sprune
