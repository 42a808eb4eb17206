// glTF 2.0 reader and writer, over Debian's tinygltf (libtinygltf.so).
//
// tinygltf parses the JSON and loads the buffers (GLB chunk, data URIs,
// files beside the .gltf); everything it hands back is checked here before
// a byte is read: accessor, buffer view and buffer ranges, strides,
// component types, index values. Images are never decoded: an image loader
// that keeps nothing is installed, since only base-colour factors are used.
#include <sys/stat.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "sprune/mesh.h"
#include "sprune/text_file.h"

namespace sprune {
namespace {

[[noreturn]] void fail(const std::string& path, const std::string& message) {
    throw error(path + ": " + message);
}

std::string first_line(std::string text) {
    text = text.substr(0, text.find('\n'));
    while (!text.empty() && (text.back() == '\r' || text.back() == ' ')) text.pop_back();
    return text;
}

// Why path cannot be read as a whole file: missing, or larger than glTF's
// 4 GiB; empty if it can (read_regular_file then refuses, at once, what is
// not a regular file: a FIFO would block the open, a device never end).
std::string unreadable(const std::string& path) {
    struct stat st;
    if (::stat(path.c_str(), &st) != 0) return std::string("cannot open: ") + std::strerror(errno);
    if (S_ISREG(st.st_mode) && uint64_t(st.st_size) > UINT32_MAX) return "larger than 4 GiB";
    return {};
}

std::string read_bytes(const std::string& path) {
    if (std::string why = unreadable(path); !why.empty()) fail(path, why);
    return read_regular_file(path);
}

// tinygltf's reader of the files a .gltf names (buffers; images are
// skipped), refusing what unreadable() refuses before opening it.
bool read_whole_file(std::vector<unsigned char>* out, std::string* err, const std::string& path, void* user) {
    if (std::string why = unreadable(path); !why.empty()) {
        if (err) *err = path + ": " + why;
        return false;
    }
    (void)user;
    try {
        const std::string bytes = read_regular_file(path);
        out->assign(bytes.begin(), bytes.end());
    } catch (const error& e) {
        if (err) *err = e.what();
        return false;
    }
    return true;
}

// tinygltf's own FileExists opens the file, which blocks on a FIFO: stat it.
bool file_exists(const std::string& path, void*) {
    struct stat st;
    return ::stat(path.c_str(), &st) == 0;
}

// Keeps no pixels: textures are not used, and not decoding them keeps
// stb_image away from untrusted bytes.
bool skip_image(tinygltf::Image*, const int, std::string*, std::string*, int, int,
                const unsigned char*, int, void*) {
    return true;
}

// A column-major 4x4 matrix, as glTF stores them.
using mat4 = std::array<double, 16>;

constexpr mat4 identity = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

mat4 multiply(const mat4& a, const mat4& b) {
    mat4 out{};
    for (int col = 0; col < 4; ++col)
        for (int row = 0; row < 4; ++row) {
            double sum = 0;
            for (int k = 0; k < 4; ++k) sum += a[k * 4 + row] * b[col * 4 + k];
            out[col * 4 + row] = sum;
        }
    return out;
}

// A node's local transform: its matrix, or translation * rotation * scale.
mat4 local_transform(const std::string& path, const tinygltf::Node& node, size_t index) {
    const std::string where = "node " + std::to_string(index) + ": ";
    if (!node.matrix.empty()) {
        if (node.matrix.size() != 16) fail(path, where + "matrix needs 16 numbers");
        mat4 m;
        std::copy(node.matrix.begin(), node.matrix.end(), m.begin());
        return m;
    }
    double t[3] = {0, 0, 0}, s[3] = {1, 1, 1}, q[4] = {0, 0, 0, 1};
    if (!node.translation.empty()) {
        if (node.translation.size() != 3) fail(path, where + "translation needs 3 numbers");
        std::copy(node.translation.begin(), node.translation.end(), t);
    }
    if (!node.scale.empty()) {
        if (node.scale.size() != 3) fail(path, where + "scale needs 3 numbers");
        std::copy(node.scale.begin(), node.scale.end(), s);
    }
    if (!node.rotation.empty()) {
        if (node.rotation.size() != 4) fail(path, where + "rotation needs 4 numbers");
        std::copy(node.rotation.begin(), node.rotation.end(), q);
        const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
        if (!(norm > 0)) fail(path, where + "rotation is not a unit quaternion");
        for (double& v : q) v /= norm;
    }
    const double x = q[0], y = q[1], z = q[2], w = q[3];
    const double r[9] = {1 - 2 * (y * y + z * z), 2 * (x * y + z * w),     2 * (x * z - y * w),
                         2 * (x * y - z * w),     1 - 2 * (x * x + z * z), 2 * (y * z + x * w),
                         2 * (x * z + y * w),     2 * (y * z - x * w),     1 - 2 * (x * x + y * y)};
    mat4 m = identity;
    for (int col = 0; col < 3; ++col)
        for (int row = 0; row < 3; ++row) m[col * 4 + row] = r[col * 3 + row] * s[col];
    m[12] = t[0], m[13] = t[1], m[14] = t[2];
    return m;
}

// Of the upper 3x3 (column-major).
double determinant3(const mat4& m) {
    return m[0] * (m[5] * m[10] - m[9] * m[6]) - m[4] * (m[1] * m[10] - m[9] * m[2]) +
           m[8] * (m[1] * m[6] - m[5] * m[2]);
}

vec3f transform_point(const mat4& m, vec3f p) {
    return {float(m[0] * p.x + m[4] * p.y + m[8] * p.z + m[12]),
            float(m[1] * p.x + m[5] * p.y + m[9] * p.z + m[13]),
            float(m[2] * p.x + m[6] * p.y + m[10] * p.z + m[14])};
}

// Normals go through the inverse transpose of the upper 3x3, which is the
// cofactor matrix up to a scale that renormalising removes.
vec3f transform_normal(const mat4& m, vec3f n) {
    const vec3f c0{float(m[0]), float(m[1]), float(m[2])};
    const vec3f c1{float(m[4]), float(m[5]), float(m[6])};
    const vec3f c2{float(m[8]), float(m[9]), float(m[10])};
    const vec3f r0 = cross(c1, c2), r1 = cross(c2, c0), r2 = cross(c0, c1);
    vec3f out = r0 * n.x + r1 * n.y + r2 * n.z;
    if (dot(c0, r0) < 0) out = out * -1.0f;  // a mirroring transform
    const float len = length(out);
    return len > 0 ? out * (1.0f / len) : out;
}

// One accessor's values (integers normalised to [0, 1] when asked; a double
// holds every uint32 index exactly), components per element given by its type.
struct accessor_values {
    std::vector<double> values;
    int components = 0;
    size_t count = 0;
};

class gltf_reader {
public:
    gltf_reader(const std::string& path, const tinygltf::Model& model)
        : path_(path), model_(model) {}

