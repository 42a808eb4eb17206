// Faces held packed: what a unique kept face costs the renderer when there
// are hundreds of millions of them. Instead of a copy of the pruned positions
// (12 bytes a vertex, 48 a quad) under an Embree quad mesh (about 37 bytes a
// quad more, compact), faces near each other are grouped in clusters of
// packed_cluster_faces, each face's four corners quantised to 8 or 16 bits
// within its cluster's box, and the clusters are the primitives of an Embree
// user geometry whose callbacks decode and intersect them. A hit reports
// what a quad mesh's would: the face's index as primID, Embree's quad u, v
// and the hit triangle's Ng. Internal to src/render.
#pragma once

#include <embree3/rtcore.h>

#include <algorithm>
#include <cstdint>
#include <span>
#include <vector>

#include "sprune/elements.h"

namespace sprune::render_detail {

inline constexpr uint32_t packed_cluster_faces = 16;  // four groups of four
// The most faces one object packs (its corners' offsets are 31 bits, at most
// 24 bytes a face); an object keeping more keeps Embree's quads.
inline constexpr uint64_t packed_max_faces = (uint64_t(1) << 31) / 24 - packed_cluster_faces;

// Where a cluster's 8-bit corners would be seen from: the 8-bit grid is
// used where its largest error (half a step along each axis) is at most
// packed_pixel_tolerance of a pixel at the cluster's nearest point, 16 bits
// elsewhere. fixed = false (a moving camera or object, or none known): 16
// bits everywhere.
struct packing_view {
    bool fixed = false;
    vec3f origin;
    float origin_radius = 0;  // rays leave within this of origin (a lens)
    float pixel_tangent = 0;  // a pixel's size in tangent units at distance 1
};
inline constexpr float packed_pixel_tolerance = 1.0f / 256;

struct packed_faces {
    // A cluster: up to packed_cluster_faces faces (every cluster but the
    // last is full), their corners at data in corners, 12 rows (corner 0 x,
    // y, z, corner 1 x, ...) of packed_cluster_faces values each, 1 byte or 2
    // (native order) a value, a full cluster's worth even for the last (its
    // missing faces all corners 0: a point, never hit).
    struct cluster {
        vec3f lo, step;  // a corner is lo + q * step, q in 0..255 (8 bits) or 0..65535
        uint32_t data;   // the byte offset of its corners; wide_flag: 16-bit corners
        // The boxes of its four groups of four faces, on the box's 8-bit grid
        // (lo + q * size / 255), grown to hold their corners: group_lo[axis][group]
        // and group_hi; an empty group's lo is over its hi.
        uint8_t group_lo[3][4], group_hi[3][4];
    };
    static constexpr uint32_t wide_flag = 0x80000000u;
    std::vector<cluster> clusters;
    uint32_t faces = 0;
    // Each packed face's index in the geometry's faces (cluster c's face k
    // at c * packed_cluster_faces + k): 16 bits where every index fits.
    std::vector<uint16_t> face16;
    std::vector<uint32_t> face32;
    std::vector<uint8_t> corners;
    const float* opacity = nullptr;  // per face index (the opacity fade), or none: opaque
    uint64_t faces_8bit = 0, faces_16bit = 0;

    uint32_t cluster_count() const { return uint32_t(clusters.size()); }
    uint32_t count(uint32_t c) const { return std::min(packed_cluster_faces, faces - c * packed_cluster_faces); }
    uint32_t face_index(uint32_t c, uint32_t k) const {
        const size_t i = size_t(c) * packed_cluster_faces + k;
        return face32.empty() ? face16[i] : face32[i];
    }
    uint64_t bytes() const {
        return clusters.capacity() * sizeof(cluster) + face16.capacity() * sizeof(uint16_t) +
               face32.capacity() * sizeof(uint32_t) + corners.capacity();
    }
    // The box of the decoded corners of group g (faces 4g to 4g + 3) of
    // cluster c; empty where the group holds no face.
    bounds3f group_box(uint32_t c, uint32_t g) const;
};

// Packs faces (indices into positions; triangles as quads with v[3] == v[2])
// in clusters of nearby faces (Morton order of their centres). Deterministic.
packed_faces pack_faces(std::span<const face> faces, const vec3f* positions, const packing_view& view);

// Embree's callbacks for a user geometry whose user data is a packed_faces.
void packed_bounds(const RTCBoundsFunctionArguments* args);
void packed_intersect(const RTCIntersectFunctionNArguments* args);
void packed_occluded(const RTCOccludedFunctionNArguments* args);

}  // namespace sprune::render_detail
