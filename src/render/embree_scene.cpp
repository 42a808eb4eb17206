// The Embree device and scenes: error callback, memory monitor, shared buffers.
#include "embree_scene.h"

#include "packed_faces.h"
#include "sprune/common.h"

namespace sprune::render_detail {

namespace {
const char* error_name(RTCError code) {
    switch (code) {
        case RTC_ERROR_NONE: return "no error";
        case RTC_ERROR_UNKNOWN: return "unknown error";
        case RTC_ERROR_INVALID_ARGUMENT: return "invalid argument";
        case RTC_ERROR_INVALID_OPERATION: return "invalid operation";
        case RTC_ERROR_OUT_OF_MEMORY: return "out of memory";
        case RTC_ERROR_UNSUPPORTED_CPU: return "unsupported CPU";
        case RTC_ERROR_CANCELLED: return "cancelled";
    }
    return "error";
}
}  // namespace

embree_device::embree_device() {
    device_ = rtcNewDevice(nullptr);
    if (!device_) throw error(std::string("embree: cannot create device: ") + error_name(rtcGetDeviceError(nullptr)));
    // Installed before anything else is asked of the device, so that every
    // later failure reaches on_error; the callback only records (it is called
    // from Embree's C frames and must not throw through them).
    rtcSetDeviceErrorFunction(device_, &embree_device::on_error, this);
    rtcSetDeviceMemoryMonitorFunction(device_, &embree_device::on_memory, this);
}

embree_device::~embree_device() {
    if (device_) rtcReleaseDevice(device_);
}

void embree_device::on_error(void* self, RTCError code, const char* message) {
    auto* d = static_cast<embree_device*>(self);
    std::lock_guard<std::mutex> lock(d->mutex_);
    if (d->first_error_.empty())
        d->first_error_ = std::string(error_name(code)) + (message && *message ? std::string(": ") + message : "");
}

bool embree_device::on_memory(void* self, ssize_t bytes, bool /*post*/) {
    // Embree reports allocations as positive and frees as negative byte counts.
    auto* d = static_cast<embree_device*>(self);
    int64_t now = d->current_.fetch_add(int64_t(bytes)) + int64_t(bytes);
    int64_t peak = d->peak_.load();
    while (now > peak && !d->peak_.compare_exchange_weak(peak, now)) {
    }
    return true;  // never refuse: the budget is checked before building (render.cpp)
}

void embree_device::check(const char* what) {
    RTCError code = rtcGetDeviceError(device_);
    std::string recorded;
    {
        std::lock_guard<std::mutex> lock(mutex_);
        recorded.swap(first_error_);
    }
    if (recorded.empty() && code != RTC_ERROR_NONE) recorded = error_name(code);
    if (!recorded.empty()) throw error(std::string("embree: ") + what + ": " + recorded);
}

embree_scene::embree_scene(embree_device& device, bool compact) : device_(device) {
    scene_ = rtcNewScene(device.get());
    device.check("cannot create scene");
    rtcSetSceneFlags(scene_, compact ? RTC_SCENE_FLAG_COMPACT : RTC_SCENE_FLAG_NONE);
}

embree_scene::~embree_scene() {
    if (scene_) rtcReleaseScene(scene_);
}

namespace {
// Asks keep(lane, prim, inst, geom, o) of each candidate hit on a face of
// opacity o < 1 (a fading face) and rejects those it does not keep; a
// rejected hit leaves the ray as it was. Opaque faces' hits stand.
template <class Keep>
void filter_fading(const RTCFilterFunctionNArguments* args, Keep keep) {
    const float* opacity = static_cast<const float*>(args->geometryUserPtr);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        const unsigned prim = RTCHitN_primID(args->hit, args->N, i);
        if (opacity[prim] >= 1) continue;
        const unsigned inst = RTCHitN_instID(args->hit, args->N, i, 0), geom = RTCHitN_geomID(args->hit, args->N, i);
        if (!keep(i, prim, inst, geom, opacity[prim])) args->valid[i] = 0;
    }
}

// A camera ray meeting a fading face: gathered (camera_context's composite;
// Embree gives the candidate hit's distance as the ray's tfar) or kept by a
// draw (opacity_keeps).
void opacity_intersect_filter(const RTCFilterFunctionNArguments* args) {
    auto* camera = reinterpret_cast<camera_context*>(args->context);
    filter_fading(args, [&](unsigned i, unsigned prim, unsigned inst, unsigned geom, float o) {
        if (!camera->composite) return opacity_keeps(o, RTCRayN_id(args->ray, args->N, i), prim, inst, geom);
        const float t = RTCRayN_tfar(args->ray, args->N, i);
        if (camera->through_before(t) < camera_context::cut_below) return true;  // taken as opaque
        return !camera->gather({t, RTCHitN_u(args->hit, args->N, i), RTCHitN_v(args->hit, args->N, i),
                                RTCHitN_Ng_x(args->hit, args->N, i), RTCHitN_Ng_y(args->hit, args->N, i),
                                RTCHitN_Ng_z(args->hit, args->N, i), prim, geom, inst, o});
    });
}

// A shadow ray meeting a fading face: attenuated by it (shadow_context's
// composite) or blocked by a draw.
void opacity_occluded_filter(const RTCFilterFunctionNArguments* args) {
    auto* shadow = reinterpret_cast<shadow_context*>(args->context);
    filter_fading(args, [&](unsigned i, unsigned prim, unsigned inst, unsigned geom, float o) {
        return shadow->composite ? !shadow->pass_through(o, prim, geom, inst)
                                 : opacity_keeps(o, RTCRayN_id(args->ray, args->N, i), prim, inst, geom);
    });
}
}  // namespace