    mesh read() {
        // Geometry held in a form sprune does not decode; other required
        // extensions (materials, texture transforms) change no geometry.
        // A required extension must be one that leaves the geometry as the
        // core spec reads it: materials, textures, lights. Any other
        // (compression, quantisation, EXT_mesh_gpu_instancing, ...) would be
        // read wrong, or as one copy: refused.
        for (const std::string& name : model_.extensionsRequired)
            if (!name.starts_with("KHR_materials_") && !name.starts_with("KHR_texture_") &&
                !name.starts_with("EXT_texture_") && name != "KHR_lights_punctual")
                fail(path_, "requires extension " + name + ", which sprune does not read");
        std::vector<int> roots;
        if (!model_.scenes.empty()) {
            const int scene = model_.defaultScene >= 0 ? model_.defaultScene : 0;
            if (size_t(scene) >= model_.scenes.size())
                fail(path_, "default scene " + std::to_string(scene) + " does not exist");
            roots = model_.scenes[size_t(scene)].nodes;
            visited_.assign(model_.nodes.size(), false);
            for (int node : roots) visit(node, identity);
        } else {
            for (size_t m = 0; m < model_.meshes.size(); ++m) add_mesh(m, identity);
        }
        if (out_.face_sizes.empty() && out_.line_sizes.empty())
            fail(path_, "no elements found: the glTF scene has no triangles and no lines");
        if (lines_have_widths_) out_.widths.resize(out_.positions.size(), 0.0f);
        // Normals where some primitives give them: the others' computed.
        if (std::find(normal_given_.begin(), normal_given_.end(), true) == normal_given_.end())
            out_.normals.clear();
        else if (std::find(normal_given_.begin(), normal_given_.end(), false) != normal_given_.end())
            complete_normals(out_, normal_given_);
        if (!any_color_) out_.colors.clear();
        return std::move(out_);
    }

private:
    // The node and its descendants, depth first, in the file's order; with
    // a stack of its own, not the call stack (a chain of 30,000 nodes, 700
    // KB of JSON, overflowed that).
    void visit(int root, const mat4& root_parent) {
        std::vector<std::pair<int, mat4>> pending{{root, root_parent}};
        while (!pending.empty()) {
            const auto [index, parent] = pending.back();
            pending.pop_back();
            if (index < 0 || size_t(index) >= model_.nodes.size())
                fail(path_, "node " + std::to_string(index) + " does not exist");
            if (visited_[size_t(index)])
                fail(path_, "node " + std::to_string(index) + " is reached twice (a cycle or a shared child)");
            visited_[size_t(index)] = true;
            const tinygltf::Node& node = model_.nodes[size_t(index)];
            const mat4 world = multiply(parent, local_transform(path_, node, size_t(index)));
            if (node.mesh >= 0) {
                if (size_t(node.mesh) >= model_.meshes.size())
                    fail(path_, "node " + std::to_string(index) + " names mesh " +
                                    std::to_string(node.mesh) + ", which does not exist");
                add_mesh(size_t(node.mesh), world);
            }
            for (auto child = node.children.rbegin(); child != node.children.rend(); ++child)
                pending.emplace_back(*child, world);
        }
    }

