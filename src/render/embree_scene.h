// Embree at sprune's edge: a device whose errors are recorded by a callback
// and turned into sprune::error after each commit, whose memory monitor counts
// the bytes it holds, and scenes of quad meshes built on shared buffers.
// Internal to src/render.
#pragma once

#include <embree3/rtcore.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <mutex>
#include <span>
#include <string>

#include "sprune/elements.h"
#include "sprune/random.h"
#include "sprune/render/progress.h"

namespace sprune::render_detail {

struct packed_faces;

// The context of every shadow ray (rtcOccluded1) shot into the renderer's
// scenes: the face the ray leaves, which packed faces never count as
// occluding it (a face's quantised corners can fold it by more than the
// ray's offset off it; a planar face cannot shadow itself). None: invalid ids.
// With composite set, a face of opacity o < 1 (the opacity fade) does not
// stop the ray: it lets 1 - o of the light through (transmittance), unless
// so little is left that the ray counts as blocked.
struct shadow_context {
    RTCIntersectContext rtc;  // first: Embree's callbacks get its address
    unsigned inst = RTC_INVALID_GEOMETRY_ID, geom = RTC_INVALID_GEOMETRY_ID, face = RTC_INVALID_GEOMETRY_ID;
    // One ray at a time (rtcOccluded1): the transmittance is the context's.
    bool composite = false;
    float transmittance = 1;
    shadow_context() { rtcInitIntersectContext(&rtc); }
    // Passes through face prim of geometry geom, instance inst, of opacity
    // o < 1; false once the ray is blocked. A face met again (a ray on its
    // edge, both halves of a folded quad) is passed once, among the last
    // few faces passed.
    bool pass_through(float o, unsigned prim, unsigned geom_id, unsigned inst_id) {
        for (int k = 0; k < std::min(passed, remembered); ++k)
            if (last[size_t(k)][0] == prim && last[size_t(k)][1] == geom_id && last[size_t(k)][2] == inst_id)
                return true;
        last[size_t(passed++ % remembered)] = {prim, geom_id, inst_id};
        transmittance *= 1 - o;
        return transmittance > blocked_below;
    }
    static constexpr float blocked_below = 1.0f / 256;
    static constexpr int remembered = 8;
    int passed = 0;
    std::array<std::array<unsigned, 3>, remembered> last{};
};

// A camera ray's hit on a face of opacity < 1.
struct fading_hit {
    float t, u, v;
    float ng_x, ng_y, ng_z;
    unsigned prim, geom, inst;
    float opacity;
};

// The context of every camera ray the renderer shoots (rtcIntersect1).
// With composite set, a hit on a face of opacity < 1 is gathered rather than
// drawn (the nearest max_layers of them kept) and the traversal goes on to
// the nearest opaque face; the renderer then blends the layers in front of
// it by their opacities (alpha compositing, front to back). A fading face
// behind gathered ones that let less than cut_below of the light through
// is taken as the nearest opaque one: what is behind it would add less than
// that, and the traversal can stop there. Without composite, the hit is
// kept or passed by a draw (opacity_keeps).
struct camera_context {
    RTCIntersectContext rtc;  // first: Embree's callbacks get its address
    bool composite = false;
    static constexpr int max_layers = 16;
    static constexpr float cut_below = 1.0f / 256;
    int count = 0;
    std::array<fading_hit, max_layers> layers;
    camera_context() { rtcInitIntersectContext(&rtc); }
    // The light the gathered layers nearer than t let through.
    float through_before(float t) const {
        float through = 1;
        for (int l = 0; l < count; ++l)
            if (layers[size_t(l)].t < t) through *= 1 - layers[size_t(l)].opacity;
        return through;
    }
    // Gathers h; false where it is not (full, and h behind every layer):
    // the caller then takes it as opaque, its cut. A face met twice (a ray
    // on an edge, or both halves of a folded quad) is one layer, the nearer.
    bool gather(const fading_hit& h) {
        for (int l = 0; l < count; ++l) {
            fading_hit& same = layers[size_t(l)];
            if (same.prim == h.prim && same.geom == h.geom && same.inst == h.inst) {
                if (h.t < same.t) same = h;
                return true;
            }
        }
        if (count < max_layers) {
            layers[size_t(count++)] = h;
            return true;
        }
        // Full: the nearest are kept (those behind weigh least, by the
        // transmittance of all in front).
        fading_hit* far = &layers[0];
        for (fading_hit& l : layers)
            if (l.t > far->t) far = &l;
        if (!(h.t < far->t)) return false;
        *far = h;
        return true;
    }
};

// Stochastic transparency: whether a hit on face prim of opacity o is kept.
// The draw is a hash of the ray's id (the renderer's per-sample value), the
// face, the geometry and the instance, so that faces of different objects,
// instances of one prototype and shadow rays draw apart.
inline bool opacity_keeps(float o, unsigned ray_id, unsigned prim, unsigned inst, unsigned geom) {
    if (o >= 1) return true;
    const uint64_t key = uint64_t(ray_id) << 32 | prim;
    // The geometry too: meshes of one BVH share instID (none) and primIDs.
    const uint64_t where = uint64_t(inst) << 32 | geom;
    const float draw = float(splitmix64_mix(key ^ splitmix64_mix(where)) >> 40) * 0x1p-24f;
    return draw < o;
}

class embree_device {
public:
    embree_device();
    ~embree_device();
    embree_device(const embree_device&) = delete;
    embree_device& operator=(const embree_device&) = delete;

