// sprune: the two ends of the pipeline, built from the stages.
//
//   prepare: mesh -> elements -> reverse pruning order -> .sprune file
//   prune:   .sprune prefix -> scaled, recoloured elements (-> mesh)
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "sprune/elements.h"
#include "sprune/file.h"
#include "sprune/mesh.h"
#include "sprune/order.h"
#include "sprune/prune.h"

namespace sprune {

struct prepare_params {
    order_method order = order_method::stratified;
    uint64_t seed = 1;
    std::string type = "leaf";
    scale_mode mode = scale_mode::automatic;
    double weld = 0;
    // A mesh's lines become strands (strands.h) of this type and basis (none
    // given: the mesh's, mesh::bspline_lines, else polylines); the width of
    // every point where the mesh has no widths (0: none given, and such a
    // mesh is refused).
    std::string strand_type = "strand";
    std::optional<element_kind> curve = std::nullopt;
    float width = 0;
};

struct prepare_stats {
    uint64_t faces_read = 0;
    uint64_t lines_read = 0;
    uint64_t elements = 0;
    uint64_t zero_area_skipped = 0;  // elements of zero area, dropped (they draw nothing)
    double import_seconds = 0, elements_seconds = 0, order_seconds = 0, write_seconds = 0;
};

// Finds the elements of a mesh and puts them in reverse pruning order: its
// faces' connected components, or its lines as strands (a mesh with both is
// refused). Elements of zero area are dropped (counted in stats); a mesh
// whose every element has zero area is an error.
element_set prepare_elements(const mesh& input, const prepare_params& params,
                             prepare_stats* stats = nullptr);
// Strands (strands.h's make_strands, of type params.strand_type) in reverse
// pruning order, as prepare_elements puts a mesh's lines.
struct strand_input;
element_set prepare_strands(const strand_input& input, const prepare_params& params,
                            prepare_stats* stats = nullptr);
// Reads a mesh file and prepares it (errors name the file): prepare_file
// without the write.
element_set prepare_mesh_file(const std::string& input_path, const prepare_params& params,
                              prepare_stats* stats = nullptr);
// Reads a mesh file, prepares it and writes the .sprune file (atomically).
// Refuses to write over the input.
prepare_stats prepare_file(const std::string& input_path, const std::string& output_path,
                           const prepare_params& params);

// A pruned object: the plan, and the kept elements' new vertices; faces
// and records are spans into the file's mapping (valid while it is open).
// Under the opacity fade (prune.h's fade_mode, as `sprune render --fade`
// applies it) the vertices are scaled by faded_shape(plan, fade), every kept
// element at the full scale, and opacity holds each kept element's opacity
// (element_opacity); otherwise opacity is empty.
struct pruned_object {
    prune_plan plan;
    fade_mode fade = fade_mode::area;
    element_prefix prefix;          // the kept elements as stored
    std::vector<vertex> vertices;   // scaled and recoloured, prefix.vertices.size()
    std::vector<vec3f> normals;     // empty if the file has none
    std::vector<float> widths;      // the strands' scaled widths (prune_widths); empty without strands
    std::vector<float> opacity;     // per kept element under the opacity fade, else empty
};
pruned_object prune_file(sprune_reader& file, const view_spec& view, const prune_params& params,
                         fade_mode fade = fade_mode::area);

// Throws error if output names the same file as input (inputs are never modified).
void refuse_overwrite(const std::string& input, const std::string& output);

// A polygon mesh of elements' geometry (triangles become 3-vertex faces).
mesh to_mesh(std::span<const face> faces, std::span<const vertex> vertices,
             std::span<const vec3f> normals);
// A pruned object as a mesh whose face groups are its element types (types:
// the file's, info().types), for writers that keep them (OBJ, glTF). An
// object of strands becomes lines, one a kept strand through its own
// vertices, with the pruned widths (and no groups); a B-spline's control
// points are written as they are, marked B-spline (mesh::bspline_lines).
mesh to_mesh(const pruned_object& pruned, std::span<const element_type> types);

}  // namespace sprune