    uint32_t group_of(size_t mesh_index) {
        const tinygltf::Mesh& m = model_.meshes[mesh_index];
        const std::string name = m.name.empty() ? "mesh" + std::to_string(mesh_index) : m.name;
        auto it = std::find(out_.group_names.begin(), out_.group_names.end(), name);
        if (it != out_.group_names.end()) return uint32_t(it - out_.group_names.begin());
        out_.group_names.push_back(name);
        return uint32_t(out_.group_names.size() - 1);
    }

    void add_mesh(size_t mesh_index, const mat4& world) {
        const tinygltf::Mesh& m = model_.meshes[mesh_index];
        for (size_t p = 0; p < m.primitives.size(); ++p) {
            const std::string where =
                "mesh " + std::to_string(mesh_index) + " primitive " + std::to_string(p) + ": ";
            add_primitive(m.primitives[p], world, group_of(mesh_index), where);
        }
    }

    void add_primitive(const tinygltf::Primitive& primitive, const mat4& world, uint32_t group,
                       const std::string& where) {
        const int mode = primitive.mode < 0 ? TINYGLTF_MODE_TRIANGLES : primitive.mode;
        if (mode < 0 || mode > TINYGLTF_MODE_TRIANGLE_FAN)
            fail(path_, where + "unknown mode " + std::to_string(mode));
        if (mode == TINYGLTF_MODE_POINTS || mode == TINYGLTF_MODE_LINE_LOOP) return;  // nothing to prune
        const bool lines = mode == TINYGLTF_MODE_LINE || mode == TINYGLTF_MODE_LINE_STRIP;
        auto position = primitive.attributes.find("POSITION");
        if (position == primitive.attributes.end()) fail(path_, where + "has no POSITION");
        const accessor_values positions =
            read_accessor(position->second, where + "POSITION", {TINYGLTF_COMPONENT_TYPE_FLOAT}, {3});
        const size_t vertex_count = positions.count;
        const size_t base = out_.positions.size();
        if (base + vertex_count > UINT32_MAX) fail(path_, "too many vertices for 32-bit indices");

        for (size_t i = 0; i < vertex_count; ++i) {
            const double* v = &positions.values[3 * i];
            const vec3f p = transform_point(world, {float(v[0]), float(v[1]), float(v[2])});
            if (!is_finite(p))
                fail(path_, where + "vertex " + std::to_string(i) + " has a non-finite coordinate");
            out_.positions.push_back(p);
        }

        auto normal = lines ? primitive.attributes.end() : primitive.attributes.find("NORMAL");
        normal_given_.resize(base + vertex_count, normal != primitive.attributes.end());
        if (normal != primitive.attributes.end()) {
            const accessor_values normals = read_vertex_attribute(
                normal->second, where + "NORMAL", {TINYGLTF_COMPONENT_TYPE_FLOAT}, {3}, vertex_count);
            out_.normals.resize(base);
            for (size_t i = 0; i < vertex_count; ++i) {
                const double* n = &normals.values[3 * i];
                const vec3f transformed = transform_normal(world, {float(n[0]), float(n[1]), float(n[2])});
                if (!is_finite(transformed))
                    fail(path_, where + "vertex " + std::to_string(i) + " has a non-finite normal");
                out_.normals.push_back(transformed);
            }
        }

        vec3f factor{1, 1, 1};
        bool colored = false;
        if (primitive.material >= 0) {
            if (size_t(primitive.material) >= model_.materials.size())
                fail(path_, where + "material " + std::to_string(primitive.material) + " does not exist");
            const std::vector<double>& f =
                model_.materials[size_t(primitive.material)].pbrMetallicRoughness.baseColorFactor;
            if (f.size() != 4) fail(path_, where + "baseColorFactor needs 4 numbers");
            factor = {clamp_unit(f[0]), clamp_unit(f[1]), clamp_unit(f[2])};
            colored = true;
        }
        out_.colors.resize(base, vec3f{1, 1, 1});  // earlier primitives without colour: white
        auto color = primitive.attributes.find("COLOR_0");
        if (color != primitive.attributes.end()) {
            const accessor_values colors = read_vertex_attribute(
                color->second, where + "COLOR_0",
                {TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                 TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT},
                {3, 4}, vertex_count);
            for (size_t i = 0; i < vertex_count; ++i) {
                const double* c = &colors.values[size_t(colors.components) * i];
                out_.colors.push_back({clamp_unit(c[0]) * factor.x, clamp_unit(c[1]) * factor.y,
                                       clamp_unit(c[2]) * factor.z});
            }
            colored = true;
        } else {
            out_.colors.resize(base + vertex_count, factor);
        }
        any_color_ |= colored;

        std::vector<uint32_t> indices;
        if (primitive.indices >= 0) {
            const accessor_values read = read_accessor(
                primitive.indices, where + "indices",
                {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                 TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT},
                {1}, /*normalise=*/false);
            indices.assign(read.values.begin(), read.values.end());
        } else {
            indices.resize(vertex_count);
            for (size_t i = 0; i < vertex_count; ++i) indices[i] = uint32_t(i);
        }
        for (size_t k = 0; k < indices.size(); ++k)
            if (indices[k] >= vertex_count)
                fail(path_, where + "index " + std::to_string(indices[k]) + " out of range (" +
                                std::to_string(vertex_count) + " vertices)");

        if (lines) {
            add_lines(primitive, mode, indices, world, base, vertex_count, where);
            return;
        }
        // A mirroring transform (negative determinant) turns the winding
        // round (glTF 2.0, 3.7.4): swapping two corners keeps the faces
        // counter-clockwise about their normals.
        const bool mirrored = determinant3(world) < 0;
        // Meshes and primitives may share accessors, so a small file can
        // name many copies: the total is bounded by what a mesh can index.
        const size_t triangles = mode == TINYGLTF_MODE_TRIANGLES ? indices.size() / 3
                                 : indices.size() >= 2          ? indices.size() - 2
                                                                : 0;
        if (out_.face_sizes.size() + triangles > UINT32_MAX)
            fail(path_, where + "makes more than 2^32 - 1 triangles in all");
        auto add_triangle = [&](uint32_t a, uint32_t b, uint32_t c) {
            if (mirrored) std::swap(b, c);
            out_.face_sizes.push_back(3);
            out_.face_indices.insert(out_.face_indices.end(),
                                     {uint32_t(base + a), uint32_t(base + b), uint32_t(base + c)});
            out_.face_groups.push_back(group);
        };
        if (mode == TINYGLTF_MODE_TRIANGLES) {
            if (indices.size() % 3 != 0)
                fail(path_, where + std::to_string(indices.size()) +
                                " indices for TRIANGLES, not a multiple of 3");
            for (size_t k = 0; k + 2 < indices.size(); k += 3)
                add_triangle(indices[k], indices[k + 1], indices[k + 2]);
        } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
            for (size_t k = 0; k + 2 < indices.size(); ++k) {
                if (k % 2 == 0)
                    add_triangle(indices[k], indices[k + 1], indices[k + 2]);
                else
                    add_triangle(indices[k + 1], indices[k], indices[k + 2]);
            }
        } else {
            for (size_t k = 1; k + 1 < indices.size(); ++k)
                add_triangle(indices[0], indices[k], indices[k + 1]);
        }
    }

