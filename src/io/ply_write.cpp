// PLY writer: binary little-endian, float positions and normals, sRGB uchar
// colours (float for strands), uint face and strand lists counted by a uchar,
// or by a uint where a face or strand has more than 255 vertices (the reader
// is ply.cpp).
#include <algorithm>
#include <bit>
#include <cstring>
#include <string>
#include <vector>

#include "sprune/mesh.h"
#include "sprune/text_file.h"

namespace sprune {

namespace {

void append_bytes(std::string& out, const void* bytes, size_t size) {
    out.append(static_cast<const char*>(bytes), size);
}

template <class T>
void append_le(std::string& out, T value) {
    char bytes[sizeof(T)];
    std::memcpy(bytes, &value, sizeof(T));
    if constexpr (std::endian::native == std::endian::big) std::reverse(bytes, bytes + sizeof(T));
    append_bytes(out, bytes, sizeof(T));
}

}  // namespace

void write_ply(const std::string& path, const mesh& m) {
    const size_t vertex_count = m.positions.size();
    const size_t face_count = m.face_sizes.size();
    const bool with_colors = !m.colors.empty();
    const bool with_normals = !m.normals.empty();
    const bool with_face_colors = !m.face_colors.empty();
    check_vertex_arrays(path, m);
    if (with_face_colors && m.face_colors.size() != face_count)
        throw error(path + ": cannot write: mesh has " + std::to_string(m.face_colors.size()) +
                    " face colours for " + std::to_string(face_count) + " faces");
    const size_t corners = check_faces(path, m);
    const size_t line_count = m.line_sizes.size();
    const size_t points = check_lines(path, m);
    const auto fits_uchar = [](const std::vector<uint32_t>& sizes) {
        return std::all_of(sizes.begin(), sizes.end(), [](uint32_t n) { return n <= 255; });
    };
    const bool face_uchar = fits_uchar(m.face_sizes), line_uchar = fits_uchar(m.line_sizes);
    // Strands keep their colours as floats (linear), their widths per vertex.
    const bool float_colors = line_count > 0;
    const bool with_widths = !m.widths.empty();

    std::string header = "ply\nformat binary_little_endian 1.0\ncomment written by sprune\n";
    if (m.bspline_lines) header += "obj_info curve bspline\n";
    header += "element vertex " + std::to_string(vertex_count) + "\n";
    header += "property float x\nproperty float y\nproperty float z\n";
    if (with_normals) header += "property float nx\nproperty float ny\nproperty float nz\n";
    if (with_colors)
        header += float_colors ? "property float red\nproperty float green\nproperty float blue\n"
                               : "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    if (with_widths) header += "property float width\n";
    if (face_count > 0 || line_count == 0) {
        header += "element face " + std::to_string(face_count) + "\n";
        header += face_uchar ? "property list uchar uint vertex_indices\n" : "property list uint uint vertex_indices\n";
        if (with_face_colors)
            header += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    }
    if (line_count > 0)
        header += "element strand " + std::to_string(line_count) +
                  (line_uchar ? "\nproperty list uchar uint vertex_indices\n" : "\nproperty list uint uint vertex_indices\n");
    header += "end_header\n";

    const size_t vertex_bytes = 12 + (with_normals ? 12 : 0) + (with_colors ? (float_colors ? 12 : 3) : 0) +
                                (with_widths ? 4 : 0);
    std::string out;
    out.reserve(header.size() + vertex_count * vertex_bytes + face_count * (face_uchar ? 1 : 4) +
                (with_face_colors ? face_count * 3 : 0) + line_count * (line_uchar ? 1 : 4) + (corners + points) * 4);
    out += header;
    auto append_color = [&out](vec3f c) {
        const uint8_t codes[3] = {linear_to_srgb8(c.x), linear_to_srgb8(c.y), linear_to_srgb8(c.z)};
        append_bytes(out, codes, 3);
    };
    for (size_t i = 0; i < vertex_count; ++i) {
        append_le(out, m.positions[i].x);
        append_le(out, m.positions[i].y);
        append_le(out, m.positions[i].z);
        if (with_normals) {
            append_le(out, m.normals[i].x);
            append_le(out, m.normals[i].y);
            append_le(out, m.normals[i].z);
        }
        if (with_colors && float_colors) {
            append_le(out, std::clamp(m.colors[i].x, 0.0f, 1.0f));  // as the reader clamps them
            append_le(out, std::clamp(m.colors[i].y, 0.0f, 1.0f));
            append_le(out, std::clamp(m.colors[i].z, 0.0f, 1.0f));
        } else if (with_colors) {
            append_color(m.colors[i]);
        }
        if (with_widths) append_le(out, m.widths[i]);
    }
    size_t corner = 0;
    for (size_t f = 0; f < face_count; ++f) {
        if (face_uchar)
            out.push_back(static_cast<char>(m.face_sizes[f]));
        else
            append_le(out, m.face_sizes[f]);
        for (uint32_t k = 0; k < m.face_sizes[f]; ++k) append_le(out, m.face_indices[corner++]);
        if (with_face_colors) append_color(m.face_colors[f]);
    }
    for (size_t l = 0, point = 0; l < line_count; ++l) {
        if (line_uchar)
            out.push_back(static_cast<char>(m.line_sizes[l]));
        else
            append_le(out, m.line_sizes[l]);
        for (uint32_t k = 0; k < m.line_sizes[l]; ++k) append_le(out, m.line_indices[point++]);
    }
    write_text_file(path, out);
}

}  // namespace sprune
