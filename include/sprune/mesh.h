// sprune: polygon meshes as users have them, and their readers and writers.
//
// A mesh is a polygon soup with optional per-vertex colours, per-face colours
// and per-vertex normals, as read from PLY (ASCII or binary, sprune's own
// reader) or OBJ (tinyobjloader, without triangulation, so quads stay quads).
// Colours are linear RGB in [0, 1]: 8-bit colours are decoded from sRGB,
// float colours are taken as linear.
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

    size_t face_count() const { return face_sizes.size(); }
};

// Readers. Each throws sprune::error naming the file (and line, for text
// formats) on: a missing or unreadable file, a file that is not a mesh,
// truncation, NaN or infinite coordinates, indices out of range, counts
// larger than the file could hold (refused before allocating).
mesh read_ply(const std::string& path);
mesh read_obj(const std::string& path);
// Picks the reader by extension (.ply, .obj), case-insensitive.
mesh read_mesh(const std::string& path);

// Writes binary little-endian PLY with float x,y,z, optional float nx,ny,nz,
// uchar red,green,blue (sRGB-encoded), and faces as uchar-counted uint lists.
// Atomic: writes a temporary file beside path, fsyncs, renames.
void write_ply(const std::string& path, const mesh& m);

}  // namespace sprune