    // A LINE_STRIP primitive is one strand through its indices; a LINES
    // primitive's segments (pairs of indices) are joined into one strand
    // while each segment starts at the index where the one before it ended.
    // Widths: the _WIDTH attribute (float scalar) times the node's scale (the
    // cube root of its determinant), or none, where the whole scene must
    // have none (prepare's --width then gives them). The primitive's extras
    // {"curve": "bspline"} (sprune's writer) make the strands B-splines of
    // their points; every line primitive must then say so.
    void add_lines(const tinygltf::Primitive& primitive, int mode, const std::vector<uint32_t>& indices,
                   const mat4& world, size_t base, size_t vertex_count, const std::string& where) {
        auto width = primitive.attributes.find("_WIDTH");
        const bool with_widths = width != primitive.attributes.end();
        if (lines_seen_ && with_widths != lines_have_widths_)
            fail(path_, where + (with_widths ? "has _WIDTH and an earlier line primitive has not"
                                             : "has no _WIDTH and an earlier line primitive has"));
        const bool bspline = primitive.extras.IsObject() && primitive.extras.Has("curve") &&
                             primitive.extras.Get("curve").IsString() &&
                             primitive.extras.Get("curve").Get<std::string>() == "bspline";
        if (lines_seen_ && bspline != out_.bspline_lines)
            fail(path_, where + (bspline ? "is a B-spline (extras curve) and an earlier line primitive is not"
                                         : "is not a B-spline (extras curve) and an earlier line primitive is"));
        lines_seen_ = true;
        lines_have_widths_ = with_widths;
        out_.bspline_lines = bspline;
        if (with_widths) {
            const accessor_values widths = read_vertex_attribute(
                width->second, where + "_WIDTH", {TINYGLTF_COMPONENT_TYPE_FLOAT}, {1}, vertex_count);
            const float scale = float(std::cbrt(std::fabs(determinant3(world))));
            out_.widths.resize(base, 0.0f);
            for (double w : widths.values) out_.widths.push_back(float(w) * scale);  // checked by prepare
        }
        if (out_.line_indices.size() + indices.size() > UINT32_MAX)
            fail(path_, where + "makes more than 2^32 - 1 line points in all");
        auto add_point = [&](uint32_t index) { out_.line_indices.push_back(uint32_t(base + index)); };
        if (mode == TINYGLTF_MODE_LINE_STRIP) {
            if (indices.empty()) return;
            for (uint32_t index : indices) add_point(index);
            out_.line_sizes.push_back(uint32_t(indices.size()));
            return;
        }
        if (indices.size() % 2 != 0)
            fail(path_, where + std::to_string(indices.size()) + " indices for LINES, not a multiple of 2");
        for (size_t k = 0; k < indices.size(); k += 2) {
            if (k > 0 && indices[k] == indices[k - 1]) {  // continues the strand
                add_point(indices[k + 1]);
                ++out_.line_sizes.back();
                continue;
            }
            add_point(indices[k]);
            add_point(indices[k + 1]);
            out_.line_sizes.push_back(2);
        }
    }

