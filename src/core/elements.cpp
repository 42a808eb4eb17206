// Elements: connected components of a mesh, their statistics, reordering.
//
// find_elements welds (optionally), joins vertices through faces with a
// union-find, and lays the components out one after another so that every
// element owns a contiguous range of vertices and faces. Colours come from
// the vertices if the mesh has vertex colours, else from the faces: a vertex
// shared by faces of different colours is duplicated once per distinct
// colour, so each face keeps its own colour exactly; else mid grey.
#include "sprune/elements.h"
#include "sprune/strands.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

namespace sprune {

const char* to_string(scale_mode mode) { return name_of(scale_mode_names, mode); }
scale_mode parse_scale_mode(const std::string& text) { return parse_name(scale_mode_names, text, "scale mode"); }
const char* to_string(element_kind kind) { return name_of(element_kind_names, kind); }
element_kind parse_element_kind(const std::string& text) { return parse_name(element_kind_names, text, "element kind"); }

bounds3f element_set::bounds() const {
    bounds3f box;
    for (const vertex& v : vertices) box.add(v.position);
    return box;
}

namespace {

constexpr uint32_t none = std::numeric_limits<uint32_t>::max();

// Union-find over vertex indices; the smaller index becomes the root, so
// the result does not depend on the order of the unions.
struct disjoint_sets {
    std::vector<uint32_t> parent;
    explicit disjoint_sets(size_t count) : parent(count) {
        std::iota(parent.begin(), parent.end(), 0u);
    }
    uint32_t find(uint32_t i) {
        while (parent[i] != i) {
            parent[i] = parent[parent[i]];  // path halving
            i = parent[i];
        }
        return i;
    }
    void unite(uint32_t a, uint32_t b) {
        a = find(a);
        b = find(b);
        if (a < b)
            parent[b] = a;
        else if (b < a)
            parent[a] = b;
    }
};

// A hash grid, open addressing with linear probing. A cell's slot is a hash
// of its (x, y) column plus z, so cells above one another, which a lookup
// visits in a row, are neighbouring slots. Each occupied slot heads a chain
// (through next) of the representatives in that cell; two cells whose 64-bit
// keys collide share a chain, which costs a few distance checks, no errors.
class cell_grid {
public:
    explicit cell_grid(size_t expected) {
        size_t size = 1024;
        while (size < expected * 2) size *= 2;
        resize(size);
    }

    static uint64_t key(int64_t x, int64_t y, int64_t z) {
        // The column (x, y) through MurmurHash3's 64-bit finaliser, which
        // spreads every input bit over the low bits that pick the slot.
        uint64_t h = static_cast<uint64_t>(x) * 0x9E3779B97F4A7C15ull ^
                     static_cast<uint64_t>(y) * 0xC2B2AE3D27D4EB4Full;
        h ^= h >> 33;
        h *= 0xFF51AFD7ED558CCDull;
        h ^= h >> 33;
        h *= 0xC4CEB9FE1A85EC53ull;
        h ^= h >> 33;
        return h + static_cast<uint64_t>(z);  // z last: neighbours in z are neighbouring slots
    }

    // Head of the chain for key, or none.
    uint32_t find(uint64_t k) const {
        for (size_t index = k & mask_;; index = (index + 1) & mask_) {
            const slot& entry = slots_[index];
            if (entry.head == none) return none;
            if (entry.key == k) return entry.head;
        }
    }

    // Puts item at the head of key's chain; returns the previous head.
    uint32_t push(uint64_t k, uint32_t item) {
        if ((used_ + 1) * 10 > slots_.size() * 7) grow();
        for (size_t index = k & mask_;; index = (index + 1) & mask_) {
            slot& entry = slots_[index];
            if (entry.head == none) {
                entry = {k, item};
                ++used_;
                return none;
            }
            if (entry.key == k) {
                const uint32_t previous = entry.head;
                entry.head = item;
                return previous;
            }
        }
    }

private:
    // Key and head side by side: a probe is one cache miss, not two.
    struct slot {
        uint64_t key = 0;
        uint32_t head = none;
    };

