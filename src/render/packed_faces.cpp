// Packed faces (packed_faces.h): clusters of nearby faces, their corners
// quantised within each cluster's box, intersected by an Embree user
// geometry four faces at a time (GCC's vector extensions, which clang reads
// too: SSE2 on x86-64).
#include "packed_faces.h"

#include <cmath>
#include <cstring>

#include "embree_scene.h"

namespace sprune::render_detail {

namespace {

constexpr uint32_t K = packed_cluster_faces;
static_assert(K == 16, "four groups of four faces");

using f4 = float __attribute__((vector_size(16)));
using i4 = int32_t __attribute__((vector_size(16)));
using u8x4 = uint8_t __attribute__((vector_size(4)));
using u16x4 = uint16_t __attribute__((vector_size(8)));

f4 splat(float x) { return f4{x, x, x, x}; }
f4 select(i4 mask, f4 a, f4 b) { return f4(((i4)a & mask) | ((i4)b & ~mask)); }

struct v4 {
    f4 x, y, z;
};
v4 operator-(const v4& a, const v4& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
f4 dot4(const v4& a, const v4& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
v4 cross4(const v4& a, const v4& b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }

// The distance from p to the box [lo, hi] (0 inside it).
float distance_to_box(vec3f p, vec3f lo, vec3f hi) {
    const vec3f d{std::max({lo.x - p.x, 0.0f, p.x - hi.x}), std::max({lo.y - p.y, 0.0f, p.y - hi.y}),
                  std::max({lo.z - p.z, 0.0f, p.z - hi.z})};
    return length(d);
}

void grow(bounds3f& b, vec3f p) {
    b.lo = {p.x < b.lo.x ? p.x : b.lo.x, p.y < b.lo.y ? p.y : b.lo.y, p.z < b.lo.z ? p.z : b.lo.z};
    b.hi = {p.x > b.hi.x ? p.x : b.hi.x, p.y > b.hi.y ? p.y : b.hi.y, p.z > b.hi.z ? p.z : b.hi.z};
}

// Faces k0 .. k0 + 3 of cluster c: corner j's coordinates, a face a lane.
void decode4(const packed_faces& p, uint32_t c, uint32_t k0, v4 corner[4]) {
    const packed_faces::cluster& cl = p.clusters[c];
    const bool wide = cl.data & packed_faces::wide_flag;
    const uint8_t* data = p.corners.data() + (cl.data & ~packed_faces::wide_flag);
    const float lo[3] = {cl.lo.x, cl.lo.y, cl.lo.z}, step[3] = {cl.step.x, cl.step.y, cl.step.z};
    for (int j = 0; j < 4; ++j) {
        f4 axis[3];
        for (int a = 0; a < 3; ++a) {
            const size_t row = size_t(3 * j + a) * K + k0;
            f4 q;
            if (wide) {
                u16x4 w;
                std::memcpy(&w, data + 2 * row, sizeof w);
                q = __builtin_convertvector(w, f4);
            } else {
                u8x4 b;
                std::memcpy(&b, data + row, sizeof b);
                q = __builtin_convertvector(b, f4);
            }
            axis[a] = splat(lo[a]) + q * splat(step[a]);
        }
        corner[j] = {axis[0], axis[1], axis[2]};
    }
}

// The groups of cluster cl that hold a face (their box's lo is not over its hi).
i4 gl_nonempty(const packed_faces::cluster& cl) {
    i4 m;
    for (int g = 0; g < 4; ++g) m[g] = cl.group_lo[0][g] <= cl.group_hi[0][g] ? -1 : 0;
    return m;
}

// The ray-triangle test (Moeller and Trumbore) on four triangles (a, b, c):
// a lane's mask is set where the ray meets its triangle strictly inside
// (tnear, tfar), with t and b1, b2 (the weights of b and c) there.
i4 hit_triangles(const v4& org, const v4& dir, f4 tnear, f4 tfar, const v4& a, const v4& b, const v4& c, f4& t,
                 f4& b1, f4& b2) {
    const v4 e1 = b - a, e2 = c - a;
    const v4 pv = cross4(dir, e2);
    const f4 det = dot4(e1, pv);
    const i4 nonzero = det != splat(0);
    const f4 inv = splat(1) / select(nonzero, det, splat(1));
    const v4 s = org - a;
    b1 = dot4(s, pv) * inv;
    const v4 q = cross4(s, e1);
    b2 = dot4(dir, q) * inv;
    t = dot4(e2, q) * inv;
    return nonzero & (b1 >= splat(0)) & (b2 >= splat(0)) & (b1 + b2 <= splat(1)) & (t > tnear) & (t < tfar);
}

struct face_hit {
    float t, u, v;
    vec3f ng;
};

// The faces of cluster c but skip that the ray (lane i of N) meets before
// its tfar and whose opacity keeps them: the nearest (nearest = true) or the first
// found. A quad is Embree's: the triangles (v0, v1, v3), u and v the weights
// of v1 and v3, and (v2, v3, v1), u and v mirrored (1 - the weights of v3 and
// v1); Ng the hit triangle's cross(e1, e2).
bool cluster_hit(const packed_faces& p, uint32_t c, RTCRayN* ray, unsigned N, unsigned i, unsigned inst, unsigned geom,
                 bool nearest, face_hit& best, uint32_t& best_face, uint32_t skip = ~0u, camera_context* camera = nullptr,
                 shadow_context* shadow = nullptr) {
    const v4 org{splat(RTCRayN_org_x(ray, N, i)), splat(RTCRayN_org_y(ray, N, i)), splat(RTCRayN_org_z(ray, N, i))};
    const v4 dir{splat(RTCRayN_dir_x(ray, N, i)), splat(RTCRayN_dir_y(ray, N, i)), splat(RTCRayN_dir_z(ray, N, i))};
    const f4 tnear = splat(RTCRayN_tnear(ray, N, i));
    float tfar = RTCRayN_tfar(ray, N, i);
    const unsigned id = RTCRayN_id(ray, N, i);
    bool any = false;
    const packed_faces::cluster& cl = p.clusters[c];
    // The groups' boxes the ray crosses within (tnear, tfar) (slabs; a zero
    // direction's inverse huge and finite, so that no 0 * infinity appears).
    const float d[3] = {dir.x[0], dir.y[0], dir.z[0]}, o[3] = {org.x[0], org.y[0], org.z[0]};
    const float lo[3] = {cl.lo.x, cl.lo.y, cl.lo.z}, st[3] = {cl.step.x, cl.step.y, cl.step.z};
    const float grid = cl.data & packed_faces::wide_flag ? 65535.0f / 255 : 1.0f;
    f4 enter = tnear, leave = splat(tfar);
    for (int a = 0; a < 3; ++a) {
        const float inv = d[a] != 0 ? 1 / d[a] : std::copysign(1e30f, d[a]);
        const f4 step8 = splat(st[a] * grid);
        const u8x4 gl = {cl.group_lo[a][0], cl.group_lo[a][1], cl.group_lo[a][2], cl.group_lo[a][3]};
        const u8x4 gh = {cl.group_hi[a][0], cl.group_hi[a][1], cl.group_hi[a][2], cl.group_hi[a][3]};
        const f4 pad = splat(1e-6f * (std::fabs(lo[a]) + 255 * st[a] * grid));
        const f4 t0 = (splat(lo[a]) + __builtin_convertvector(gl, f4) * step8 - pad - splat(o[a])) * splat(inv);
        const f4 t1 = (splat(lo[a]) + __builtin_convertvector(gh, f4) * step8 + pad - splat(o[a])) * splat(inv);
        const i4 swap = t0 > t1;
        enter = select(enter > select(swap, t1, t0), enter, select(swap, t1, t0));
        leave = select(leave < select(swap, t0, t1), leave, select(swap, t0, t1));
    }
    const i4 crossed = (enter <= leave) & (gl_nonempty(cl));
    const uint32_t count = p.count(c);
    for (uint32_t k0 = 0; k0 < count; k0 += 4) {
        if (!crossed[k0 / 4]) continue;
        v4 v[4];
        decode4(p, c, k0, v);
        f4 ta, ua, va, tb, ub, vb;
        const i4 hit_a = hit_triangles(org, dir, tnear, splat(tfar), v[0], v[1], v[3], ta, ua, va);
        const i4 hit_b = hit_triangles(org, dir, tnear, splat(tfar), v[2], v[3], v[1], tb, ub, vb);
        for (int lane = 0; lane < 4; ++lane) {
            for (int second = 0; second < 2; ++second) {
                if (!(second ? hit_b[lane] : hit_a[lane])) continue;
                const float t = second ? tb[lane] : ta[lane];
                if (!(t < tfar)) continue;
                const uint32_t f = p.face_index(c, k0 + uint32_t(lane));
                if (f == skip) continue;
                const v4& a = second ? v[2] : v[0];
                const v4& b = second ? v[3] : v[1];
                const v4& cc = second ? v[1] : v[3];
                const vec3f e1{b.x[lane] - a.x[lane], b.y[lane] - a.y[lane], b.z[lane] - a.z[lane]};
                const vec3f e2{cc.x[lane] - a.x[lane], cc.y[lane] - a.y[lane], cc.z[lane] - a.z[lane]};
                const face_hit h = second ? face_hit{t, 1 - ub[lane], 1 - vb[lane], cross(e1, e2)}
                                          : face_hit{t, ua[lane], va[lane], cross(e1, e2)};
                if (p.opacity && p.opacity[f] < 1) {
                    // A fading face: gathered, passed through or drawn, as the
                    // quads' filters do (embree_scene.cpp).
                    if (camera && camera->composite) {
                        if (camera->through_before(h.t) >= camera_context::cut_below &&
                            camera->gather({h.t, h.u, h.v, h.ng.x, h.ng.y, h.ng.z, f, geom, inst, p.opacity[f]}))
                            continue;
                    } else if (shadow && shadow->composite) {
                        if (shadow->pass_through(p.opacity[f], f, geom, inst)) continue;
                    } else if (!opacity_keeps(p.opacity[f], id, f, inst, geom)) {
                        continue;
                    }
                }
                best = h;
                best_face = f;
                any = true;
                if (!nearest) return true;
                tfar = t;
            }
        }
    }
    return any;
}

// The faces' centres, an array an axis (the split's comparisons read one).
struct centres {
    std::vector<float> axis[3];
};

// Splits order[b, e) at the median of the centres along their widest axis,
// at a multiple of packed_cluster_faces, until each part is one cluster: the
// clusters then hold faces near each other, in small boxes. Each cluster's
// faces end in ascending order, so that the result does not depend on how
// nth_element orders equal halves.
void split_clusters(std::vector<uint32_t>& order, size_t b, size_t e, const centres& c) {
    if (e - b <= K) {
        std::sort(order.begin() + std::ptrdiff_t(b), order.begin() + std::ptrdiff_t(e));
        return;
    }
    float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int a = 0; a < 3; ++a) {
        const float* x = c.axis[a].data();
        for (size_t i = b; i < e; ++i) {
            const float v = x[order[i]];
            lo[a] = v < lo[a] ? v : lo[a];
            hi[a] = v > hi[a] ? v : hi[a];
        }
    }
    const float size[3] = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
    const int axis = size[0] >= size[1] && size[0] >= size[2] ? 0 : size[1] >= size[2] ? 1 : 2;
    const size_t mid = b + (e - b + 2 * K - 1) / (2 * K) * K;
    const float* key = c.axis[axis].data();
    std::nth_element(order.begin() + std::ptrdiff_t(b), order.begin() + std::ptrdiff_t(mid),
                     order.begin() + std::ptrdiff_t(e), [key](uint32_t x, uint32_t y) {
                         return key[x] < key[y] || (key[x] == key[y] && x < y);
                     });
    split_clusters(order, b, mid, c);
    split_clusters(order, mid, e, c);
}

}  // namespace

bounds3f packed_faces::group_box(uint32_t c, uint32_t g) const {
    bounds3f box;
    v4 v[4];
    decode4(*this, c, 4 * g, v);
    for (uint32_t lane = 0; 4 * g + lane < count(c) && lane < 4; ++lane)
        for (int j = 0; j < 4; ++j) grow(box, {v[j].x[lane], v[j].y[lane], v[j].z[lane]});
    return box;
}

packed_faces pack_faces(std::span<const face> faces, const vec3f* positions, const packing_view& view) {
    packed_faces p;
    const size_t n = faces.size();
    p.faces = uint32_t(n);
    std::vector<uint32_t> order(n);
    {
        centres centre;
        for (auto& a : centre.axis) a.resize(n);
        for (size_t f = 0; f < n; ++f) {
            vec3f c{};
            for (int k = 0; k < 4; ++k) c = c + positions[faces[f].v[k]];
            c = c * 0.25f;
            centre.axis[0][f] = c.x, centre.axis[1][f] = c.y, centre.axis[2][f] = c.z;
            order[f] = uint32_t(f);
        }
        split_clusters(order, 0, n, centre);
    }
    const size_t clusters = (n + K - 1) / K;
    p.clusters.reserve(clusters);
    if (n <= 65536)
        p.face16.assign(order.begin(), order.end());
    else
        p.face32 = order;
    for (size_t c = 0; c < clusters; ++c) {
        const size_t first = c * K, count = std::min<size_t>(K, n - first);
        bounds3f box;
        for (size_t i = first; i < first + count; ++i)
            for (int k = 0; k < 4; ++k) grow(box, positions[faces[order[i]].v[k]]);
        const vec3f size = box.hi - box.lo;
        const float distance = distance_to_box(view.origin, box.lo, box.hi) - view.origin_radius;
        const bool narrow = view.fixed && 0.5f * length(size * (1.0f / 255)) <=
                                              packed_pixel_tolerance * view.pixel_tangent * distance;
        const float levels = narrow ? 255.0f : 65535.0f;
        const size_t width = narrow ? 1 : 2;
        packed_faces::cluster cl;
        cl.lo = box.lo;
        cl.step = size * (1 / levels);
        cl.data = uint32_t(p.corners.size()) | (narrow ? 0 : packed_faces::wide_flag);
        const size_t base = p.corners.size();
        p.corners.resize(base + 12 * K * width);  // the missing faces' corners stay 0
        for (size_t k = 0; k < count; ++k) {
            const face& f = faces[order[first + k]];
            for (int j = 0; j < 4; ++j) {
                const vec3f v = positions[f.v[j]];
                const float x[3] = {v.x - box.lo.x, v.y - box.lo.y, v.z - box.lo.z};
                const float s[3] = {cl.step.x, cl.step.y, cl.step.z};
                for (int a = 0; a < 3; ++a) {
                    const float q = s[a] > 0 ? std::clamp(std::nearbyint(x[a] / s[a]), 0.0f, levels) : 0.0f;
                    uint8_t* at = p.corners.data() + base + ((size_t(3 * j + a)) * K + k) * width;
                    if (narrow) {
                        *at = uint8_t(q);
                    } else {
                        const uint16_t w = uint16_t(q);
                        std::memcpy(at, &w, 2);
                    }
                }
            }
        }
        // The groups' boxes, from their decoded corners, on the 8-bit grid.
        p.clusters.push_back(cl);
        const float lo[3] = {cl.lo.x, cl.lo.y, cl.lo.z}, sz[3] = {size.x, size.y, size.z};
        for (uint32_t g = 0; g < 4; ++g) {
            const bounds3f gb = p.group_box(uint32_t(c), g);
            for (int a = 0; a < 3; ++a) {
                uint8_t& ql = p.clusters.back().group_lo[a][g];
                uint8_t& qh = p.clusters.back().group_hi[a][g];
                if (gb.empty()) {
                    ql = 255, qh = 0;
                    continue;
                }
                const float step8 = sz[a] / 255, glo = component(gb.lo, a), ghi = component(gb.hi, a);
                int l = step8 > 0 ? int(std::clamp(std::floor((glo - lo[a]) / step8), 0.0f, 255.0f)) : 0;
                int h = step8 > 0 ? int(std::clamp(std::ceil((ghi - lo[a]) / step8), 0.0f, 255.0f)) : 0;
                while (l > 0 && lo[a] + float(l) * step8 > glo) --l;
                while (h < 255 && lo[a] + float(h) * step8 < ghi) ++h;
                ql = uint8_t(l), qh = uint8_t(h);
            }
        }
        (narrow ? p.faces_8bit : p.faces_16bit) += count;
    }
    p.corners.shrink_to_fit();
    return p;
}

void packed_bounds(const RTCBoundsFunctionArguments* args) {
    const auto* p = static_cast<const packed_faces*>(args->geometryUserPtr);
    const uint32_t c = args->primID;
    bounds3f box;
    for (uint32_t g = 0; 4 * g < p->count(c); ++g) {
        const bounds3f gb = p->group_box(c, g);
        grow(box, gb.lo), grow(box, gb.hi);
    }
    // A margin for the traversal's rounding: a millionth of the box and of its place.
    const vec3f size = box.hi - box.lo;
    const float place = std::max({std::fabs(box.lo.x), std::fabs(box.lo.y), std::fabs(box.lo.z), std::fabs(box.hi.x),
                                  std::fabs(box.hi.y), std::fabs(box.hi.z)});
    const float pad = 1e-6f * (std::max({size.x, size.y, size.z}) + place);
    RTCBounds* b = args->bounds_o;
    b->lower_x = box.lo.x - pad, b->lower_y = box.lo.y - pad, b->lower_z = box.lo.z - pad;
    b->upper_x = box.hi.x + pad, b->upper_y = box.hi.y + pad, b->upper_z = box.hi.z + pad;
}

void packed_intersect(const RTCIntersectFunctionNArguments* args) {
    const auto* p = static_cast<const packed_faces*>(args->geometryUserPtr);
    RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, args->N);
    RTCHitN* hit = RTCRayHitN_HitN(args->rayhit, args->N);
    const unsigned inst = args->context->instID[0];
    // Faded faces come with the renderer's camera rays alone (render_pass.cpp).
    auto* camera = p->opacity ? reinterpret_cast<camera_context*>(args->context) : nullptr;
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        face_hit h;
        uint32_t f = 0;
        if (!cluster_hit(*p, args->primID, ray, args->N, i, inst, args->geomID, true, h, f, ~0u, camera)) continue;
        RTCRayN_tfar(ray, args->N, i) = h.t;
        RTCHitN_Ng_x(hit, args->N, i) = h.ng.x;
        RTCHitN_Ng_y(hit, args->N, i) = h.ng.y;
        RTCHitN_Ng_z(hit, args->N, i) = h.ng.z;
        RTCHitN_u(hit, args->N, i) = h.u;
        RTCHitN_v(hit, args->N, i) = h.v;
        RTCHitN_primID(hit, args->N, i) = f;
        RTCHitN_geomID(hit, args->N, i) = args->geomID;
        RTCHitN_instID(hit, args->N, i, 0) = inst;
    }
}

void packed_occluded(const RTCOccludedFunctionNArguments* args) {
    const auto* p = static_cast<const packed_faces*>(args->geometryUserPtr);
    RTCRayN* ray = args->ray;
    const unsigned inst = args->context->instID[0];
    auto* leaving = reinterpret_cast<shadow_context*>(args->context);
    const uint32_t skip = leaving->inst == inst && leaving->geom == args->geomID ? leaving->face : ~0u;
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        face_hit h;
        uint32_t f = 0;
        if (cluster_hit(*p, args->primID, ray, args->N, i, inst, args->geomID, false, h, f, skip, nullptr, leaving))
            RTCRayN_tfar(ray, args->N, i) = -INFINITY;
    }
}

}  // namespace sprune::render_detail
