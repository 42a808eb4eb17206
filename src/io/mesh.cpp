// Mesh reader and writer dispatch by file extension.
#include "sprune/mesh.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <string>

namespace sprune {
namespace {

// The extension as written ("" if none) and in lower case.
struct extension {
    std::string written, lower;
};

extension extension_of(const std::string& path) {
    const size_t slash = path.rfind('/');
    const size_t dot = path.rfind('.');
    extension e;
    if (dot != std::string::npos && (slash == std::string::npos || dot > slash))
        e.written = path.substr(dot);
    e.lower = e.written;
    std::transform(e.lower.begin(), e.lower.end(), e.lower.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return e;
}

// A writer's check of runs of indices (faces' corners, lines' points):
// their sizes add up to the indices there are, each names a vertex.
void check_indices(const std::string& path, const char* run, size_t total, const std::vector<uint32_t>& indices,
                   const char* index, size_t vertex_count) {
    if (total != indices.size())
        throw error(path + ": cannot write: " + run + " sizes add up to " + std::to_string(total) +
                    " indices but the mesh has " + std::to_string(indices.size()));
    for (uint32_t v : indices)
        if (v >= vertex_count)
            throw error(path + ": cannot write: " + index + " " + std::to_string(v) + " out of range (" +
                        std::to_string(vertex_count) + " vertices)");
}

}  // namespace

mesh read_mesh(const std::string& path) {
    const extension e = extension_of(path);
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec)) throw error(path + ": not a regular file");
    if (e.lower == ".ply") return read_ply(path);
    if (e.lower == ".obj") return read_obj(path);
    if (e.lower == ".gltf" || e.lower == ".glb") return read_gltf(path);
    throw error(path + ": unsupported mesh format '" + e.written +
                "' (expected .ply, .obj, .gltf or .glb)");
}

void check_vertex_arrays(const std::string& path, const mesh& m) {
    const size_t vertex_count = m.positions.size();
    if (!m.colors.empty() && m.colors.size() != vertex_count)
        throw error(path + ": cannot write: mesh has " + std::to_string(m.colors.size()) + " colours for " +
                    std::to_string(vertex_count) + " vertices");
    if (!m.normals.empty() && m.normals.size() != vertex_count)
        throw error(path + ": cannot write: mesh has " + std::to_string(m.normals.size()) + " normals for " +
                    std::to_string(vertex_count) + " vertices");
}

size_t check_lines(const std::string& path, const mesh& m) {
    const size_t vertex_count = m.positions.size();
    if (!m.widths.empty() && m.widths.size() != vertex_count)
        throw error(path + ": cannot write: mesh has " + std::to_string(m.widths.size()) + " widths for " +
                    std::to_string(vertex_count) + " vertices");
    if (m.line_sizes.size() > UINT32_MAX) throw error(path + ": cannot write: too many lines for 32-bit counts");
    size_t points = 0;
    for (size_t l = 0; l < m.line_sizes.size(); ++l) {
        if (m.line_sizes[l] < 2)
            throw error(path + ": cannot write: line " + std::to_string(l) + " has " +
                        std::to_string(m.line_sizes[l]) + " points (at least 2 allowed)");
        points += m.line_sizes[l];
    }
    check_indices(path, "line", points, m.line_indices, "line index", vertex_count);
    return points;
}

void check_face_groups(const std::string& path, const mesh& m) {
    if (m.face_groups.empty()) return;
    if (m.face_groups.size() != m.face_sizes.size())
        throw error(path + ": cannot write: mesh has " + std::to_string(m.face_groups.size()) +
                    " face groups for " + std::to_string(m.face_sizes.size()) + " faces");
    for (size_t f = 0; f < m.face_groups.size(); ++f)
        if (m.face_groups[f] >= m.group_names.size())
            throw error(path + ": cannot write: face " + std::to_string(f) + " names group " +
                        std::to_string(m.face_groups[f]) + " of " + std::to_string(m.group_names.size()));
}

size_t check_faces(const std::string& path, const mesh& m) {
    const size_t vertex_count = m.positions.size();
    if (vertex_count > UINT32_MAX || m.face_sizes.size() > UINT32_MAX)
        throw error(path + ": cannot write: mesh too large for 32-bit indices");
    size_t corners = 0;
    for (size_t f = 0; f < m.face_sizes.size(); ++f) {
        if (m.face_sizes[f] < 3)
            throw error(path + ": cannot write: face " + std::to_string(f) + " has " +
                        std::to_string(m.face_sizes[f]) + " vertices (at least 3 allowed)");
        corners += m.face_sizes[f];
    }
    check_indices(path, "face", corners, m.face_indices, "index", vertex_count);
    return corners;
}

void complete_normals(mesh& m, const std::vector<bool>& given) {
    const size_t vertex_count = m.positions.size();
    m.normals.resize(vertex_count);
    std::vector<std::array<double, 3>> sum(vertex_count, {0, 0, 0});
    size_t corner = 0;
    for (uint32_t corners : m.face_sizes) {
        const uint32_t* face = m.face_indices.data() + corner;
        corner += corners;
        // Newell's method: twice the area times the unit normal, for any
        // polygon; in double, so that large coordinates do not overflow.
        std::array<double, 3> normal{0, 0, 0};
        for (uint32_t k = 0; k < corners; ++k) {
            const vec3f a = m.positions[face[k]], b = m.positions[face[(k + 1) % corners]];
            normal[0] += (double(a.y) - b.y) * (double(a.z) + b.z);
            normal[1] += (double(a.z) - b.z) * (double(a.x) + b.x);
            normal[2] += (double(a.x) - b.x) * (double(a.y) + b.y);
        }
        for (uint32_t k = 0; k < corners; ++k)
            for (int axis = 0; axis < 3; ++axis) sum[face[k]][size_t(axis)] += normal[size_t(axis)];
    }
    for (size_t v = 0; v < vertex_count; ++v) {
        if (v < given.size() && given[v]) continue;
        const std::array<double, 3>& n = sum[v];
        const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        m.normals[v] = len > 0 && std::isfinite(len) ? vec3f{float(n[0] / len), float(n[1] / len), float(n[2] / len)}
                                                     : vec3f{0, 0, 1};
    }
}

void write_mesh(const std::string& path, const mesh& m) {
    const extension e = extension_of(path);
    if (e.lower == ".ply") return write_ply(path, m);
    if (e.lower == ".obj") return write_obj(path, m);
    if (e.lower == ".glb") return write_gltf(path, m, /*binary=*/true);
    if (e.lower == ".gltf") return write_gltf(path, m, /*binary=*/false);
    throw error(path + ": cannot write mesh format '" + e.written +
                "' (expected .ply, .obj, .glb or .gltf)");
}

}  // namespace sprune
