// sprune: objects that span many distances, pruned chunk by chunk.
//
// One z for a whole object is wrong for an object that reaches from the
// camera to the horizon (a field of grass as one mesh): its centre's z prunes
// the near part, which should keep everything, and keeps too much of the far
// part. Instead each chunk of the object's elements gets its own z.
//
// Why a chunk can be pruned on its own: the file stores elements in reverse
// pruning order (random or stratified, order.h), so the elements of any
// spatial region whose rank (position in the file) is below u n are a
// faithful fraction-u subset of that region. A chunk keeps the elements of
// its region whose rank is below its own plan's kept count, scaled by that
// plan's s(x) of their rank (x = (rank + 0.5) / n, the object's n) and
// recoloured with its alpha, exactly as prune_vertices does for a whole
// object at that z. So a chunk is pruned as the whole object would be, seen
// from the chunk's distance, restricted to the chunk.
//
// What is read: the prefix the object's nearest part needs, z from the
// nearest point of its transformed bounds (chunked_prefix_count). Every chunk
// is at least that far, so its kept count is at most that prefix.
//
// How chunks are formed (form_chunks), deterministically: the prefix's
// element pivots are taken to world space, and a k-d tree is built over them
// top down. A node is split at the median of its longest side (of the world
// bounds of its pivots; ties in position broken by rank, so the halves are
// the same on every platform) until its bounds' diagonal is at most
// max_spread times its distance (camera to the centre of those bounds), or it
// holds at most min_elements. The node furthest over (largest diagonal over
// distance) is split first, so with max_chunks reached the chunks left too
// large are the least wrong. The leaves, left to right, are the chunks. With
// a chunk's diagonal at most s d, every pivot in it lies within s d / 2 of its
// centre: its elements' distances, so their z, are within a factor 1 +- s / 2
// of the chunk's (at the default s = 0.25 and h = 3, u within about 8%).
// A chunk's z is z_from_distance at its centre's distance, with the world
// element size sqrt(total area / n) times the transform's length scale, as
// the renderer does for a whole object; its plan is make_plan at that z with
// the object's types, n and bounds (so one k1 for the whole object).
//
// Using it from a renderer: chunked_prefix_count -> sprune_reader::prefix ->
// form_chunks -> (adjust each chunk's plan: alpha, type_factor) ->
// build_chunks; or prune_chunked for the three in one. Memory: the result
// owns its faces and vertices (a copy of the kept ones); form_chunks needs
// 20 bytes per prefix element while it runs and its layout keeps 4 of them;
// build_chunks 4 more while it runs.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "sprune/file.h"
#include "sprune/prune.h"

namespace sprune {

// Where the object is seen from.
struct chunk_view {
    vec3f camera;  // world position
    // Row-major 3x4 affine transform, object to world: p' = M p (last column translation).
    std::array<float, 12> transform{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
    double fov_deg = 40;   // vertical field of view, (0, 180)
    int height_px = 1080;  // image height, >= 1
};

struct chunk_params {
    double max_spread = 0.25;       // most a chunk's world diagonal may be over its distance to the camera; > 0
    uint32_t min_elements = 64;     // a node of at most this many prefix elements is not split; >= 1
    uint32_t max_chunks = 1 << 16;  // at most this many chunks (splitting stops there); >= 1
};

// Throw error naming the field if out of range (a non-finite camera or
// transform, a transform that flattens space, ...).
void validate(const chunk_view& view);
void validate(const chunk_params& params);

// The world element size: sqrt(total area / n) times the transform's length
// scale (cube root of |det|); 1 for an object without area.
double world_element_size(const file_info& info, const chunk_view& view);

// The plan of the object's nearest part: z from the nearest point of the
// world bounds of its transformed bounding box (0 when the camera is inside:
// nothing pruned). Its kept is the prefix to read.
prune_plan nearest_plan(const file_info& info, const chunk_view& view, const prune_params& params);
// nearest_plan(...).kept: the elements to read for prune_chunked.
uint64_t chunked_prefix_count(const file_info& info, const chunk_view& view, const prune_params& params);

// One chunk: a region of the object with its own plan.
struct chunk {
    bounds3f bounds;         // world bounds of its elements' pivots
    double distance = 0;     // camera to the centre of bounds, world units
    uint64_t first_member = 0, elements = 0;  // its prefix elements: chunk_layout::members[first, first + elements)
    // Its own plan (z from distance). plan.kept is a rank threshold over the
    // whole object: the chunk keeps its elements of rank below it.
    prune_plan plan;
    uint64_t kept = 0;       // its elements kept: those of rank below plan.kept
    // Where its kept geometry lies in chunked_result (set by build_chunks).
    uint64_t first_face = 0, face_count = 0;
    uint64_t first_vertex = 0, vertex_count = 0;
};

struct chunk_layout {
    std::vector<chunk> chunks;     // in tree order, left to right
    std::vector<uint32_t> members; // prefix ranks, each chunk's slice ascending; every prefix element once
    uint64_t prefix = 0;           // prefix elements: members.size()
};

// Splits the prefix into chunks and plans each (see the top of this file).
// prefix must hold at least chunked_prefix_count(info, view, params) elements
// of the file info describes (more is allowed: elements past the nearest
// plan's kept are never kept). With params.exact_area, each chunk's kept
// area per type is renormalised to its prefix area times n / prefix (its
// whole area, estimated from the faithful prefix; exact when the prefix is
// the whole file). Throws error for bad parameters or a short prefix.
chunk_layout form_chunks(const file_info& info, const element_prefix& prefix, const chunk_view& view,
                         const prune_params& params, const chunk_params& chunking);

// The kept elements of every chunk, chunk after chunk, each chunk's in rank order.
struct chunked_result {
    std::vector<face> faces;       // indices into vertices
    std::vector<vertex> vertices;  // object space, scaled and recoloured by their chunk's plan
    std::vector<vec3f> normals;    // empty if the file has none, else one per vertex
    std::vector<chunk> chunks;
    uint64_t prefix = 0;           // elements read
    uint64_t kept = 0;             // elements kept, over all chunks
};

// Writes the kept elements of each chunk with its plan as it stands (a
// caller may change a chunk's plan.alpha or plan.type_factor after
// form_chunks; plan.kept and plan.region must stay). A chunk with nothing
// pruned and alpha 1 is copied bit for bit, as prune_vertices does.
chunked_result build_chunks(chunk_layout layout, const element_prefix& prefix);

// form_chunks then build_chunks.
chunked_result prune_chunked(const file_info& info, const element_prefix& prefix, const chunk_view& view,
                             const prune_params& params, const chunk_params& chunking);

}  // namespace sprune