    static float clamp_unit(double value) {
        return std::isfinite(value) ? float(std::clamp(value, 0.0, 1.0)) : 0.5f;
    }

    accessor_values read_vertex_attribute(int index, const std::string& what,
                                          std::initializer_list<int> component_types,
                                          std::initializer_list<int> sizes, size_t vertex_count) {
        accessor_values values = read_accessor(index, what, component_types, sizes);
        if (values.count != vertex_count)
            fail(path_, what + " has " + std::to_string(values.count) + " values for " +
                            std::to_string(vertex_count) + " vertices");
        return values;
    }

    // Reads an accessor after checking that every byte it names lies inside
    // its buffer view and buffer.
    accessor_values read_accessor(int index, const std::string& what,
                                  std::initializer_list<int> component_types,
                                  std::initializer_list<int> sizes, bool normalise = true) {
        if (index < 0 || size_t(index) >= model_.accessors.size())
            fail(path_, what + " names accessor " + std::to_string(index) + ", which does not exist");
        const tinygltf::Accessor& accessor = model_.accessors[size_t(index)];
        const std::string where = what + " (accessor " + std::to_string(index) + ")";
        if (accessor.sparse.isSparse) fail(path_, where + " is sparse, which sprune does not read");
        if (std::find(component_types.begin(), component_types.end(), accessor.componentType) ==
            component_types.end())
            fail(path_, where + " has unsupported component type " +
                            std::to_string(accessor.componentType));
        const int components = tinygltf::GetNumComponentsInType(uint32_t(accessor.type));
        if (std::find(sizes.begin(), sizes.end(), components) == sizes.end())
            fail(path_, where + " has an unsupported type (" + std::to_string(components) +
                            " components)");
        const size_t component_bytes =
            size_t(tinygltf::GetComponentSizeInBytes(uint32_t(accessor.componentType)));
        const size_t element_bytes = component_bytes * size_t(components);

        accessor_values out;
        out.components = components;
        out.count = accessor.count;
        if (accessor.count == 0) return out;
        if (accessor.bufferView < 0 || size_t(accessor.bufferView) >= model_.bufferViews.size())
            fail(path_, where + " has no buffer view");
        const tinygltf::BufferView& view = model_.bufferViews[size_t(accessor.bufferView)];
        if (view.buffer < 0 || size_t(view.buffer) >= model_.buffers.size())
            fail(path_, where + ": its buffer view names buffer " + std::to_string(view.buffer) +
                            ", which does not exist");
        const std::vector<unsigned char>& buffer = model_.buffers[size_t(view.buffer)].data;
        if (view.byteOffset > buffer.size() || view.byteLength > buffer.size() - view.byteOffset)
            fail(path_, where + ": buffer view " + std::to_string(accessor.bufferView) +
                            " lies outside its buffer (" + std::to_string(buffer.size()) +
                            " bytes; missing or short buffer?)");
        const size_t stride = view.byteStride ? view.byteStride : element_bytes;
        if (stride < element_bytes)
            fail(path_, where + ": stride " + std::to_string(stride) + " is less than " +
                            std::to_string(element_bytes) + " bytes per value");
        if (stride % component_bytes != 0)
            fail(path_, where + ": stride " + std::to_string(stride) + " is not a multiple of " +
                            std::to_string(component_bytes));
        // The last value ends at offset + (count - 1) * stride + element_bytes;
        // compared by division so that no product can overflow.
        if (accessor.byteOffset > view.byteLength ||
            view.byteLength - accessor.byteOffset < element_bytes ||
            (view.byteLength - accessor.byteOffset - element_bytes) / stride < accessor.count - 1)
            fail(path_, where + ": " + std::to_string(accessor.count) +
                            " values do not fit in buffer view " +
                            std::to_string(accessor.bufferView) + " (" +
                            std::to_string(view.byteLength) + " bytes)");
        if (accessor.byteOffset % component_bytes != 0 || view.byteOffset % component_bytes != 0)
            fail(path_, where + " is not aligned to its component size");

        const unsigned char* first = buffer.data() + view.byteOffset + accessor.byteOffset;
        out.values.resize(accessor.count * size_t(components));
        for (size_t i = 0; i < accessor.count; ++i) {
            const unsigned char* element = first + i * stride;
            for (int c = 0; c < components; ++c) {
                const unsigned char* bytes = element + size_t(c) * component_bytes;
                double value = 0;
                switch (accessor.componentType) {
                    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
                        float v;
                        std::memcpy(&v, bytes, 4);
                        value = v;
                        break;
                    }
                    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
                        value = normalise ? bytes[0] / 255.0 : bytes[0];
                        break;
                    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
                        uint16_t v;
                        std::memcpy(&v, bytes, 2);
                        value = normalise ? v / 65535.0 : v;
                        break;
                    }
                    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
                        uint32_t v;
                        std::memcpy(&v, bytes, 4);
                        value = v;
                        break;
                    }
                }
                out.values[i * size_t(components) + size_t(c)] = value;
            }
        }
        return out;
    }

    const std::string& path_;
    const tinygltf::Model& model_;
    mesh out_;
    std::vector<bool> visited_;
    std::vector<bool> normal_given_;  // per vertex: whether its primitive has NORMAL
    bool any_color_ = false;
    bool lines_seen_ = false, lines_have_widths_ = false;
};

