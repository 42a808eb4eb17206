// Strands drawn by Embree's curves, Kajiya-Kay shaded, with sun shadows (curves.h).
#include "curves.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <set>

#include "embree_scene.h"
#include "render_detail.h"
#include "render_pass.h"
#include "sprune/random.h"
#include "sprune/strands.h"

namespace sprune::render_detail {

namespace {

using clock_type = std::chrono::steady_clock;

double seconds_since(clock_type::time_point start) {
    return std::chrono::duration<double>(clock_type::now() - start).count();
}

// One Embree curve geometry: its control points (x, y, z, radius) and, per
// segment, the index of its first control point; shared with Embree.
struct curve_buffers {
    std::vector<float> points;     // 4 per control point, and 4 of padding
    std::vector<uint32_t> segments;
    std::vector<uint32_t> element_of;  // per segment, its strand's index in the prefix
};

// The uniform cubic B-spline's derivative along t, over p0..p3.
vec3f bspline_tangent(vec3f p0, vec3f p1, vec3f p2, vec3f p3, float t) {
    const float s = 1 - t;
    return p0 * (-0.5f * s * s) + p1 * (1.5f * t * t - 2 * t) + p2 * (-1.5f * t * t + t + 0.5f) + p3 * (0.5f * t * t);
}

struct strand_hit {
    vec3f point, tangent, albedo;
};

// The hit's curve point, tangent and colour from its segment and parameter.
strand_hit hit_of(const curve_buffers& b, const vertex* colours, bool bspline, uint32_t segment, float t) {
    const uint32_t first = b.segments[segment];
    const float* p = &b.points[4 * size_t(first)];
    auto at = [&](int k) { return vec3f{p[4 * k], p[4 * k + 1], p[4 * k + 2]}; };
    strand_hit h;
    if (bspline) {
        h.point = bspline_point(at(0), at(1), at(2), at(3), t);
        h.tangent = bspline_tangent(at(0), at(1), at(2), at(3), t);
        h.albedo = bspline_point(colours[first].color, colours[first + 1].color, colours[first + 2].color,
                                 colours[first + 3].color, t);
    } else {
        h.point = at(0) * (1 - t) + at(1) * t;
        h.tangent = at(1) - at(0);
        h.albedo = colours[first].color * (1 - t) + colours[first + 1].color * t;
    }
    const float len = length(h.tangent);
    h.tangent = len > 0 ? h.tangent * (1 / len) : vec3f{0, 0, 1};
    return h;
}

// Shadow rays carry the strand they leave in their id: a strand does not
// shadow itself (its own curl aside, a strand's width away from its hit).
void skip_own_strand(const RTCFilterFunctionNArguments* args) {
    const auto* b = static_cast<const curve_buffers*>(args->geometryUserPtr);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] == 0) continue;
        const unsigned prim = RTCHitN_primID(args->hit, args->N, i);
        if (b->element_of[prim] == RTCRayN_id(args->ray, args->N, i)) args->valid[i] = 0;
    }
}

RTCGeometryType curve_type(bool bspline, strand_shape shape) {
    if (bspline) return shape == strand_shape::round ? RTC_GEOMETRY_TYPE_ROUND_BSPLINE_CURVE : RTC_GEOMETRY_TYPE_FLAT_BSPLINE_CURVE;
    return shape == strand_shape::round ? RTC_GEOMETRY_TYPE_ROUND_LINEAR_CURVE : RTC_GEOMETRY_TYPE_FLAT_LINEAR_CURVE;
}

}  // namespace

bool scene_has_strands(const render_scene& scene) {
    std::set<std::string> files;
    for (const render_object& o : scene.objects)
        if (files.insert(o.file).second && sprune_reader(o.file).info().has_strands) return true;
    return false;
}

