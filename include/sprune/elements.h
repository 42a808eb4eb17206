// sprune: elements, the unit that stochastic pruning keeps or drops.
//
// An element is a small connected polygon mesh (a leaf, a blade of grass)
// with per-vertex colours, optional normals and a type, or a strand (a hair,
// a blade of grass as a curve): a polyline or cubic B-spline through its
// vertices, which are its control points, with a width at each. Polygon
// elements are found automatically as connected components of shared
// vertices; a strand is one element of its own. An object is a
// set of elements stored structure-of-arrays, in the same layout as the
// .sprune file, so that a prefix of the file is a prefix of every array.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "sprune/common.h"
#include "sprune/mesh.h"

namespace sprune {

// How an element's area is scaled by s (paper section 2.2).
enum class scale_mode : uint16_t {
    uniform = 0,  // both in-plane dimensions by sqrt(s)
    width = 1,    // across the element's axis only, by s (the paper's leaves)
    automatic = 2 // width for elongated elements (axis from the shape), else uniform
};
inline constexpr enum_name<scale_mode> scale_mode_names[] = {
    {scale_mode::automatic, "auto"}, {scale_mode::width, "width"}, {scale_mode::uniform, "uniform"}};
const char* to_string(scale_mode mode);
scale_mode parse_scale_mode(const std::string& text);  // a name above; throws error

// What an element is: a polygon mesh, or a strand of one of two bases.
enum class element_kind : uint16_t {
    polygon = 0,  // faces over its vertices
    linear = 1,   // strand: a polyline through its control points (at least 2)
    bspline = 2   // strand: a uniform cubic B-spline of its control points (at least 4)
};
inline constexpr enum_name<element_kind> element_kind_names[] = {
    {element_kind::polygon, "polygon"}, {element_kind::linear, "linear"}, {element_kind::bspline, "bspline"}};
const char* to_string(element_kind kind);
element_kind parse_element_kind(const std::string& text);  // a name above; throws error
inline bool is_strand(element_kind kind) { return kind != element_kind::polygon; }
// The control points a strand may have: [strand_min_points(kind), strand_max_points].
inline constexpr uint32_t strand_max_points = 64;
inline uint32_t strand_min_points(element_kind kind) { return kind == element_kind::bspline ? 4 : 2; }

// A vertex as stored in memory and in the file: 24 bytes.
struct vertex {
    vec3f position;
    vec3f color;  // linear RGB
};
static_assert(sizeof(vertex) == 24);

// A face: a quad, or a triangle stored as a quad whose last index repeats
// the third (Embree's convention for mixed quad/triangle meshes).
// Indices are global into the object's vertex array.
struct face {
    uint32_t v[4];
    bool is_triangle() const { return v[3] == v[2]; }
};
static_assert(sizeof(face) == 16);

// One element's record: 48 bytes. Its vertices are
// [first_vertex, first_vertex + vertex_count) and its faces
// [first_face, first_face + face_count); both ranges follow the previous
// element's, so any prefix of elements owns a prefix of vertices and faces.
// A strand has no faces (face_count 0, first_face the next face's index);
// its vertices are its control points, in order from root to tip, and its
// area is its length times its mean width; its axis is zero (its width
// scales, not its shape).
struct element_record {
    vec3f pivot;            // area-weighted centroid: the point scaling keeps fixed
    vec3f axis;             // unit axis for width scaling; (0,0,0) means uniform scaling
    float area;             // surface area, same units as positions squared
    uint32_t first_vertex;
    uint32_t first_face;
    uint32_t vertex_count;
    uint32_t face_count;
    uint16_t type;          // index into the object's types
    element_kind kind;      // polygon, or a strand's basis
    bool strand() const { return is_strand(kind); }
};
static_assert(sizeof(element_record) == 48);

// Per-type statistics used by contrast and area correction.
struct element_type {
    std::string name;            // at most 31 bytes
    scale_mode mode = scale_mode::automatic;
    vec3f mean_color;            // area-weighted mean of element colours (linear): c-bar
    double mean_area = 0;        // mean element area
    double total_area = 0;       // sum of element areas
    uint64_t count = 0;          // number of elements of this type
};

// An object: elements and their geometry, structure of arrays.
struct element_set {
    std::vector<element_type> types;
    std::vector<element_record> elements;
    std::vector<face> faces;
    std::vector<vertex> vertices;
    std::vector<vec3f> normals;  // empty, or one per vertex
    std::vector<float> widths;   // empty (no strands), or one per vertex: a strand's
                                 // width at each control point, > 0; 0 for polygon vertices

    bounds3f bounds() const;     // of all vertices
    bool has_strands() const { return !widths.empty(); }
};


struct find_params {
    std::string type = "leaf";                   // type name given to every element
    scale_mode mode = scale_mode::automatic;
    double weld = 0;  // vertices closer than this are merged before finding components (0: exact sharing only)
};

// Finds the connected components of a mesh's faces (faces sharing a vertex,
// after welding) and returns them as elements, in the order of their first
// face. Computes pivot, axis, area and the type's statistics. Faces of zero
// area are kept; polygons of more than 4 vertices are fan-split into quads
// and triangles. Throws error for a mesh with no faces.
element_set find_elements(const mesh& input, const find_params& params);

// Element area, pivot and axis, and type statistics, recomputed from geometry.
void update_element_stats(element_set& set);

// Returns a copy of set with its elements in the given order (order[i] is
// the index of the element placed i-th); vertices and faces are moved with
// their elements and re-indexed.
element_set reorder(const element_set& set, std::span<const uint32_t> order);

// Mean colour of one element (area-weighted over its faces), linear.
vec3f element_color(const element_set& set, const element_record& element);

}  // namespace sprune