    RTCDevice get() const { return device_; }
    // Throws error("embree: <what>: ...") if the callback recorded an error or
    // rtcGetDeviceError reports one since the last check; clears both.
    void check(const char* what);
    int64_t bytes_current() const { return current_.load(); }
    int64_t bytes_peak() const { return peak_.load(); }

private:
    static void on_error(void* self, RTCError code, const char* message);
    static bool on_memory(void* self, ssize_t bytes, bool post);
    RTCDevice device_ = nullptr;
    std::mutex mutex_;
    std::string first_error_;  // guarded by mutex_
    std::atomic<int64_t> current_{0}, peak_{0};
};

// One Embree scene of quad meshes. Buffers are shared, not copied: faces and
// positions must outlive the scene, and the position array must be readable
// 16 bytes past the last position's start (a padding position at its end does it).
class embree_scene {
public:
    embree_scene(embree_device& device, bool compact);
    ~embree_scene();
    embree_scene(const embree_scene&) = delete;
    embree_scene& operator=(const embree_scene&) = delete;

    // Adds a quad mesh (triangles as quads with v[3] == v[2]); its geometry id
    // is the number of meshes added before it. Returns the geometry id.
    // face_opacity, if not empty (one per face, shared, must outlive the
    // scene): a hit on face f is accepted with probability face_opacity[f],
    // drawn from the ray's id, the face and the instance (stochastic
    // transparency, for primary and shadow rays alike).
    unsigned add_quads(std::span<const face> faces, const vec3f* positions, size_t vertex_count,
                       std::span<const float> face_opacity = {});
    // Adds packed faces (packed_faces.h; shared, must outlive the scene) as
    // a user geometry whose hits read like a quad mesh's: the face's index
    // in primID, the quad's u, v and Ng. Returns the geometry id.
    unsigned add_packed(const packed_faces& faces);
    // Adds an instance of a committed scene, placed by a row-major 3x4
    // object-to-world transform (copied). Its geometry id counts like a
    // mesh's; a hit on it reports the id in instID[0] and the prototype's
    // own geometry id and primitive in geomID and primID, with Ng in the
    // prototype's object space. Returns the geometry id.
    unsigned add_instance(const embree_scene& prototype, const std::array<float, 12>& transform);
    // A motion-blur instance: the transform at steps.size() >= 2 equally
    // spaced times of [0, 1], linear between them (a ray's time picks it).
    unsigned add_instance(const embree_scene& prototype, std::span<const std::array<float, 12>> steps);
    // Builds the BVH; throws error on any Embree error. progress, if given,
    // follows Embree's build progress (set_fraction from its build threads).
    void commit(progress_bar* progress = nullptr);
    RTCScene get() const { return scene_; }

private:
    // Commits a new geometry, attaches it (the scene then holds it) and
    // checks the device; its geometry id.
    unsigned attach(RTCGeometry geometry, const char* what);
    embree_device& device_;
    RTCScene scene_ = nullptr;
    unsigned meshes_ = 0;
};

}  // namespace sprune::render_detail