// tinygltf 2.7 reads a GLB's BIN chunk as the chunk's length of bytes after
// its 8-byte header but checks only that the length, without the header,
// fits the file: a BIN chunk that claims its header's 8 bytes too is read
// past the end. So the two chunks it reads are checked against the length
// the header gives (which must fit in the file) before it sees them.
void check_glb_chunks(const std::string& path, const std::string& bytes) {
    auto u32 = [&](size_t at) {
        uint32_t v;
        std::memcpy(&v, bytes.data() + at, 4);
        return v;
    };
    if (bytes.size() < 12) fail(path, "not a glTF file: a GLB header needs 12 bytes");
    const uint64_t length = u32(8);
    if (length > bytes.size())
        fail(path, "not a glTF file: its GLB header gives " + std::to_string(length) +
                       " bytes, the file has " + std::to_string(bytes.size()));
    uint64_t at = 12;
    const char* const names[] = {"JSON", "BIN"};
    for (int k = 0; k < 2 && !(k == 1 && at == length); ++k) {  // a GLB may have no BIN chunk
        const std::string what = std::string("not a glTF file: its GLB ") + names[k] + " chunk";
        if (at + 8 > length) fail(path, what + "'s header lies past its end");
        const uint64_t chunk = u32(size_t(at));
        if (at + 8 + chunk > length)
            fail(path, what + " (" + std::to_string(chunk) + " bytes) runs past its end (" +
                           std::to_string(length) + " bytes)");
        at += 8 + chunk;
    }
}

}  // namespace