unsigned embree_scene::add_quads(std::span<const face> faces, const vec3f* positions, size_t vertex_count,
                                 std::span<const float> face_opacity) {
    // An object with nothing kept is an empty mesh (its id stays its index);
    // Embree wants a buffer even for zero items.
    static const face no_face{};
    static const vec3f no_position[2]{};
    if (faces.empty()) {
        faces = std::span<const face>(&no_face, size_t(0));
        positions = no_position;
        vertex_count = 0;
    }
    RTCGeometry geometry = rtcNewGeometry(device_.get(), RTC_GEOMETRY_TYPE_QUAD);
    // The faces are the file's own (mapped, read-only; Embree only reads
    // them); the positions are the renderer's pruned copy.
    rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT4, faces.data(), 0,
                               sizeof(face), faces.size());
    rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, positions, 0,
                               sizeof(vec3f), vertex_count);
    if (!faces.empty() && face_opacity.size() == faces.size()) {
        rtcSetGeometryUserData(geometry, const_cast<float*>(face_opacity.data()));
        rtcSetGeometryIntersectFilterFunction(geometry, &opacity_intersect_filter);
        rtcSetGeometryOccludedFilterFunction(geometry, &opacity_occluded_filter);
    }
    return attach(geometry, "cannot create quad mesh");
}

unsigned embree_scene::attach(RTCGeometry geometry, const char* what) {
    rtcCommitGeometry(geometry);
    unsigned id = rtcAttachGeometry(scene_, geometry);
    rtcReleaseGeometry(geometry);  // the scene holds it
    device_.check(what);
    ++meshes_;
    return id;
}

unsigned embree_scene::add_packed(const packed_faces& faces) {
    RTCGeometry geometry = rtcNewGeometry(device_.get(), RTC_GEOMETRY_TYPE_USER);
    rtcSetGeometryUserPrimitiveCount(geometry, faces.cluster_count());
    rtcSetGeometryUserData(geometry, const_cast<packed_faces*>(&faces));
    rtcSetGeometryBoundsFunction(geometry, &packed_bounds, nullptr);
    rtcSetGeometryIntersectFunction(geometry, &packed_intersect);
    rtcSetGeometryOccludedFunction(geometry, &packed_occluded);
    return attach(geometry, "cannot create packed faces");
}

unsigned embree_scene::add_instance(const embree_scene& prototype, const std::array<float, 12>& transform) {
    return add_instance(prototype, std::span<const std::array<float, 12>>(&transform, 1));
}

unsigned embree_scene::add_instance(const embree_scene& prototype, std::span<const std::array<float, 12>> steps) {
    RTCGeometry geometry = rtcNewGeometry(device_.get(), RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(geometry, prototype.get());
    rtcSetGeometryTimeStepCount(geometry, unsigned(steps.size()));
    for (size_t step = 0; step < steps.size(); ++step)
        rtcSetGeometryTransform(geometry, unsigned(step), RTC_FORMAT_FLOAT3X4_ROW_MAJOR, steps[step].data());
    return attach(geometry, "cannot create instance");
}

namespace {
// Called from Embree's build threads, through its C frames: must not throw
// (set_fraction is noexcept). Never cancels the build.
bool on_build_progress(void* bar, double fraction) noexcept {
    static_cast<progress_bar*>(bar)->set_fraction(fraction);
    return true;
}
}  // namespace

void embree_scene::commit(progress_bar* progress) {
    if (progress) rtcSetSceneProgressMonitorFunction(scene_, &on_build_progress, progress);
    rtcCommitScene(scene_);
    if (progress) rtcSetSceneProgressMonitorFunction(scene_, nullptr, nullptr);
    device_.check("cannot build the scene");
}

}  // namespace sprune::render_detail
