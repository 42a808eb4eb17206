// The PLY header's parser (ply_header.h): the format line, elements and
// their properties, sprune's obj_info curve mark; counts are checked
// against the data by the reader (ply.cpp).
#include "ply_header.h"

#include <charconv>

namespace sprune::ply_detail {
namespace {

bool parse_scalar(std::string_view name, scalar& type) {
    struct entry {
        std::string_view name;
        scalar type;
    };
    static constexpr entry names[] = {
        {"char", scalar::int8},       {"int8", scalar::int8},       {"uchar", scalar::uint8},
        {"uint8", scalar::uint8},     {"short", scalar::int16},     {"int16", scalar::int16},
        {"ushort", scalar::uint16},   {"uint16", scalar::uint16},   {"int", scalar::int32},
        {"int32", scalar::int32},     {"uint", scalar::uint32},     {"uint32", scalar::uint32},
        {"float", scalar::float32},   {"float32", scalar::float32}, {"double", scalar::float64},
        {"float64", scalar::float64},
    };
    for (const entry& e : names) {
        if (e.name == name) {
            type = e.type;
            return true;
        }
    }
    return false;
}

std::vector<std::string_view> split_words(std::string_view line) {
    std::vector<std::string_view> words;
    size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
        size_t start = i;
        while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') ++i;
        if (i > start) words.push_back(line.substr(start, i - start));
    }
    return words;
}

role vertex_role(std::string_view name) {
    if (name == "x") return role::x;
    if (name == "y") return role::y;
    if (name == "z") return role::z;
    if (name == "nx") return role::nx;
    if (name == "ny") return role::ny;
    if (name == "nz") return role::nz;
    if (name == "red") return role::red;
    if (name == "green") return role::green;
    if (name == "blue") return role::blue;
    if (name == "width") return role::width;
    return role::skip;
}

}  // namespace

ply_header parse_header(const std::string& path, std::string_view data) {
    if (data.size() < 4 || data.substr(0, 3) != "ply" || (data[3] != '\n' && data[3] != '\r'))
        fail(path, "not a PLY file (it does not start with 'ply')");

    ply_header header;
    bool have_format = false;
    size_t position = 0;
    size_t line_number = 0;
    while (true) {
        if (position >= data.size()) fail(path, "truncated PLY header (no end_header)");
        size_t newline = data.find('\n', position);
        if (newline == std::string_view::npos) fail(path, "truncated PLY header (no end_header)");
        std::string_view line = data.substr(position, newline - position);
        position = newline + 1;
        ++line_number;
        if (line_number == 1) continue;  // "ply"

        std::vector<std::string_view> words = split_words(line);
        if (words.empty()) continue;
        std::string_view keyword = words[0];
        if (keyword == "end_header") break;
        if (keyword == "obj_info" && words.size() == 3 && words[1] == "curve" &&
            (words[2] == "linear" || words[2] == "bspline")) {
            // The strands' basis, as sprune's writer records it (any other
            // obj_info is another program's free text, read past).
            header.bspline_lines = words[2] == "bspline";
            continue;
        }
        if (keyword == "comment" || keyword == "obj_info") continue;
        if (keyword == "format") {
            if (words.size() < 2) fail_at(path, line_number, "format line without a format");
            if (words[1] == "ascii")
                header.format = ply_format::ascii;
            else if (words[1] == "binary_little_endian")
                header.format = ply_format::binary_little_endian;
            else if (words[1] == "binary_big_endian")
                header.format = ply_format::binary_big_endian;
            else
                fail_at(path, line_number, "unknown PLY format '" + std::string(words[1]) + "'");
            have_format = true;
        } else if (keyword == "element") {
            if (words.size() != 3) fail_at(path, line_number, "expected 'element <name> <count>'");
            element_desc element;
            element.name = std::string(words[1]);
            element.line = line_number;
            auto [end, status] =
                std::from_chars(words[2].data(), words[2].data() + words[2].size(), element.count);
            if (status != std::errc{} || end != words[2].data() + words[2].size())
                fail_at(path, line_number, "bad element count '" + std::string(words[2]) + "'");
            header.elements.push_back(std::move(element));
        } else if (keyword == "property") {
            if (header.elements.empty()) fail_at(path, line_number, "property before any element");
            element_desc& element = header.elements.back();
            property prop;
            if (words.size() >= 2 && words[1] == "list") {
                if (words.size() != 5)
                    fail_at(path, line_number,
                            "expected 'property list <count type> <item type> <name>'");
                prop.is_list = true;
                if (!parse_scalar(words[2], prop.count_type) || is_float(prop.count_type))
                    fail_at(path, line_number,
                            "bad list count type '" + std::string(words[2]) + "'");
                if (!parse_scalar(words[3], prop.type))
                    fail_at(path, line_number,
                            "unknown property type '" + std::string(words[3]) + "'");
                prop.name = std::string(words[4]);
                if ((element.name == "face" || element.name == "strand") &&
                    (prop.name == "vertex_indices" || prop.name == "vertex_index")) {
                    if (is_float(prop.type))
                        fail_at(path, line_number, element.name + " indices must be integers");
                    prop.meaning = role::indices;
                }
            } else {
                if (words.size() != 3)
                    fail_at(path, line_number, "expected 'property <type> <name>'");
                if (!parse_scalar(words[1], prop.type))
                    fail_at(path, line_number,
                            "unknown property type '" + std::string(words[1]) + "'");
                prop.name = std::string(words[2]);
                if (element.name == "vertex") {
                    prop.meaning = vertex_role(prop.name);
                } else if (element.name == "face") {
                    role meaning = vertex_role(prop.name);
                    if (meaning == role::red || meaning == role::green || meaning == role::blue)
                        prop.meaning = meaning;
                }
            }
            element.properties.push_back(std::move(prop));
        } else {
            fail_at(path, line_number, "unknown header keyword '" + std::string(keyword) + "'");
        }
    }
    if (!have_format) fail(path, "PLY header has no format line");
    header.data_offset = position;
    header.data_line = line_number + 1;
    return header;
}

}  // namespace sprune::ply_detail