mesh read_gltf(const std::string& path) {
    const std::string bytes = read_bytes(path);
    std::string folder = ".";
    if (size_t slash = path.rfind('/'); slash != std::string::npos)
        folder = slash == 0 ? "/" : path.substr(0, slash);

    tinygltf::TinyGLTF loader;
    loader.SetImageLoader(skip_image, nullptr);
    loader.SetFsCallbacks({&file_exists, &tinygltf::ExpandFilePath, &read_whole_file,
                           &tinygltf::WriteWholeFile, nullptr});
    tinygltf::Model model;
    std::string message, warning;
    bool ok = false;
    const bool binary = bytes.size() >= 4 && bytes.compare(0, 4, "glTF") == 0;
    if (binary) check_glb_chunks(path, bytes);
    try {
        if (binary)
            ok = loader.LoadBinaryFromMemory(&model, &message, &warning,
                                             reinterpret_cast<const unsigned char*>(bytes.data()),
                                             unsigned(bytes.size()), folder);
        else
            ok = loader.LoadASCIIFromString(&model, &message, &warning, bytes.data(),
                                            unsigned(bytes.size()), folder);
    } catch (const std::exception& e) {  // tinygltf's JSON library may throw
        fail(path, std::string("not a glTF file: ") + first_line(e.what()));
    }
    if (!ok) fail(path, message.empty() ? "cannot parse glTF" : first_line(message));
    return gltf_reader(path, model).read();
}

// ---------------------------------------------------------------------------
// Writer

namespace {

// The faces of one group, triangulated, with their own vertices.
struct group_geometry {
    std::vector<uint32_t> source_vertex;  // local vertex -> mesh vertex
    std::vector<uint32_t> indices;        // local, three per triangle
};

template <class T>
void append_values(std::vector<unsigned char>& data, const T* values, size_t count) {
    const size_t at = data.size();
    data.resize(at + count * sizeof(T));
    std::memcpy(data.data() + at, values, count * sizeof(T));
}

}  // namespace

