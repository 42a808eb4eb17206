// OBJ reader, over tinyobjloader (Debian's compiled library), without
// triangulation so that quads stay quads; and OBJ writer.
//
// tinyobjloader reads "nan" as 0 and accepts indices past the end with only
// a warning, so we check both ourselves: a quick scan of the "v" lines for
// non-finite coordinates (with line numbers), and every face index after.
#include <tiny_obj_loader.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "sprune/mesh.h"
#include "sprune/text_file.h"

namespace sprune {
namespace {

[[noreturn]] void fail(const std::string& path, const std::string& message) {
    throw error(path + ": " + message);
}

std::string read_text_file(const std::string& path) { return read_regular_file(path); }

bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r'; }

// Checks every "v x y z ..." line: three numbers, all finite.
void check_vertex_lines(const std::string& path, std::string_view text) {
    size_t line_number = 0;
    size_t vertex_number = 0;
    size_t position = 0;
    while (position < text.size()) {
        size_t newline = text.find('\n', position);
        if (newline == std::string_view::npos) newline = text.size();
        std::string_view line = text.substr(position, newline - position);
        position = newline + 1;
        ++line_number;
        size_t i = 0;
        while (i < line.size() && is_blank(line[i])) ++i;
        if (i + 1 >= line.size() || line[i] != 'v' || !is_blank(line[i + 1])) continue;
        ++vertex_number;
        i += 2;
        for (int axis = 0; axis < 3; ++axis) {
            while (i < line.size() && is_blank(line[i])) ++i;
            size_t start = i;
            while (i < line.size() && !is_blank(line[i])) ++i;
            std::string_view word = line.substr(start, i - start);
            const char* first = word.data();
            const char* last = first + word.size();
            if (first < last && *first == '+') ++first;
            double value = 0;
            auto [end, status] = std::from_chars(first, last, value);
            const std::string prefix = path + ":" + std::to_string(line_number) + ": ";
            if (word.empty() ||
                (status != std::errc{} && status != std::errc::result_out_of_range) || end != last)
                throw error(prefix + "vertex " + std::to_string(vertex_number) +
                            " has a bad coordinate '" + std::string(word.substr(0, 32)) + "'");
            if (status == std::errc::result_out_of_range || !std::isfinite(value))
                throw error(prefix + "vertex " + std::to_string(vertex_number) +
                            " has a non-finite coordinate");
        }
    }
}

std::string first_line(const std::string& text) {
    std::string line = text.substr(0, text.find('\n'));
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    return line;
}

// The material libraries an OBJ names ("mtllib"), relative to its folder,
// read only when they are regular files: tinyobjloader's own reader opens
// whatever the name leads to, and "mtllib ../../dev/zero" or a FIFO read
// forever. Anything else is skipped as a missing library is (a warning;
// the faces grey).
class regular_material_reader : public tinyobj::MaterialReader {
public:
    explicit regular_material_reader(std::string folder) : folder_(std::move(folder)) {}
    bool operator()(const std::string& name, std::vector<tinyobj::material_t>* materials,
                    std::map<std::string, int>* names, std::string* warning,
                    std::string* message) override {
        const std::string path = folder_ + name;
        std::istringstream in;
        try {
            in.str(read_regular_file(path));
        } catch (const error&) {
            if (warning) *warning += "material library '" + name + "' is not a readable file\n";
            return false;
        }
        tinyobj::LoadMtl(names, materials, &in, warning, message);
        return true;
    }

private:
    std::string folder_;
};

float clamp_unit(float value) {
    return std::isfinite(value) ? std::clamp(value, 0.0f, 1.0f) : 0.5f;
}


// Whether the text has the comment line "# curve bspline" (sprune's writer
// marks B-spline control points so; a trailing \r is allowed).
bool marks_bspline_lines(std::string_view text) {
    constexpr std::string_view mark = "# curve bspline";
    for (size_t at = 0; at < text.size();) {
        const size_t end = std::min(text.find('\n', at), text.size());
        std::string_view line = text.substr(at, end - at);
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        if (line == mark) return true;
        at = end + 1;
    }
    return false;
}
}  // namespace

mesh read_obj(const std::string& path) {
    const std::string text = read_text_file(path);
    check_vertex_lines(path, text);

    std::string folder;
    size_t slash = path.rfind('/');
    if (slash != std::string::npos) folder = path.substr(0, slash + 1);
    regular_material_reader material_reader(folder);

    tinyobj::attrib_t attrib;
    std::vector<tinyobj::shape_t> shapes;
    std::vector<tinyobj::material_t> materials;
    std::string warning, message;
    std::istringstream stream(text);
    const bool triangulate = false;
    const bool default_vertex_colors = false;  // colours only where the file has them
    if (!tinyobj::LoadObj(&attrib, &shapes, &materials, &warning, &message, &stream,
                          &material_reader, triangulate, default_vertex_colors))
        fail(path, message.empty() ? "cannot parse OBJ" : first_line(message));

    const size_t vertex_count = attrib.vertices.size() / 3;
    if (vertex_count == 0) fail(path, "not an OBJ mesh (no vertices)");

    mesh result;
    result.bspline_lines = marks_bspline_lines(text);
    result.positions.resize(vertex_count);
    for (size_t i = 0; i < vertex_count; ++i) {
        result.positions[i] = {attrib.vertices[3 * i], attrib.vertices[3 * i + 1],
                               attrib.vertices[3 * i + 2]};
        if (!is_finite(result.positions[i]))  // e.g. an overflowing literal
            fail(path, "vertex " + std::to_string(i + 1) + " has a non-finite coordinate");
    }
    if (attrib.colors.size() == attrib.vertices.size()) {
        // sRGB-encoded, as Blender's importer and exporter and MeshLab take them.
        result.colors.resize(vertex_count);
        for (size_t i = 0; i < vertex_count; ++i)
            result.colors[i] = {srgb_to_linear(clamp_unit(attrib.colors[3 * i])),
                                srgb_to_linear(clamp_unit(attrib.colors[3 * i + 1])),
                                srgb_to_linear(clamp_unit(attrib.colors[3 * i + 2]))};
    }

    const size_t normal_count = attrib.normals.size() / 3;
    std::vector<bool> has_normal;
    bool any_normal = false;
    const bool use_materials = !materials.empty();
    size_t face_number = 0;
    const bool named = std::any_of(shapes.begin(), shapes.end(),
                                   [](const tinyobj::shape_t& s) { return !s.name.empty(); });
    size_t line_number = 0;  // "l" lines read, for messages
    for (const tinyobj::shape_t& shape : shapes) {
        const tinyobj::mesh_t& shape_mesh = shape.mesh;
        uint32_t group = 0;
        if (named && !shape_mesh.num_face_vertices.empty()) {
            const std::string name = shape.name.empty() ? "default" : shape.name;
            auto it = std::find(result.group_names.begin(), result.group_names.end(), name);
            group = uint32_t(it - result.group_names.begin());
            if (it == result.group_names.end()) result.group_names.push_back(name);
        }
        // A line of 2 or more points that starts at the vertex where the
        // line before it ended continues it: Blender writes a strand as one
        // "l a b" line an edge, in order.
        const tinyobj::lines_t& lines = shape.lines;
        for (size_t l = 0, k = 0; l < lines.num_line_vertices.size(); ++l) {
            ++line_number;
            const size_t points = size_t(std::max(0, lines.num_line_vertices[l]));
            if (k + points > lines.indices.size()) fail(path, "line " + std::to_string(line_number) + " is cut short");
            const bool continues = points >= 2 && !result.line_indices.empty() && result.line_sizes.back() >= 2 &&
                                   lines.indices[k].vertex_index == int(result.line_indices.back());
            for (size_t p = 0; p < points; ++p, ++k) {
                const int v = lines.indices[k].vertex_index;
                if (v < 0 || static_cast<size_t>(v) >= vertex_count)
                    fail(path, "line " + std::to_string(line_number) +
                                   " references a vertex that does not exist (" + std::to_string(vertex_count) +
                                   " vertices)");
                if (!(continues && p == 0)) result.line_indices.push_back(uint32_t(v));
            }
            if (continues)
                result.line_sizes.back() += uint32_t(points - 1);
            else
                result.line_sizes.push_back(uint32_t(points));
        }
        size_t corner = 0;
        for (size_t f = 0; f < shape_mesh.num_face_vertices.size(); ++f, ++face_number) {
            const unsigned corners = shape_mesh.num_face_vertices[f];
            if (corners < 3)
                fail(path, "face " + std::to_string(face_number + 1) + " has " +
                               std::to_string(corners) + " vertices (at least 3 needed)");
            result.face_sizes.push_back(corners);
            if (named) result.face_groups.push_back(group);
            for (unsigned k = 0; k < corners; ++k, ++corner) {
                const tinyobj::index_t& index = shape_mesh.indices[corner];
                if (index.vertex_index < 0 ||
                    static_cast<size_t>(index.vertex_index) >= vertex_count)
                    fail(path, "face " + std::to_string(face_number + 1) +
                                   " references a vertex that does not exist (" +
                                   std::to_string(vertex_count) + " vertices)");
                const uint32_t v = static_cast<uint32_t>(index.vertex_index);
                result.face_indices.push_back(v);
                // A vertex with different normals at different corners keeps
                // the normal of the first corner that gives it one.
                if (index.normal_index >= 0 &&
                    static_cast<size_t>(index.normal_index) < normal_count) {
                    if (!any_normal) {
                        any_normal = true;
                        result.normals.assign(vertex_count, vec3f{});
                        has_normal.assign(vertex_count, false);
                    }
                    if (!has_normal[v]) {
                        has_normal[v] = true;
                        const size_t n = static_cast<size_t>(index.normal_index);
                        result.normals[v] = {attrib.normals[3 * n], attrib.normals[3 * n + 1],
                                             attrib.normals[3 * n + 2]};
                    }
                }
            }
            if (use_materials) {
                const int id = f < shape_mesh.material_ids.size() ? shape_mesh.material_ids[f] : -1;
                if (id >= 0 && static_cast<size_t>(id) < materials.size()) {
                    const tinyobj::material_t& material = materials[static_cast<size_t>(id)];
                    result.face_colors.push_back({clamp_unit(material.diffuse[0]),
                                                  clamp_unit(material.diffuse[1]),
                                                  clamp_unit(material.diffuse[2])});
                } else {
                    result.face_colors.push_back({0.5f, 0.5f, 0.5f});  // no material: mid grey
                }
            }
        }
    }
    if (result.face_sizes.empty() && result.line_sizes.empty())
        fail(path, "no elements found: the mesh has no faces and no lines");
    if (any_normal && std::find(has_normal.begin(), has_normal.end(), false) != has_normal.end())
        complete_normals(result, has_normal);
    return result;
}

// A group name OBJ can hold: one word (white space and control characters
// become '_'; an empty name becomes "group<index>").
static std::string obj_group_name(const std::string& name, size_t index) {
    if (name.empty()) return "group" + std::to_string(index);
    std::string word = name;
    for (char& c : word)
        if (static_cast<unsigned char>(c) <= ' ' || c == 0x7f) c = '_';
    return word;
}

void write_obj(const std::string& path, const mesh& m) {
    const size_t vertex_count = m.positions.size();
    const size_t face_count = m.face_sizes.size();
    check_vertex_arrays(path, m);
    check_face_groups(path, m);
    const size_t corners = check_faces(path, m);
    const size_t points = check_lines(path, m);
    const bool grouped = !m.face_groups.empty();

    std::vector<size_t> first_corner(face_count);
    for (size_t f = 0, corner = 0; f < face_count; ++f) {
        first_corner[f] = corner;
        corner += m.face_sizes[f];
    }

    std::string out = "# written by sprune: vertex colours sRGB-encoded\n";
    // OBJ's l lines are polylines: a B-spline's control points are marked as such.
    if (!m.line_sizes.empty() && m.bspline_lines) out += "# curve bspline\n";
    out.reserve(vertex_count * (m.colors.empty() ? 40 : 70) + (corners + points) * 12);
    char line[256];
    for (size_t i = 0; i < vertex_count; ++i) {
        const vec3f p = m.positions[i];
        int n = std::snprintf(line, sizeof line, "v %.9g %.9g %.9g", p.x, p.y, p.z);
        if (!m.colors.empty()) {
            const vec3f c = m.colors[i];
            n += std::snprintf(line + n, sizeof line - size_t(n), " %.6f %.6f %.6f",
                               linear_to_srgb(std::clamp(c.x, 0.0f, 1.0f)),
                               linear_to_srgb(std::clamp(c.y, 0.0f, 1.0f)),
                               linear_to_srgb(std::clamp(c.z, 0.0f, 1.0f)));
        }
        out.append(line, size_t(n));
        out.push_back('\n');
    }
    for (const vec3f& normal : m.normals) {
        int n = std::snprintf(line, sizeof line, "vn %.7g %.7g %.7g\n", normal.x, normal.y, normal.z);
        out.append(line, size_t(n));
    }
    auto write_face = [&](size_t f) {
        out.push_back('f');
        for (uint32_t k = 0; k < m.face_sizes[f]; ++k) {
            const uint32_t v = m.face_indices[first_corner[f] + k] + 1;
            const int n = m.normals.empty() ? std::snprintf(line, sizeof line, " %u", v)
                                            : std::snprintf(line, sizeof line, " %u//%u", v, v);
            out.append(line, size_t(n));
        }
        out.push_back('\n');
    };
    if (!grouped) {
        for (size_t f = 0; f < face_count; ++f) write_face(f);
    } else {
        // One run per group: faces bucketed by group, file order kept within each.
        std::vector<std::vector<uint32_t>> members(m.group_names.size());
        for (size_t f = 0; f < face_count; ++f) members[m.face_groups[f]].push_back(uint32_t(f));
        for (size_t g = 0; g < members.size(); ++g) {
            if (members[g].empty()) continue;
            out += "g " + obj_group_name(m.group_names[g], g) + "\n";
            for (uint32_t f : members[g]) write_face(f);
        }
    }
    // Strands, one "l a b" line a segment, in order, as Blender writes and
    // reads them (its importer keeps only a longer line's first segment);
    // the reader joins them back. OBJ holds no widths.
    for (size_t l = 0, point = 0; l < m.line_sizes.size(); ++l, ++point)
        for (uint32_t k = 0; k + 1 < m.line_sizes[l]; ++k, ++point) {
            const int n = std::snprintf(line, sizeof line, "l %u %u\n", m.line_indices[point] + 1,
                                        m.line_indices[point + 1] + 1);
            out.append(line, size_t(n));
        }
    write_text_file(path, out);
}

}  // namespace sprune