    void resize(size_t size) {
        slots_.assign(size, slot{});
        mask_ = size - 1;
    }
    void grow() {
        std::vector<slot> old = std::move(slots_);
        resize(old.size() * 2);
        for (const slot& entry : old) {
            if (entry.head == none) continue;
            size_t index = entry.key & mask_;
            while (slots_[index].head != none) index = (index + 1) & mask_;
            slots_[index] = entry;
        }
    }

    std::vector<slot> slots_;
    size_t mask_ = 0;
    size_t used_ = 0;
};

// Maps every vertex to a representative: the nearest earlier representative
// within weld distance (ties to the lower index), else itself. Only
// representatives enter the grid, so a chain of vertices each within weld of
// the next does not collapse into one.
//
// Cells are 2 * weld wide: everything within weld of a point then lies in
// its own cell or the neighbour on the nearer side, per axis, so a lookup
// visits 8 cells instead of the 27 that weld-sized cells need. The probes
// are cache misses on big meshes, so this is most of the cost.
std::vector<uint32_t> weld_vertices(const std::vector<vec3f>& positions, double weld) {
    const size_t count = positions.size();
    std::vector<uint32_t> representative(count);
    const double inverse = 1.0 / (2.0 * weld);
    const double weld_squared = weld * weld;
    const double limit = 4.0e18;  // cell coordinates must fit int64 with room for +-1
    cell_grid grid(std::min<size_t>(count, size_t(1) << 20));
    std::vector<uint32_t> next(count, none);  // chains of representatives
    for (size_t i = 0; i < count; ++i) {
        const vec3f p = positions[i];
        const double grid_position[3] = {p.x * inverse, p.y * inverse, p.z * inverse};
        int64_t cell[3], side[3];
        for (int axis = 0; axis < 3; ++axis) {
            const double floor = std::floor(grid_position[axis]);
            if (!(std::fabs(floor) <= limit))
                throw error("weld distance " + std::to_string(weld) +
                            " is too small for the mesh's coordinates");
            cell[axis] = static_cast<int64_t>(floor);
            side[axis] = grid_position[axis] - floor < 0.5 ? -1 : 1;
        }
        uint32_t best = none;
        double best_distance = weld_squared;
        for (int64_t dx : {int64_t(0), side[0]})
            for (int64_t dy : {int64_t(0), side[1]})
                for (int64_t dz : {std::min(int64_t(0), side[2]), std::max(int64_t(0), side[2])}) {
                    const uint64_t key = cell_grid::key(cell[0] + dx, cell[1] + dy, cell[2] + dz);
                    for (uint32_t r = grid.find(key); r != none; r = next[r]) {
                        const vec3f q = positions[r];
                        const double ex = double(p.x) - q.x, ey = double(p.y) - q.y,
                                     ez = double(p.z) - q.z;
                        const double distance = ex * ex + ey * ey + ez * ez;
                        if (distance < best_distance ||
                            (distance == best_distance && (best == none || r < best))) {
                            best = r;
                            best_distance = distance;
                        }
                    }
                }
        if (best != none) {
            representative[i] = best;
            continue;
        }
        representative[i] = static_cast<uint32_t>(i);
        next[i] = grid.push(cell_grid::key(cell[0], cell[1], cell[2]), static_cast<uint32_t>(i));
    }
    return representative;
}

void validate_mesh(const mesh& input) {
    const size_t vertex_count = input.positions.size();
    if (input.face_count() == 0) throw error("no elements found: the mesh has no faces");
    if (vertex_count > none) throw error("mesh has too many vertices for 32-bit indices");
    if (!input.colors.empty() && input.colors.size() != vertex_count)
        throw error("mesh has " + std::to_string(input.colors.size()) + " colours for " +
                    std::to_string(vertex_count) + " vertices");
    if (!input.normals.empty() && input.normals.size() != vertex_count)
        throw error("mesh has " + std::to_string(input.normals.size()) + " normals for " +
                    std::to_string(vertex_count) + " vertices");
    if (!input.face_colors.empty() && input.face_colors.size() != input.face_count())
        throw error("mesh has " + std::to_string(input.face_colors.size()) + " face colours for " +
                    std::to_string(input.face_count()) + " faces");
    size_t corners = 0;
    for (size_t f = 0; f < input.face_count(); ++f) {
        if (input.face_sizes[f] < 3)
            throw error("mesh face " + std::to_string(f) + " has " +
                        std::to_string(input.face_sizes[f]) + " vertices (at least 3 needed)");
        corners += input.face_sizes[f];
    }
    if (corners != input.face_indices.size())
        throw error("mesh face sizes add up to " + std::to_string(corners) +
                    " indices, but it has " + std::to_string(input.face_indices.size()));
    for (size_t k = 0; k < corners; ++k)
        if (input.face_indices[k] >= vertex_count)
            throw error("mesh face index " + std::to_string(input.face_indices[k]) +
                        " is out of range (" + std::to_string(vertex_count) + " vertices)");
    for (size_t i = 0; i < vertex_count; ++i)
        if (!is_finite(input.positions[i]))
            throw error("mesh vertex " + std::to_string(i) + " has a non-finite coordinate");
}

bool same_color(vec3f a, vec3f b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

double triangle_area(vec3f a, vec3f b, vec3f c) {
    const double ux = double(b.x) - a.x, uy = double(b.y) - a.y, uz = double(b.z) - a.z;
    const double vx = double(c.x) - a.x, vy = double(c.y) - a.y, vz = double(c.z) - a.z;
    const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    return 0.5 * std::sqrt(nx * nx + ny * ny + nz * nz);
}

double face_area(const element_set& set, const face& f) {
    const vec3f p0 = set.vertices[f.v[0]].position, p1 = set.vertices[f.v[1]].position,
                p2 = set.vertices[f.v[2]].position;
    double area = triangle_area(p0, p1, p2);
    if (!f.is_triangle()) area += triangle_area(p0, p2, set.vertices[f.v[3]].position);
    return area;
}

void check_record(const element_set& set, const element_record& element) {
    if (uint64_t(element.first_vertex) + element.vertex_count > set.vertices.size() ||
        uint64_t(element.first_face) + element.face_count > set.faces.size())
        throw error("element refers to vertices or faces beyond the object's arrays");
    if (element.strand() && element.face_count != 0) throw error("a strand element has faces");
    if (element.kind > element_kind::bspline) throw error("element has an unknown kind");
    for (uint32_t i = 0; i < element.face_count; ++i)
        for (uint32_t index : set.faces[element.first_face + i].v)
            if (index >= set.vertices.size())
                throw error("element face index " + std::to_string(index) + " is out of range");
}

// Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations:
// deterministic, and accurate for the tiny matrices we have. Returns the
// eigenvalues in descending order and the eigenvector of the largest.
struct principal {
    double values[3];
    double axis[3];
};

principal symmetric_eigen(double a[3][3]) {
    double v[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    for (int sweep = 0; sweep < 50; ++sweep) {
        const double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        const double diagonal = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if (off <= 1e-30 * diagonal || off == 0) break;
        for (int p = 0; p < 2; ++p)
            for (int q = p + 1; q < 3; ++q) {
                if (a[p][q] == 0) continue;
                const double theta = (a[q][q] - a[p][p]) / (2 * a[p][q]);
                const double t =
                    (theta >= 0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1));
                const double c = 1 / std::sqrt(t * t + 1), s = t * c;
                for (int k = 0; k < 3; ++k) {  // a = a * J
                    const double akp = a[k][p], akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for (int k = 0; k < 3; ++k) {  // a = J^T * a
                    const double apk = a[p][k], aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for (int k = 0; k < 3; ++k) {
                    const double vkp = v[k][p], vkq = v[k][q];
                    v[k][p] = c * vkp - s * vkq;
                    v[k][q] = s * vkp + c * vkq;
                }
            }
    }
    int order[3] = {0, 1, 2};
    std::sort(order, order + 3, [&](int i, int j) { return a[i][i] > a[j][j]; });
    principal result{};
    for (int i = 0; i < 3; ++i) result.values[i] = a[order[i]][order[i]];
    for (int k = 0; k < 3; ++k) result.axis[k] = v[k][order[0]];
    return result;
}

// The mean of an element's vertex positions (vertex_count > 0), in doubles.
void vertex_mean(const element_set& set, const element_record& element, double mean[3]) {
    mean[0] = mean[1] = mean[2] = 0;
    for (uint32_t i = 0; i < element.vertex_count; ++i) {
        const vec3f p = set.vertices[element.first_vertex + i].position;
        mean[0] += p.x;
        mean[1] += p.y;
        mean[2] += p.z;
    }
    for (int k = 0; k < 3; ++k) mean[k] /= element.vertex_count;
}

// The length direction of an element: the principal direction of its
// vertices. Zero if the vertices do not spread at all, or (when only
// elongated elements get an axis) if the element is not elongated.
vec3f element_axis(const element_set& set, const element_record& element, bool require_elongated) {
    if (element.vertex_count < 2) return {};
    double mean[3];
    vertex_mean(set, element, mean);
    double covariance[3][3] = {};
    for (uint32_t i = 0; i < element.vertex_count; ++i) {
        const vec3f p = set.vertices[element.first_vertex + i].position;
        const double d[3] = {p.x - mean[0], p.y - mean[1], p.z - mean[2]};
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) covariance[r][c] += d[r] * d[c];
    }
    for (auto& row : covariance)
        for (double& value : row) value /= element.vertex_count;
    const principal eigen = symmetric_eigen(covariance);
    if (!(eigen.values[0] > 0)) return {};
    // Elongated: the largest variance more than twice the second.
    if (require_elongated && !(eigen.values[0] > 2.0 * eigen.values[1])) return {};
    double axis[3] = {eigen.axis[0], eigen.axis[1], eigen.axis[2]};
    // A sign convention, so that the same shape always gets the same axis:
    // the largest component is positive.
    int largest = 0;
    for (int k = 1; k < 3; ++k)
        if (std::fabs(axis[k]) > std::fabs(axis[largest])) largest = k;
    const double sign = axis[largest] < 0 ? -1.0 : 1.0;
    const double norm = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    return {static_cast<float>(sign * axis[0] / norm), static_cast<float>(sign * axis[1] / norm),
            static_cast<float>(sign * axis[2] / norm)};
}

}  // namespace

element_set find_elements(const mesh& input, const find_params& params) {
    validate_mesh(input);
    if (params.type.size() > 31)
        throw error("element type name '" + params.type + "' is longer than 31 bytes");
    if (!(params.weld >= 0) || !std::isfinite(params.weld))
        throw error("weld distance must be finite and non-negative");

    const size_t vertex_count = input.positions.size();
    const size_t face_count = input.face_count();

    std::vector<uint32_t> representative;
    if (params.weld > 0) {
        representative = weld_vertices(input.positions, params.weld);
    } else {
        representative.resize(vertex_count);
        std::iota(representative.begin(), representative.end(), 0u);
    }

    // Face offsets into face_indices.
    std::vector<size_t> face_start(face_count + 1);
    for (size_t f = 0; f < face_count; ++f) face_start[f + 1] = face_start[f] + input.face_sizes[f];

    disjoint_sets components(vertex_count);
    for (size_t f = 0; f < face_count; ++f) {
        const uint32_t first = representative[input.face_indices[face_start[f]]];
        for (size_t k = face_start[f] + 1; k < face_start[f + 1]; ++k)
            components.unite(first, representative[input.face_indices[k]]);
    }

    // Components numbered in the order of their first face; faces sorted by
    // component, stably.
    std::vector<uint32_t> component_of_root(vertex_count, none);
    std::vector<uint32_t> face_component(face_count);
    std::vector<uint32_t> component_faces;
    for (size_t f = 0; f < face_count; ++f) {
        const uint32_t root = components.find(representative[input.face_indices[face_start[f]]]);
        if (component_of_root[root] == none) {
            component_of_root[root] = static_cast<uint32_t>(component_faces.size());
            component_faces.push_back(0);
        }
        face_component[f] = component_of_root[root];
        ++component_faces[face_component[f]];
    }
    const size_t component_count = component_faces.size();
    std::vector<size_t> component_start(component_count + 1, 0);
    for (size_t c = 0; c < component_count; ++c)
        component_start[c + 1] = component_start[c] + component_faces[c];
    std::vector<uint32_t> sorted_faces(face_count);
    {
        std::vector<size_t> fill(component_start.begin(), component_start.end() - 1);
        for (size_t f = 0; f < face_count; ++f)
            sorted_faces[fill[face_component[f]]++] = static_cast<uint32_t>(f);
    }

    element_set set;
    element_type type;
    type.name = params.type;
    type.mode = params.mode;
    set.types.push_back(type);
    set.elements.reserve(component_count);
    set.vertices.reserve(vertex_count);
    set.faces.reserve(face_count);
    const bool with_normals = !input.normals.empty();
    if (with_normals) set.normals.reserve(vertex_count);

    const bool vertex_colors = !input.colors.empty();
    const bool face_colors = !vertex_colors && !input.face_colors.empty();
    const vec3f grey{0.5f, 0.5f, 0.5f};

    // Output vertex of each (representative) input vertex; with face colours,
    // further copies of the same vertex in other colours are chained.
    std::vector<uint32_t> output_of(vertex_count, none);
    std::vector<uint32_t> next_copy;
    auto output_vertex = [&](uint32_t source, vec3f color) -> uint32_t {
        uint32_t out = output_of[source];
        if (face_colors) {
            uint32_t last = none;
            for (uint32_t copy = out; copy != none; copy = next_copy[copy]) {
                if (same_color(set.vertices[copy].color, color)) return copy;
                last = copy;
            }
            if (set.vertices.size() >= none)
                throw error("mesh has too many vertices for 32-bit indices");
            const uint32_t created = static_cast<uint32_t>(set.vertices.size());
            if (last == none)
                output_of[source] = created;
            else
                next_copy[last] = created;
            next_copy.push_back(none);
        } else if (out != none) {
            return out;
        } else {
            output_of[source] = static_cast<uint32_t>(set.vertices.size());
        }
        set.vertices.push_back({input.positions[source], color});
        if (with_normals) set.normals.push_back(input.normals[source]);
        return static_cast<uint32_t>(set.vertices.size() - 1);
    };

    std::vector<uint32_t> corners;
    for (size_t c = 0; c < component_count; ++c) {
        element_record record{};
        record.first_vertex = static_cast<uint32_t>(set.vertices.size());
        record.first_face = static_cast<uint32_t>(set.faces.size());
        record.type = 0;
        for (size_t s = component_start[c]; s < component_start[c + 1]; ++s) {
            const uint32_t f = sorted_faces[s];
            corners.clear();
            for (size_t k = face_start[f]; k < face_start[f + 1]; ++k) {
                const uint32_t source = representative[input.face_indices[k]];
                const vec3f color = vertex_colors ? input.colors[source]
                                    : face_colors ? input.face_colors[f]
                                                  : grey;
                corners.push_back(output_vertex(source, color));
            }
            // Fan split: (0,1,2,3), (0,3,4,5), ..., ending in a triangle for
            // an odd count. Triangles repeat their third index.
            const size_t n = corners.size();
            for (size_t i = 1; i + 1 < n; i += 2) {
                if (i + 2 < n)
                    set.faces.push_back({{corners[0], corners[i], corners[i + 1], corners[i + 2]}});
                else
                    set.faces.push_back({{corners[0], corners[i], corners[i + 1], corners[i + 1]}});
            }
        }
        if (set.faces.size() > none) throw error("mesh has too many faces for 32-bit indices");
        record.vertex_count = static_cast<uint32_t>(set.vertices.size()) - record.first_vertex;
        record.face_count = static_cast<uint32_t>(set.faces.size()) - record.first_face;
        set.elements.push_back(record);
    }

    update_element_stats(set);
    return set;
}

void update_element_stats(element_set& set) {
    for (const element_record& element : set.elements) {
        check_record(set, element);
        if (element.type >= set.types.size())
            throw error("element has type " + std::to_string(element.type) +
                        ", but there are only " + std::to_string(set.types.size()) + " types");
    }
    if (!set.normals.empty() && set.normals.size() != set.vertices.size())
        throw error("object has " + std::to_string(set.normals.size()) + " normals for " +
                    std::to_string(set.vertices.size()) + " vertices");
    if (!set.widths.empty() && set.widths.size() != set.vertices.size())
        throw error("object has " + std::to_string(set.widths.size()) + " widths for " +
                    std::to_string(set.vertices.size()) + " vertices");

    struct type_sums {
        double area = 0;
        double weighted[3] = {0, 0, 0};  // area-weighted colour
        double plain[3] = {0, 0, 0};     // unweighted, for types of zero area
        uint64_t count = 0;
    };
    std::vector<type_sums> sums(set.types.size());

    for (element_record& element : set.elements) {
        if (element.strand()) {
            if (set.widths.empty()) throw error("object has strands but no widths");
            const strand_measure m = measure_strand(element.kind, &set.vertices[element.first_vertex],
                                                    &set.widths[element.first_vertex], element.vertex_count);
            element.pivot = m.pivot;
            element.axis = {};
            element.area = static_cast<float>(m.area);
            type_sums& sum = sums[element.type];
            sum.area += m.area;
            sum.count += 1;
            for (int k = 0; k < 3; ++k) {
                const double c = k == 0 ? m.color.x : k == 1 ? m.color.y : m.color.z;
                sum.weighted[k] += m.area * c;
                sum.plain[k] += c;
            }
            continue;
        }
        double area = 0;
        double centroid[3] = {0, 0, 0};
        for (uint32_t i = 0; i < element.face_count; ++i) {
            const face& f = set.faces[element.first_face + i];
            const int triangles = f.is_triangle() ? 1 : 2;
            for (int t = 0; t < triangles; ++t) {
                // Quads split along v0-v2: (v0, v1, v2) and (v0, v2, v3).
                const vec3f a = set.vertices[f.v[0]].position;
                const vec3f b = set.vertices[f.v[t == 0 ? 1 : 2]].position;
                const vec3f c = set.vertices[f.v[t == 0 ? 2 : 3]].position;
                const double weight = triangle_area(a, b, c);
                area += weight;
                centroid[0] += weight * (double(a.x) + b.x + c.x) / 3;
                centroid[1] += weight * (double(a.y) + b.y + c.y) / 3;
                centroid[2] += weight * (double(a.z) + b.z + c.z) / 3;
            }
        }
        if (area > 0) {
            element.pivot = {static_cast<float>(centroid[0] / area),
                             static_cast<float>(centroid[1] / area),
                             static_cast<float>(centroid[2] / area)};
        } else if (element.vertex_count > 0) {
            double mean[3];
            vertex_mean(set, element, mean);
            element.pivot = {static_cast<float>(mean[0]), static_cast<float>(mean[1]),
                             static_cast<float>(mean[2])};
        } else {
            element.pivot = {};
        }
        element.area = static_cast<float>(area);
        switch (set.types[element.type].mode) {
            case scale_mode::uniform:
                element.axis = {};
                break;
            case scale_mode::width:
                element.axis = element_axis(set, element, false);
                break;
            case scale_mode::automatic:
                element.axis = element_axis(set, element, true);
                break;
        }

        const vec3f color = element_color(set, element);
        type_sums& sum = sums[element.type];
        sum.area += area;
        sum.count += 1;
        sum.weighted[0] += area * color.x;
        sum.weighted[1] += area * color.y;
        sum.weighted[2] += area * color.z;
        sum.plain[0] += color.x;
        sum.plain[1] += color.y;
        sum.plain[2] += color.z;
    }

    for (size_t t = 0; t < set.types.size(); ++t) {
        element_type& type = set.types[t];
        const type_sums& sum = sums[t];
        type.count = sum.count;
        type.total_area = sum.area;
        type.mean_area = sum.count > 0 ? sum.area / double(sum.count) : 0.0;
        if (sum.area > 0)
            type.mean_color = {static_cast<float>(sum.weighted[0] / sum.area),
                               static_cast<float>(sum.weighted[1] / sum.area),
                               static_cast<float>(sum.weighted[2] / sum.area)};
        else if (sum.count > 0)
            type.mean_color = {static_cast<float>(sum.plain[0] / double(sum.count)),
                               static_cast<float>(sum.plain[1] / double(sum.count)),
                               static_cast<float>(sum.plain[2] / double(sum.count))};
        else
            type.mean_color = {};  // no elements: no colour
    }
}

element_set reorder(const element_set& set, std::span<const uint32_t> order) {
    const size_t count = set.elements.size();
    if (order.size() != count)
        throw error("reorder: order has " + std::to_string(order.size()) + " entries for " +
                    std::to_string(count) + " elements");
    std::vector<bool> seen(count, false);
    for (uint32_t index : order) {
        if (index >= count || seen[index])
            throw error("reorder: order is not a permutation of the elements");
        seen[index] = true;
    }
    const bool with_normals = !set.normals.empty();
    if (with_normals && set.normals.size() != set.vertices.size())
        throw error("reorder: object has " + std::to_string(set.normals.size()) + " normals for " +
                    std::to_string(set.vertices.size()) + " vertices");

    element_set result;
    result.types = set.types;
    result.elements.reserve(count);
    result.vertices.reserve(set.vertices.size());
    result.faces.reserve(set.faces.size());
    if (with_normals) result.normals.reserve(set.normals.size());
    const bool with_widths = !set.widths.empty();
    if (with_widths && set.widths.size() != set.vertices.size())
        throw error("reorder: object has " + std::to_string(set.widths.size()) + " widths for " +
                    std::to_string(set.vertices.size()) + " vertices");
    if (with_widths) result.widths.reserve(set.widths.size());
    for (uint32_t index : order) {
        const element_record& old = set.elements[index];
        check_record(set, old);
        element_record moved = old;
        moved.first_vertex = static_cast<uint32_t>(result.vertices.size());
        moved.first_face = static_cast<uint32_t>(result.faces.size());
        result.vertices.insert(result.vertices.end(), set.vertices.begin() + old.first_vertex,
                               set.vertices.begin() + old.first_vertex + old.vertex_count);
        if (with_normals)
            result.normals.insert(result.normals.end(), set.normals.begin() + old.first_vertex,
                                  set.normals.begin() + old.first_vertex + old.vertex_count);
        if (with_widths)
            result.widths.insert(result.widths.end(), set.widths.begin() + old.first_vertex,
                                 set.widths.begin() + old.first_vertex + old.vertex_count);
        for (uint32_t i = 0; i < old.face_count; ++i) {
            face f = set.faces[old.first_face + i];
            for (uint32_t& v : f.v) {
                if (v < old.first_vertex || v >= old.first_vertex + old.vertex_count)
                    throw error("reorder: a face of an element uses a vertex outside its range");
                v = v - old.first_vertex + moved.first_vertex;
            }
            result.faces.push_back(f);
        }
        result.elements.push_back(moved);
    }
    return result;
}

vec3f element_color(const element_set& set, const element_record& element) {
    check_record(set, element);
    if (element.strand() && set.widths.size() == set.vertices.size())
        return measure_strand(element.kind, &set.vertices[element.first_vertex], &set.widths[element.first_vertex],
                              element.vertex_count)
            .color;
    double weighted[3] = {0, 0, 0}, plain[3] = {0, 0, 0};
    double total_area = 0;
    for (uint32_t i = 0; i < element.face_count; ++i) {
        const face& f = set.faces[element.first_face + i];
        const int corners = f.is_triangle() ? 3 : 4;
        double mean[3] = {0, 0, 0};
        for (int k = 0; k < corners; ++k) {
            const vec3f c = set.vertices[f.v[k]].color;
            mean[0] += c.x;
            mean[1] += c.y;
            mean[2] += c.z;
        }
        const double area = face_area(set, f);
        for (int k = 0; k < 3; ++k) {
            mean[k] /= corners;
            weighted[k] += area * mean[k];
            plain[k] += mean[k];
        }
        total_area += area;
    }
    if (total_area > 0)
        return {static_cast<float>(weighted[0] / total_area),
                static_cast<float>(weighted[1] / total_area),
                static_cast<float>(weighted[2] / total_area)};
    if (element.face_count > 0)
        return {static_cast<float>(plain[0] / element.face_count),
                static_cast<float>(plain[1] / element.face_count),
                static_cast<float>(plain[2] / element.face_count)};
    return {0.5f, 0.5f, 0.5f};  // no faces: mid grey, as for an uncoloured mesh
}

}  // namespace sprune