void write_gltf(const std::string& path, const mesh& m, bool binary) {
    const size_t vertex_count = m.positions.size();
    const size_t face_count = m.face_sizes.size();
    check_vertex_arrays(path, m);
    check_face_groups(path, m);
    check_faces(path, m);
    check_lines(path, m);
    const bool grouped = !m.face_groups.empty();

    const size_t group_count = grouped ? m.group_names.size() : 1;
    std::vector<group_geometry> groups(group_count);
    std::vector<uint32_t> local(vertex_count);
    std::vector<uint32_t> local_group(vertex_count, UINT32_MAX);
    size_t corner = 0;
    for (size_t f = 0; f < face_count; ++f) {
        const uint32_t size = m.face_sizes[f];
        const uint32_t g = grouped ? m.face_groups[f] : 0;
        group_geometry& geometry = groups[g];
        uint32_t corners[3];
        for (uint32_t k = 0; k < size; ++k) {
            const uint32_t v = m.face_indices[corner + k];
            if (local_group[v] != g) {  // first use of v in this group
                local_group[v] = g;
                local[v] = uint32_t(geometry.source_vertex.size());
                geometry.source_vertex.push_back(v);
            }
            // A vertex shared by two groups is copied into each; switching
            // back re-adds it, which costs a duplicate, never a wrong index.
            const uint32_t l = local[v];
            if (k < 2) {
                corners[k] = l;
            } else {  // fan: (0, k-1, k)
                corners[2] = l;
                geometry.indices.insert(geometry.indices.end(), {corners[0], corners[1], corners[2]});
                corners[1] = l;
            }
        }
        corner += size;
    }

    tinygltf::Model model;
    model.asset.version = "2.0";
    model.asset.generator = "sprune";
    model.buffers.emplace_back();
    std::vector<unsigned char>& data = model.buffers[0].data;
    tinygltf::Scene scene;

    auto add_view = [&](size_t offset, size_t bytes, int target) {
        tinygltf::BufferView view;
        view.buffer = 0;
        view.byteOffset = offset;
        view.byteLength = bytes;
        view.target = target;
        model.bufferViews.push_back(view);
        return int(model.bufferViews.size() - 1);
    };
    auto add_accessor = [&](int view, int component_type, int type, size_t count) {
        tinygltf::Accessor accessor;
        accessor.bufferView = view;
        accessor.byteOffset = 0;
        accessor.componentType = component_type;
        accessor.type = type;
        accessor.count = count;
        model.accessors.push_back(accessor);
        return int(model.accessors.size() - 1);
    };
    auto add_vec3 = [&](const std::vector<vec3f>& source, const group_geometry& geometry) {
        const size_t offset = data.size();
        std::vector<float> packed;
        packed.reserve(geometry.source_vertex.size() * 3);
        for (uint32_t v : geometry.source_vertex)
            packed.insert(packed.end(), {source[v].x, source[v].y, source[v].z});
        append_values(data, packed.data(), packed.size());
        const int view = add_view(offset, packed.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER);
        return add_accessor(view, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3,
                            geometry.source_vertex.size());
    };
    // A primitive of the geometry's positions (with their bounds), normals
    // (where asked and the mesh has them), colours and indices.
    auto make_primitive = [&](int mode, const group_geometry& geometry, bool with_normals) {
        tinygltf::Primitive primitive;
        primitive.mode = mode;
        const int positions = add_vec3(m.positions, geometry);
        bounds3f box;
        for (uint32_t v : geometry.source_vertex) box.add(m.positions[v]);
        model.accessors[size_t(positions)].minValues = {box.lo.x, box.lo.y, box.lo.z};
        model.accessors[size_t(positions)].maxValues = {box.hi.x, box.hi.y, box.hi.z};
        primitive.attributes["POSITION"] = positions;
        if (with_normals && !m.normals.empty()) primitive.attributes["NORMAL"] = add_vec3(m.normals, geometry);
        if (!m.colors.empty()) primitive.attributes["COLOR_0"] = add_vec3(m.colors, geometry);
        const size_t offset = data.size();
        append_values(data, geometry.indices.data(), geometry.indices.size());
        primitive.indices = add_accessor(
            add_view(offset, geometry.indices.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER),
            TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, geometry.indices.size());
        return primitive;
    };
    // A mesh of the one primitive, and a node of it in the scene.
    auto add_mesh_node = [&](const tinygltf::Primitive& primitive, const std::string& name) {
        tinygltf::Mesh out_mesh;
        out_mesh.name = name;
        out_mesh.primitives.push_back(primitive);
        model.meshes.push_back(out_mesh);
        tinygltf::Node node;
        node.name = name;
        node.mesh = int(model.meshes.size() - 1);
        model.nodes.push_back(node);
        scene.nodes.push_back(int(model.nodes.size() - 1));
    };

    for (size_t g = 0; g < group_count; ++g) {
        const group_geometry& geometry = groups[g];
        if (geometry.indices.empty()) continue;
        add_mesh_node(make_primitive(TINYGLTF_MODE_TRIANGLES, geometry, true), grouped ? m.group_names[g] : "sprune");
    }
    if (!m.line_sizes.empty()) {
        // The lines' vertices, in their first use's order, and their chained segments.
        group_geometry geometry;
        std::fill(local_group.begin(), local_group.end(), UINT32_MAX);
        for (size_t l = 0, point = 0; l < m.line_sizes.size(); ++l)
            for (uint32_t k = 0, previous = 0; k < m.line_sizes[l]; ++k) {
                const uint32_t v = m.line_indices[point++];
                // A line starting where the one before ended gets a copy of
                // that vertex, or the reader would join the two.
                const bool joins = k == 0 && !geometry.indices.empty() && local_group[v] == 0 &&
                                   geometry.indices.back() == local[v];
                if (local_group[v] != 0 || joins) {
                    local_group[v] = 0;
                    local[v] = uint32_t(geometry.source_vertex.size());
                    geometry.source_vertex.push_back(v);
                }
                if (k > 0) geometry.indices.insert(geometry.indices.end(), {previous, local[v]});
                previous = local[v];
            }
        tinygltf::Primitive primitive = make_primitive(TINYGLTF_MODE_LINE, geometry, false);
        if (m.bspline_lines)  // glTF's lines are polylines: B-spline control points marked as such
            primitive.extras = tinygltf::Value(tinygltf::Value::Object{{"curve", tinygltf::Value(std::string("bspline"))}});
        if (!m.widths.empty()) {
            std::vector<float> widths;
            widths.reserve(geometry.source_vertex.size());
            for (uint32_t v : geometry.source_vertex) widths.push_back(m.widths[v]);
            const size_t offset = data.size();
            append_values(data, widths.data(), widths.size());
            primitive.attributes["_WIDTH"] =
                add_accessor(add_view(offset, widths.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
                             TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, widths.size());
        }
        add_mesh_node(primitive, "strands");
    }
    if (model.meshes.empty()) fail(path, "cannot write: the mesh has no faces and no lines");
    model.scenes.push_back(scene);
    model.defaultScene = 0;

    // GLB stores its lengths in 32 bits, which tinygltf does not check: a
    // buffer near 4 GiB would be written with wrapped lengths.
    if (binary && model.buffers.front().data.size() > (uint64_t(1) << 32) - (uint64_t(1) << 20))
        fail(path, "cannot write: the geometry is over 4 GiB, more than a .glb can hold");
    std::ostringstream stream;
    tinygltf::TinyGLTF writer;
    if (!writer.WriteGltfSceneToStream(&model, stream, /*prettyPrint=*/!binary, binary))
        fail(path, "cannot write: tinygltf could not serialise the model");
    write_text_file(path, std::move(stream).str());
}

}  // namespace sprune
