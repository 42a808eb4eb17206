// sprune: polygon meshes as users have them, and their readers and writers.
//
// A mesh is a polygon soup with optional per-vertex colours, per-face colours,
// per-vertex normals and named face groups, as read from PLY (ASCII or
// binary, sprune's own reader), OBJ (tinyobjloader, without triangulation, so
// quads stay quads) or glTF 2.0 (.gltf, .glb; Debian's tinygltf).
// Colours are linear RGB in [0, 1]. On disk they are what tools expect:
// PLY 8-bit colours and OBJ "v x y z r g b" colours are sRGB-encoded (as
// Blender and MeshLab read and write them), PLY float colours, OBJ material
// colours and glTF COLOR_0 and base-colour factors are linear.
#pragma once

#include <string>
#include <vector>

#include "sprune/common.h"

namespace sprune {

struct mesh {
    std::vector<vec3f> positions;
    std::vector<vec3f> colors;       // empty, or one per vertex
    std::vector<vec3f> normals;      // empty, or one per vertex
    std::vector<uint32_t> face_sizes;    // vertices of each face (>= 3)
    std::vector<uint32_t> face_indices;  // concatenated, face_sizes[i] per face
    std::vector<vec3f> face_colors;  // empty, or one per face
    // Named groups of faces (OBJ "g"/"o", glTF meshes; written from element
    // types): empty, or one index into group_names per face.
    std::vector<uint32_t> face_groups;
    std::vector<std::string> group_names;
    // Lines, the strands of hair and fur as files hold them (OBJ "l" lines,
    // what Blender writes for a hair system converted to a mesh): each a run
    // of vertex indices from root to tip. A line of one point is kept as it
    // is (prepare refuses it, naming it); the writers refuse it.
    std::vector<uint32_t> line_sizes;    // points of each line
    std::vector<uint32_t> line_indices;  // concatenated, line_sizes[i] per line
    std::vector<float> widths;           // empty, or one per vertex: the strand width there
    // The lines are uniform cubic B-splines of their points, not polylines,
    // where the file says so (sprune's writers record it: PLY "obj_info
    // curve bspline", OBJ "# curve bspline", glTF the primitive's extras
    // {"curve": "bspline"}); prepare then makes B-spline strands.
    bool bspline_lines = false;

    size_t face_count() const { return face_sizes.size(); }
    size_t line_count() const { return line_sizes.size(); }
};

// Readers. Each throws sprune::error naming the file (and line, for text
// formats) on: a missing or unreadable file, a file that is not a mesh (read_obj:
// neither faces nor lines),
// truncation, NaN or infinite coordinates, indices out of range, counts
// larger than the file could hold (refused before allocating).
mesh read_ply(const std::string& path);
// read_obj: an "l" line of 2 or more points that starts at the vertex where
// the line before it ended continues that line (Blender writes a strand as
// one "l a b" line an edge).
mesh read_obj(const std::string& path);
// glTF 2.0, text (.gltf, buffers embedded or beside it) or binary (.glb,
// told apart by its magic, not its name). The default scene's nodes (every
// mesh once, untransformed, when the file has no scene) with their
// transforms applied. Each primitive of mode TRIANGLES, TRIANGLE_STRIP or
// TRIANGLE_FAN becomes triangles; each LINE_STRIP primitive one line
// (strand), and each LINES primitive lines of its segments, a segment
// continuing the line before it where it starts at the index where that one
// ended; the `_WIDTH` attribute (float scalar), where line primitives have
// it (all or none), their vertices' widths, times the node's scale (the cube
// root of its matrix's determinant). POINTS and LINE_LOOP are skipped.
// POSITION float vec3; NORMAL float vec3 (where only some primitives have
// it, the others' computed by complete_normals); COLOR_0 float, unorm8 or unorm16, vec3 or vec4 (alpha dropped), times
// the material's baseColorFactor. Base-colour textures are not sampled (nor
// decoded): only the factor counts. Each glTF mesh becomes a face group
// named after it. Indices of any unsigned type. Refused with an error:
// sparse accessors, quantised positions, compressed geometry (Draco,
// meshopt), accessors or buffer views outside their buffers, indices out of
// range, missing buffers, node cycles, neither triangles nor lines, an odd
// number of LINES indices, _WIDTH on some line primitives and not others.
mesh read_gltf(const std::string& path);
// Picks the reader by extension (.ply, .obj, .gltf, .glb), case-insensitive.
mesh read_mesh(const std::string& path);

// The writers' shared checks that a mesh holds together, each throwing
// error "PATH: cannot write: ..." naming what is wrong: colours and normals
// either absent or one per vertex; face groups either absent or one per face,
// each naming one of group_names; faces of at least 3 corners whose
// sizes add up to the indices, and every index naming a vertex (and at most
// 2^32 - 1 of each, for 32-bit indices). check_faces returns the corners.
void check_vertex_arrays(const std::string& path, const mesh& m);
void check_face_groups(const std::string& path, const mesh& m);
size_t check_faces(const std::string& path, const mesh& m);
// Lines of at least 2 points whose sizes add up to the indices,
// every index naming a vertex, and widths absent or one per vertex; returns
// the points.
size_t check_lines(const std::string& path, const mesh& m);

// Where a file gives normals for some vertices only (OBJ "vn" on some faces,
// glTF NORMAL on some primitives): the normal of each vertex without one
// (given[v] false), the area-weighted mean of the normals of the faces
// around it, unit length; +z for a vertex only on faces of zero area. m's
// normals are one per vertex, those given kept as they are.
void complete_normals(mesh& m, const std::vector<bool>& given);

// Writes binary little-endian PLY with float x,y,z, optional float nx,ny,nz,
// uchar red,green,blue (sRGB-encoded), and faces as uchar-counted uint lists.
// A mesh with lines: its colours float (linear, as read back), a float
// `width` per vertex where it has widths, and the lines as the `strand`
// element (uchar-counted uint vertex_indices; at most 255 points a line).
// Atomic: writes a temporary file beside path, fsyncs, renames.
void write_ply(const std::string& path, const mesh& m);

// Writes OBJ: "v x y z r g b" (colours sRGB-encoded, 6 decimals) or "v x y
// z", "vn" normals, and faces under a "g <name>" line per face group (faces
// reordered so that each group is one run; file order within a group kept),
// and lines after the faces, one "l a b" line a segment, in order (as
// Blender writes them, and the only lines its importer reads whole; read_obj
// joins them back, so a line must not start at the vertex where the line
// before it ended). OBJ has no widths: they are not written (the PLY and
// glTF writers keep them). Face colours are not
// written. Atomic.
void write_obj(const std::string& path, const mesh& m);

// Writes glTF 2.0: binary (.glb) when binary, else text with the buffer
// embedded as a data URI. One mesh and node per face group (one in all
// without groups), named after it, each with one TRIANGLES primitive
// (polygons fan-split) of its own vertices: POSITION, NORMAL, COLOR_0 (float
// vec3, linear), uint32 indices. Lines: one more mesh and node, "strands",
// with one LINES primitive of their own vertices (POSITION, COLOR_0 and the
// float `_WIDTH` where the mesh has widths), each line's segments chained
// (i, i+1, i+1, i+2, ...: read back as the same lines). glTF has no
// primitive restart, so a LINE_STRIP would be one primitive per strand.
// Face colours are not written. Atomic.
void write_gltf(const std::string& path, const mesh& m, bool binary);

// Picks the writer by extension (.ply, .obj, .glb, .gltf), case-insensitive;
// throws error naming the path for any other.
void write_mesh(const std::string& path, const mesh& m);

}  // namespace sprune