render_result render_strands(const render_scene& scene) {
    if (scene.objects.size() != 1)
        throw error("a scene with strands must hold one object (it has " + std::to_string(scene.objects.size()) + ")");
    const render_object& spec = scene.objects.front();
    const render_settings& settings = scene.settings;
    auto refuse = [&](const std::string& what) { throw error(spec.file + ": strands cannot be drawn " + what + " yet"); };
    if (!settings.tile.empty()) refuse("in a tile");
    if (scene.motion.any() || !spec.motion.empty()) refuse("moving over the shutter");
    if (spec.chunks) refuse("in chunks");
    if (spec.fade == fade_mode::opacity) refuse("with the opacity fade");

    render_result result;
    render_stats& st = result.stats;
    const auto build_start = clock_type::now();
    auto reader = std::make_shared<sprune_reader>(spec.file);
    const file_info& info = reader->info();
    object_plan planned = plan_object(spec, scene, info, pass_kind::image);
    prune_plan plan = planned.plan;
    // Width by 1/u (times the object's factor); the colours untouched here:
    // contrast is corrected on the image, below.
    if (planned.params.area && spec.area_factor != 1)
        for (double& f : plan.type_factor) f *= spec.area_factor;
    const element_prefix prefix = reader->prefix(plan.kept);
    if (planned.params.exact_area) apply_exact_area(plan, info.types, prefix.elements);
    std::vector<vertex> vertices(prefix.vertices.size());
    std::vector<float> widths(prefix.widths.size());
    prune_plan shape = plan;
    shape.alpha = 1;
    prune_vertices(shape, prefix.elements, prefix.vertices, {}, vertices, {});
    prune_widths(plan, prefix.elements, prefix.widths, widths);

    // The control points placed by the object's transform; a width by its
    // (uniform) scale.
    const affine xf{spec.transform};
    const float width_scale = float(xf.scale());
    curve_buffers buffers[2];  // linear, B-spline
    uint64_t strands_drawn = 0;
    for (uint32_t i = 0; i < prefix.elements.size(); ++i) {
        const element_record& e = prefix.elements[i];
        if (!e.strand()) continue;  // polygons of a mixed object are not drawn here
        ++strands_drawn;
        const bool bspline = e.kind == element_kind::bspline;
        curve_buffers& b = buffers[bspline];
        const uint32_t first = uint32_t(b.points.size() / 4);
        for (uint32_t v = e.first_vertex; v < e.first_vertex + e.vertex_count; ++v) {
            const vec3f p = xf.apply(vertices[v].position);
            b.points.insert(b.points.end(), {p.x, p.y, p.z, 0.5f * widths[v] * width_scale});
        }
        if (!bspline) {
            // Embree caps a linear curve's ends with half discs (flat) or
            // half spheres (round) of the end's radius r, which draw pi r^2
            // more than length times width: the ends move in by pi r / 4
            // (at most half their segment), so that the strand draws its
            // area, widened or not.
            auto pull_in = [&](uint32_t end, uint32_t next) {
                float* a = &b.points[4 * size_t(first + end)];
                const float* c = &b.points[4 * size_t(first + next)];
                const vec3f d{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
                const float len = length(d);
                if (!(len > 0)) return;
                const float step = std::min(float(std::numbers::pi / 4) * a[3], 0.5f * len) / len;
                a[0] += d.x * step, a[1] += d.y * step, a[2] += d.z * step;
            };
            pull_in(0, 1);
            pull_in(e.vertex_count - 1, e.vertex_count - 2);
        }
        const uint32_t span = bspline ? 3 : 1;
        for (uint32_t k = 0; k + span < e.vertex_count; ++k) b.segments.push_back(first + k), b.element_of.push_back(i);
    }
    // Each curve buffer's colours, in its own point order.
    std::vector<vertex> colours[2];
    for (const element_record& e : prefix.elements)
        if (e.strand())
            colours[e.kind == element_kind::bspline].insert(colours[e.kind == element_kind::bspline].end(),
                                                            vertices.begin() + e.first_vertex,
                                                            vertices.begin() + e.first_vertex + e.vertex_count);
    vertices = {};

    embree_device device;
    RTCScene rtc = rtcNewScene(device.get());
    struct scene_releaser {
        RTCScene s;
        ~scene_releaser() { rtcReleaseScene(s); }
    } releaser{rtc};
    unsigned geometry_basis[2] = {RTC_INVALID_GEOMETRY_ID, RTC_INVALID_GEOMETRY_ID};
    uint64_t segments = 0;
    for (int basis = 0; basis < 2; ++basis) {
        curve_buffers& b = buffers[basis];
        if (b.segments.empty()) continue;
        const size_t count = b.points.size() / 4;
        b.points.insert(b.points.end(), 4, 0.0f);  // Embree may read 16 bytes past the last point
        RTCGeometry g = rtcNewGeometry(device.get(), curve_type(basis == 1, settings.strands));
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, b.points.data(), 0,
                                   4 * sizeof(float), count);
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT, b.segments.data(), 0,
                                   sizeof(uint32_t), b.segments.size());
        rtcSetGeometryUserData(g, &b);
        rtcSetGeometryOccludedFilterFunction(g, skip_own_strand);
        rtcCommitGeometry(g);
        geometry_basis[basis] = rtcAttachGeometry(rtc, g);
        rtcReleaseGeometry(g);
        segments += b.segments.size();
        st.vertex_bytes += b.points.size() * sizeof(float) + 2 * b.segments.size() * sizeof(uint32_t);
    }
    rtcCommitScene(rtc);
    device.check("building the strands' scene");
    st.build_seconds = seconds_since(build_start);

    // The image: m x m stratified jittered samples a pixel, as the polygon pass.
    const auto render_start = clock_type::now();
    const camera_frame frame(scene.cam, scene.cam.width, scene.cam.height);
    const int m = settings.spp, samples = m * m;
    const float inv_m = 1.0f / float(m), inv_samples = 1.0f / float(samples);
    const vec3f sun_dir = normalize(scene.sun.direction);
    const vec3f miss = settings.background.value_or(vec3f{0, 0, 0});
    image img(scene.cam.width, scene.cam.height);
    img.opaque = settings.background.has_value();
    std::vector<uint64_t> row_rays(size_t(img.height), 0), row_full(size_t(img.height), 0);
    std::vector<double> row_share_squared(size_t(img.height), 0.0);
    const bool lens = scene.cam.lens_radius > 0;
    tbb::parallel_for(tbb::blocked_range<int>(0, img.height), [&](const tbb::blocked_range<int>& range) {
        RTCIntersectContext context;
        std::vector<uint64_t> seen;  // the strands a pixel's samples hit
        seen.reserve(size_t(samples));
        for (int y = range.begin(); y < range.end(); ++y) {
            for (int x = 0; x < img.width; ++x) {
                splitmix64 rng{splitmix64_mix(settings.seed * splitmix64_increment +
                                              splitmix64_mix(uint64_t(y) * uint64_t(img.width) + uint64_t(x)))};
                vec3f sum{};
                int hits = 0;
                seen.clear();
                for (int j = 0; j < m; ++j)
                    for (int i = 0; i < m; ++i) {
                        const float px = float(x) + (float(i) + rng.next_float()) * inv_m;
                        const float py = float(y) + (float(j) + rng.next_float()) * inv_m;
                        float lx = 0, ly = 0;
                        if (lens) {
                            // A uniform point of the unit disc (rejection), from the same generator.
                            do lx = 2 * rng.next_float() - 1, ly = 2 * rng.next_float() - 1;
                            while (lx * lx + ly * ly > 1);
                        }
                        vec3f org, dir;
                        frame.ray(px, py, lx, ly, org, dir);
                        RTCRayHit rh;
                        rh.ray.org_x = org.x, rh.ray.org_y = org.y, rh.ray.org_z = org.z;
                        rh.ray.dir_x = dir.x, rh.ray.dir_y = dir.y, rh.ray.dir_z = dir.z;
                        rh.ray.tnear = 0;
                        rh.ray.tfar = INFINITY;
                        rh.ray.time = 0;
                        rh.ray.mask = ~0u;
                        rh.ray.id = 0;
                        rh.ray.flags = 0;
                        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
                        rtcInitIntersectContext(&context);
                        rtcIntersect1(rtc, &context, &rh);
                        ++row_rays[size_t(y)];
                        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
                            sum = sum + miss;
                            continue;
                        }
                        ++hits;
                        const int basis = rh.hit.geomID == geometry_basis[1] ? 1 : 0;
                        const strand_hit h = hit_of(buffers[basis], colours[basis].data(), basis == 1, rh.hit.primID, rh.hit.u);
                        seen.push_back(buffers[basis].element_of[rh.hit.primID]);
                        // Kajiya-Kay: the fibre lit by its sine to the light, its
                        // highlight on the cone of reflections around the tangent.
                        const vec3f eye = dir * -1.0f;
                        const float cos_l = dot(h.tangent, sun_dir), cos_e = dot(h.tangent, eye);
                        const float sin_l = std::sqrt(std::max(0.0f, 1 - cos_l * cos_l));
                        const float sin_e = std::sqrt(std::max(0.0f, 1 - cos_e * cos_e));
                        const float highlight =
                            strand_specular * std::pow(std::max(0.0f, sin_l * sin_e - cos_l * cos_e), strand_shininess);
                        // The shadow ray leaves from the hit; its own strand does not stop it
                        // (skip_own_strand), every other one does.
                        const vec3f p = org + dir * rh.ray.tfar;
                        RTCRay shadow;
                        shadow.org_x = p.x, shadow.org_y = p.y, shadow.org_z = p.z;
                        shadow.dir_x = sun_dir.x, shadow.dir_y = sun_dir.y, shadow.dir_z = sun_dir.z;
                        shadow.tnear = 0;
                        shadow.tfar = INFINITY;
                        shadow.time = 0;
                        shadow.mask = ~0u;
                        shadow.id = buffers[basis].element_of[rh.hit.primID];
                        shadow.flags = 0;
                        rtcInitIntersectContext(&context);
                        rtcOccluded1(rtc, &context, &shadow);
                        ++row_rays[size_t(y)];
                        const bool lit = shadow.tfar >= 0;
                        vec3f light = scene.sky;
                        if (lit) light = light + scene.sun.color * sin_l;
                        vec3f c = mul(h.albedo, light);
                        if (lit) c = c + scene.sun.color * highlight;
                        sum = sum + c;
                    }
                if (hits == samples) {
                    // A covered pixel's sum of squared shares of its strands.
                    std::sort(seen.begin(), seen.end());
                    double squares = 0;
                    for (size_t a = 0, b = 0; a < seen.size(); a = b) {
                        while (b < seen.size() && seen[b] == seen[a]) ++b;
                        const double share = double(b - a) * inv_samples;
                        squares += share * share;
                    }
                    row_share_squared[size_t(y)] += squares;
                    ++row_full[size_t(y)];
                }
                float* out = img.pixel(x, y);
                out[0] = sum.x * inv_samples;
                out[1] = sum.y * inv_samples;
                out[2] = sum.z * inv_samples;
                out[3] = float(hits) * inv_samples;
            }
        }
    });
    device.check("rendering the strands");

    // Contrast, measured in this very pass. A covered pixel whose samples
    // hit strands with shares w_i holds about 1 / sum(w_i^2) of them
    // (pooled over the covered pixels: k_seen). Among N samples that is
    // 1 / (1 / k + 1 / N) for k strands seen whole: k = 1 / (1 / k_seen - 1 / N).
    // Unpruned, strands 1/s_max as wide, a pixel would see s_max k of them;
    // the pixel variance is (1 / k + 1 / N) times the strands', so
    //   alpha^2 = (1 / (s_max k) + 1 / N) / (1 / k + 1 / N),
    // applied about the image's local mean hit colour, as for a lone
    // calibrated polygon object (the shading's variance is pruning's too,
    // not only the albedo's). A forced alpha is applied the same way.
    uint64_t full = 0;
    double share_squared = 0;
    for (size_t y = 0; y < row_full.size(); ++y) full += row_full[y], share_squared += row_share_squared[y];
    const double k_seen = full > 0 ? double(full) / share_squared : 0;
    double alpha = 1;
    if (planned.params.contrast && !planned.unpruned && plan.region.u < 1) {
        if (spec.alpha > 0) {
            alpha = std::min(1.0, spec.alpha);
        } else if (full > 0) {
            const double inv_n = double(inv_samples), inv_k = std::max(0.0, 1 / k_seen - inv_n);
            const double s_max = planned.params.area ? plan.region.s_max : 1;
            alpha = std::sqrt(std::min(1.0, (inv_k / s_max + inv_n) / (inv_k + inv_n)));
        }
    }
    if (alpha < 1) contrast_about_local_mean(img, alpha, miss);
    result.img = std::move(img);
    st.render_seconds = seconds_since(render_start);
    for (uint64_t r : row_rays) st.rays += r;
    st.rays_per_second = st.render_seconds > 0 ? double(st.rays) / st.render_seconds : 0;
    st.embree_bytes = uint64_t(std::max<int64_t>(0, device.bytes_peak()));
    st.embree_bytes_current = uint64_t(std::max<int64_t>(0, device.bytes_current()));
    st.peak_rss_bytes = peak_rss_bytes();
    st.mapped_bytes = prefix_bytes(info, prefix.elements.size(), prefix.faces.size(), prefix.vertices.size());
    st.spp = m, st.width = scene.cam.width, st.height = scene.cam.height;

    object_render_stats o;
    o.file = spec.file;
    o.elements_total = info.element_count;
    o.elements_loaded = strands_drawn;
    o.segments = segments;
    o.u = plan.region.u;
    o.alpha = alpha;
    o.effective_k = k_seen, o.pooled_k = k_seen, o.counted_pixels = full;
    o.k = planned.asked.k, o.k1 = planned.asked.k1, o.z = planned.asked.z, o.kmax = planned.params.kmax;
    o.distance = planned.distance;
    o.coc_px = planned.blur.coc_px, o.footprint_px = planned.footprint_px, o.z_screen = planned.blur.screen_z;
    o.u_screen = planned.u_screen, o.u_defocus = planned.u_defocus, o.u_motion = planned.u_motion;
    o.calibration = planned.unpruned || plan.region.u >= 1 ? "none" : "measured";
    st.elements_total = o.elements_total;
    st.elements_loaded = o.elements_loaded;
    st.segments = segments;
    st.elements_stored = o.elements_loaded;
    st.objects.push_back(std::move(o));
    return result;
}

}  // namespace sprune::render_detail
