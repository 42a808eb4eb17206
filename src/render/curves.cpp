// Strands drawn by Embree's curves, Kajiya-Kay shaded, with sun shadows (curves.h).
#include "curves.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <set>

#include "calibration.h"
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

// The uniform cubic B-spline's derivative along t, over p0..p3.
vec3f bspline_tangent(vec3f p0, vec3f p1, vec3f p2, vec3f p3, float t) {
    const float s = 1 - t;
    return p0 * (-0.5f * s * s) + p1 * (1.5f * t * t - 2 * t) + p2 * (-1.5f * t * t + t + 0.5f) + p3 * (0.5f * t * t);
}

// The opacity fade's draw for candidate hit i (curve_buffers::opacity):
// whether the ray keeps it.
bool keeps_fading_hit(const RTCFilterFunctionNArguments* args, const curve_buffers& b, unsigned i, unsigned prim) {
    const auto* context = reinterpret_cast<const strand_ray_context*>(args->context);
    return opacity_keeps(b.opacity[prim], context->sample, b.element_of[prim], RTCHitN_instID(args->hit, args->N, i, 0),
                         RTCHitN_geomID(args->hit, args->N, i));
}

// Shadow rays carry the strand they leave in their id: a strand does not
// shadow itself (its own curl aside, a strand's width away from its hit).
// Through instances, the strand of the same index in another instance does.
// A fading strand (the opacity fade) stops it by a draw.
void skip_own_strand(const RTCFilterFunctionNArguments* args) {
    const auto* b = static_cast<const curve_buffers*>(args->geometryUserPtr);
    const unsigned own = b->instanced ? reinterpret_cast<const strand_ray_context*>(args->context)->instance : 0;
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] == 0) continue;
        const unsigned prim = RTCHitN_primID(args->hit, args->N, i);
        if (b->element_of[prim] == RTCRayN_id(args->ray, args->N, i) &&
            (!b->instanced || RTCHitN_instID(args->hit, args->N, i, 0) == own))
            args->valid[i] = 0;
        else if (!b->opacity.empty() && !keeps_fading_hit(args, *b, i, prim))
            args->valid[i] = 0;
    }
}

// A camera ray meeting a fading strand keeps it by a draw.
void draw_fading_strand(const RTCFilterFunctionNArguments* args) {
    const auto* b = static_cast<const curve_buffers*>(args->geometryUserPtr);
    for (unsigned i = 0; i < args->N; ++i)
        if (args->valid[i] != 0 && !keeps_fading_hit(args, *b, i, RTCHitN_primID(args->hit, args->N, i)))
            args->valid[i] = 0;
}

// Whether the linear part is a rotation (or reflection) times one scale,
// to 2%: its columns' lengths within 2% of each other and the cosines
// between them under 0.02. A keyframe blend of rotations (transforms are
// blended entry by entry, which shrinks the turning plane by the cosine of
// half the turn) stays within it up to about 20 degrees between keys.
bool uniform_scale(const affine& xf) {
    const vec3f c[3] = {{xf.m[0], xf.m[4], xf.m[8]}, {xf.m[1], xf.m[5], xf.m[9]}, {xf.m[2], xf.m[6], xf.m[10]}};
    const double l[3] = {length(c[0]), length(c[1]), length(c[2])};
    const double lo = std::min({l[0], l[1], l[2]}), hi = std::max({l[0], l[1], l[2]});
    if (!(lo > 0) || hi > 1.02 * lo) return false;
    for (int a = 0; a < 3; ++a)
        for (int b = a + 1; b < 3; ++b)
            if (std::fabs(double(dot(c[a], c[b]))) > 0.02 * l[a] * l[b]) return false;
    return true;
}

RTCGeometryType curve_type(bool bspline, strand_shape shape) {
    if (bspline) return shape == strand_shape::round ? RTC_GEOMETRY_TYPE_ROUND_BSPLINE_CURVE : RTC_GEOMETRY_TYPE_FLAT_BSPLINE_CURVE;
    return shape == strand_shape::round ? RTC_GEOMETRY_TYPE_ROUND_LINEAR_CURVE : RTC_GEOMETRY_TYPE_FLAT_LINEAR_CURVE;
}

}  // namespace

strand_geometry::~strand_geometry() {
    if (scene) rtcReleaseScene(scene);
}

strand_hit strand_geometry::hit(unsigned geom_id, unsigned prim, float t) const {
    const int basis = basis_of(geom_id);
    const curve_buffers& b = buffers[basis];
    const vertex* c = colours[basis].data();
    const uint32_t first = b.segments[prim];
    const float* p = &b.points[4 * size_t(first)];
    auto at = [&](int k) { return vec3f{p[4 * k], p[4 * k + 1], p[4 * k + 2]}; };
    strand_hit h;
    if (basis == 1) {
        h.point = bspline_point(at(0), at(1), at(2), at(3), t);
        h.tangent = bspline_tangent(at(0), at(1), at(2), at(3), t);
        h.albedo = bspline_point(c[first].color, c[first + 1].color, c[first + 2].color, c[first + 3].color, t);
    } else {
        h.point = at(0) * (1 - t) + at(1) * t;
        h.tangent = at(1) - at(0);
        h.albedo = c[first].color * (1 - t) + c[first + 1].color * t;
    }
    const float len = length(h.tangent);
    h.tangent = len > 0 ? h.tangent * (1 / len) : vec3f{0, 0, 1};
    return h;
}

std::unique_ptr<strand_geometry> build_strands(embree_device& device, std::shared_ptr<sprune_reader> reader,
                                               prune_plan plan, bool exact_area, double area_factor,
                                               const affine& xf, strand_shape shape, fade_mode fade,
                                               const strand_chunking* chunking) {
    auto out = std::make_unique<strand_geometry>();
    strand_geometry& sg = *out;
    sg.reader = std::move(reader);
    const file_info& info = sg.reader->info();
    sg.prefix = sg.reader->prefix(plan.kept);
    const element_prefix& prefix = sg.prefix;
    std::vector<vertex> vertices;
    std::vector<float> widths(prefix.widths.size());
    std::vector<uint32_t> order;   // the kept elements to draw, by prefix index (chunks: chunk by chunk)
    std::vector<float> opacity;    // per prefix element, where any fades
    if (!chunking) {
        if (exact_area) apply_exact_area(plan, info.types, prefix.elements);
        if (area_factor != 1)
            for (double& f : plan.type_factor) f *= area_factor;
        vertices.resize(prefix.vertices.size());
        prune_plan placed = plan;
        placed.alpha = 1;
        prune_vertices(placed, prefix.elements, prefix.vertices, {}, vertices, {});
        prune_widths(faded_shape(plan, fade), prefix.elements, prefix.widths, widths);
        order.resize(prefix.elements.size());
        for (uint32_t i = 0; i < order.size(); ++i) order[i] = i;
        if (fades_by_opacity(plan, fade)) {
            opacity.resize(prefix.elements.size());
            for (uint32_t i = 0; i < opacity.size(); ++i) opacity[i] = float(element_opacity(plan, i));
        }
    } else {
        // Chunk by chunk (sprune/chunks.h): each chunk keeps its strands of
        // rank below its own plan's kept count, widened by that plan's s of
        // their rank, its alpha theirs (chunks fade by area only: render()
        // refuses the opacity fade). The points and colours are the file's.
        chunk_layout layout = form_chunks(info, prefix, chunking->view, chunking->params, {});
        vertices.assign(prefix.vertices.begin(), prefix.vertices.end());
        sg.alpha_of.assign(prefix.elements.size(), 1.0f);
        sg.chunk_u_min = layout.chunks.empty() ? 1 : INFINITY, sg.chunk_u_max = layout.chunks.empty() ? 1 : 0;
        for (chunk& c : layout.chunks) {
            if (chunking->params.area && chunking->area_factor != 1)
                for (double& f : c.plan.type_factor) f *= chunking->area_factor;
            if (chunking->params.contrast) c.plan.alpha = chunking->alpha > 0 ? std::min(1.0, chunking->alpha) : c.plan.alpha;
            sg.chunk_u_min = std::min(sg.chunk_u_min, c.plan.region.u), sg.chunk_u_max = std::max(sg.chunk_u_max, c.plan.region.u);
            for (uint64_t m = c.first_member; m < c.first_member + c.kept; ++m) {
                const uint32_t rank = layout.members[m];
                const element_record& e = prefix.elements[rank];
                const float s = e.strand() ? float(element_scale(c.plan, rank, e.type)) : 1.0f;
                for (uint32_t v = e.first_vertex; v < e.first_vertex + e.vertex_count; ++v) widths[v] = prefix.widths[v] * s;
                sg.alpha_of[rank] = float(chunking->params.contrast ? c.plan.alpha : 1.0);
                order.push_back(rank);
            }
        }
        sg.chunks = layout.chunks.size();
    }

    // The control points placed by the transform; a width by its (uniform) scale.
    const float width_scale = float(xf.scale());
    for (const uint32_t i : order) {
        const element_record& e = prefix.elements[i];
        if (!e.strand()) continue;  // polygons of a mixed object are not drawn here
        ++sg.strands;
        const bool bspline = e.kind == element_kind::bspline;
        curve_buffers& b = sg.buffers[bspline];
        const uint32_t first = uint32_t(b.points.size() / 4);
        for (uint32_t v = e.first_vertex; v < e.first_vertex + e.vertex_count; ++v) {
            const vec3f p = xf.apply(vertices[v].position);
            const float r = 0.5f * widths[v] * width_scale;
            b.points.insert(b.points.end(), {p.x, p.y, p.z, r});
            sg.bounds.add(p - vec3f{r, r, r});
            sg.bounds.add(p + vec3f{r, r, r});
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
        if (!opacity.empty()) b.opacity.resize(b.segments.size(), opacity[i]);
        sg.colours[bspline].insert(sg.colours[bspline].end(), vertices.begin() + e.first_vertex,
                                   vertices.begin() + e.first_vertex + e.vertex_count);
    }
    vertices = {};

    sg.scene = rtcNewScene(device.get());
    for (int basis = 0; basis < 2; ++basis) {
        curve_buffers& b = sg.buffers[basis];
        if (b.segments.empty()) continue;
        const size_t count = b.points.size() / 4;
        b.points.insert(b.points.end(), 4, 0.0f);  // Embree may read 16 bytes past the last point
        RTCGeometry g = rtcNewGeometry(device.get(), curve_type(basis == 1, shape));
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, b.points.data(), 0,
                                   4 * sizeof(float), count);
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT, b.segments.data(), 0,
                                   sizeof(uint32_t), b.segments.size());
        rtcSetGeometryUserData(g, &b);
        rtcSetGeometryOccludedFilterFunction(g, skip_own_strand);
        if (!b.opacity.empty()) rtcSetGeometryIntersectFilterFunction(g, draw_fading_strand);
        rtcCommitGeometry(g);
        sg.geometry_id[basis] = rtcAttachGeometry(sg.scene, g);
        rtcReleaseGeometry(g);
        sg.segments += b.segments.size();
        sg.vertex_bytes += b.points.size() * sizeof(float) + 2 * b.segments.size() * sizeof(uint32_t);
    }
    rtcCommitScene(sg.scene);
    return out;
}

bool scene_has_strands(const render_scene& scene) {
    std::set<std::string> files;
    for (const render_object& o : scene.objects)
        if (files.insert(o.file).second && sprune_reader(o.file).info().has_strands) return true;
    return false;
}

namespace {

// What a hit needs of the object it hit.
struct drawn_object {
    const strand_geometry* geometry = nullptr;  // its own, or its prototype's
    bool prototype = false;                     // geometry in object space: tangents moved by to_world
    affine to_world;
    std::vector<std::array<float, 12>> motion;  // moving: its transforms over the shutter (object space geometry)
    bool table = false;
    table_means means;
    std::vector<vec3f> shift;  // per type: m_u - m_p (0 where the table's views never saw it)
    double alpha = 1;
    double area_factor = 1;  // the table's (visible area)
};

}  // namespace

render_result render_strands(const render_scene& scene) {
    const render_settings& settings = scene.settings;
    header_cache headers;
    for (const render_object& spec : scene.objects) {
        auto refuse = [&](const std::string& what) { throw error(spec.file + ": strands cannot be drawn " + what + " yet"); };
        if (!headers.get(spec.file).has_strands)
            throw error(spec.file + ": a polygon object cannot share a scene with strand objects yet");
        if (spec.variation.any()) refuse("varied (bend and jitter)");
        // A flattened object's widths take the transform's one scale; an
        // instance's curves would be stretched by Embree: the same only
        // under a uniform scale.
        if (!uniform_scale(affine{spec.transform})) refuse("under a non-uniform scale");
        for (const auto& step : spec.motion)
            if (!uniform_scale(affine{step})) refuse("under a non-uniform scale");
    }

    render_result result;
    render_stats& st = result.stats;
    const auto build_start = clock_type::now();
    // Laid out as polygon objects are: prototypes shared per u level by the
    // objects instanced, the others flattened. No strand object needs the
    // polygon pass's unpruned pre-pass (without a table its alpha is the
    // formula's and its widths 1/u's): laid out as an object that asks for
    // neither shaded contrast nor visible area, it is instanced where it
    // shares its file. A tile's pass loads only the objects its pixels can
    // show (cull_for_tile: a strand reaches half its widened width past its
    // points).
    render_scene laid_out = scene;
    for (render_object& o : laid_out.objects)
        if (needs_calibration(o)) {
            if (o.contrast == contrast_mode::shaded) o.contrast = contrast_mode::albedo;
            o.visible_area = false;
        }
    const pass_layout layout = layout_pass(laid_out, pass_kind::image, headers);
    const size_t count = scene.objects.size();
    // One object, not instanced: its own scene is the scene; and unless
    // chunked, its alpha is measured in the image's pass (lone).
    const bool direct = count == 1 && layout.objects[0].prototype < 0 && scene.objects[0].motion.empty();
    const bool lone = count == 1 && layout.objects[0].prototype < 0 &&
                      !(scene.objects[0].chunks && !layout.objects[0].planned.unpruned);
    if (lone && !settings.tile.empty()) {
        // Its alpha would be measured over the tile's pixels, not the frame's.
        const render_object& spec = scene.objects[0];
        const object_plan& planned = layout.objects[0].planned;
        if (planned.params.contrast && !planned.unpruned && planned.plan.region.u < 1 && !(spec.alpha > 0) &&
            !planned.table)
            throw error(spec.file + ": strands cannot be drawn in a tile with the alpha measured in the frame's own "
                                    "pass: give the object an alpha, or calibrate the file (sprune calibrate)");
    }
    embree_device device;
    std::vector<std::unique_ptr<strand_geometry>> built;  // the prototypes, then the flattened objects
    for (const prototype_spec& proto : layout.prototypes) {
        const object_plan& first = layout.objects[proto.first_object].planned;
        built.push_back(build_strands(device, headers.reader(proto.file), proto.plan, first.params.exact_area,
                                      first.params.area ? proto.area_factor : 1.0, affine{}, settings.strands,
                                      scene.objects[proto.first_object].fade));
    }
    std::vector<drawn_object> drawn(count);
    for (size_t i = 0; i < count; ++i) {
        const render_object& spec = scene.objects[i];
        const object_layout& ol = layout.objects[i];
        const object_plan& planned = ol.planned;
        drawn_object& d = drawn[i];
        // The file's calibration table, where the scene takes it: the widths by
        // its further area factor (the coverage the widened strands lose to
        // overlap), and each hit's shaded colour moved by m_u - m_p, the
        // unpruned and pruned mean shaded colours of its type the table gives
        // for this view, sky and sun (build_pass.cpp does the same for polygons).
        d.table = planned.table && !planned.unpruned && planned.plan.region.u < 1;
        const calibration_lookup& look = planned.lookup;
        if (d.table && spec.contrast == contrast_mode::shaded) {
            d.means = shaded_means(look, scene.sky, scene.sun.color);
            for (size_t t = 0; t < d.means.unpruned.size(); ++t)
                d.shift.push_back(d.means.known[t] ? d.means.unpruned[t] - d.means.pruned[t] : vec3f{0, 0, 0});
        }
        d.area_factor = d.table && spec.visible_area ? look.area_factor : 1.0;
        if (ol.prototype >= 0) {
            // The prototype's widths carry its level's mean area factor (layout_pass).
            d.geometry = built[size_t(ol.prototype)].get();
            d.prototype = true;
            d.to_world = affine{spec.transform};
            d.motion = spec.motion;
            d.alpha = ol.alpha;
            if (d.table && spec.visible_area) d.area_factor = mean_area_factor(*planned.table, planned.plan.region.u);
            continue;
        }
        // Width by 1/u (times the object's factor, and the table's); the colours
        // untouched here: contrast is corrected on the image, below.
        const double factor = spec.area_factor * d.area_factor;
        const strand_chunking chunking{chunk_view_of(spec, scene), planned.params, spec.area_factor, spec.alpha};
        const bool chunked = spec.chunks && !planned.unpruned;
        // A moving object stays in its own space: its motion-blur instance places it.
        d.motion = spec.motion;
        built.push_back(build_strands(device, headers.reader(spec.file), planned.plan, planned.params.exact_area,
                                      planned.params.area ? factor : 1.0,
                                      d.motion.empty() ? affine{spec.transform} : affine{}, settings.strands, spec.fade,
                                      chunked ? &chunking : nullptr));
        d.geometry = built.back().get();
        if (chunked) continue;  // each strand takes its chunk's alpha (alpha_of)
        if (planned.params.contrast && !planned.unpruned && planned.plan.region.u < 1)
            d.alpha = spec.alpha > 0 ? std::min(1.0, spec.alpha) : d.table ? look.alpha : planned.plan.alpha;
    }
    device.check("building the strands' scene");
    // Several objects (or a moving one): each an instance (its prototype
    // under its transform, its own placed geometry under the identity, or a
    // moving object's under its transforms over the shutter, linear between
    // them as motion_transform) in one top-level scene.
    RTCScene top = nullptr;
    std::vector<uint32_t> object_of_instance;
    if (!direct) {
        for (auto& g : built)
            for (curve_buffers& b : g->buffers) b.instanced = true;
        top = rtcNewScene(device.get());
        for (size_t i = 0; i < count; ++i) {
            const std::vector<std::array<float, 12>> steps =
                !drawn[i].motion.empty() ? drawn[i].motion
                                         : std::vector{(drawn[i].prototype ? drawn[i].to_world : affine{}).m};
            RTCGeometry g = rtcNewGeometry(device.get(), RTC_GEOMETRY_TYPE_INSTANCE);
            rtcSetGeometryInstancedScene(g, drawn[i].geometry->scene);
            rtcSetGeometryTimeStepCount(g, unsigned(steps.size()));
            for (size_t step = 0; step < steps.size(); ++step)
                rtcSetGeometryTransform(g, unsigned(step), RTC_FORMAT_FLOAT3X4_ROW_MAJOR, steps[step].data());
            rtcCommitGeometry(g);
            const unsigned id = rtcAttachGeometry(top, g);
            rtcReleaseGeometry(g);
            if (object_of_instance.size() <= id) object_of_instance.resize(size_t(id) + 1, 0);
            object_of_instance[id] = uint32_t(i);
        }
        rtcCommitScene(top);
        device.check("building the strands' instances");
    }
    struct top_scene {
        RTCScene scene;
        ~top_scene() {
            if (scene) rtcReleaseScene(scene);
        }
    } top_owner{top};
    const RTCScene rtc = direct ? built.front()->scene : top;
    uint64_t segments = 0, stored = 0;
    for (const auto& g : built) segments += g->segments, stored += g->strands, st.vertex_bytes += g->vertex_bytes;
    st.build_seconds = seconds_since(build_start);

    // The image: m x m stratified jittered samples a pixel, as the polygon pass.
    const auto render_start = clock_type::now();
    const camera_frame frame(scene.cam, scene.cam.width, scene.cam.height);
    const int m = settings.spp, samples = m * m;
    const float inv_m = 1.0f / float(m), inv_samples = 1.0f / float(samples);
    const vec3f sun_dir = normalize(scene.sun.direction);
    const vec3f miss = settings.background.value_or(vec3f{0, 0, 0});
    // A tile: its pixels and the local mean's reach around them, each
    // pixel's samples seeded by its index in the whole frame, as the frame's.
    const int frame_width = scene.cam.width;
    const pixel_rect shot = tile_shot(settings.tile, scene.cam.width, scene.cam.height, contrast_radius);
    image img(shot.width, shot.height);
    img.opaque = settings.background.has_value();
    // Several objects of different alpha: each pixel's, the mean over its hits.
    const bool pixel_alpha = !lone && std::any_of(drawn.begin(), drawn.end(), [](const drawn_object& d) {
        return d.alpha < 1 || std::any_of(d.geometry->alpha_of.begin(), d.geometry->alpha_of.end(),
                                          [](float a) { return a < 1; });
    });
    std::vector<float> alpha_of_pixel(pixel_alpha ? size_t(img.width) * size_t(img.height) : 0, 1.0f);
    std::vector<uint64_t> row_rays(size_t(img.height), 0), row_full(size_t(img.height), 0);
    std::vector<double> row_share_squared(size_t(img.height), 0.0);
    const bool lens = scene.cam.lens_radius > 0;
    // Rays carry times where anything moves over the shutter: the camera or
    // an object. The times are stratified over the pixel's samples in a
    // random order from a generator of their own (the polygon pass's), so the
    // film's jitter is the same with and without motion.
    const bool moving_camera = scene.motion.any();
    const bool timed = moving_camera || std::any_of(drawn.begin(), drawn.end(),
                                                    [](const drawn_object& d) { return !d.motion.empty(); });
    const camera_path shutter_path{scene.cam, scene.motion.camera};
    tbb::parallel_for(tbb::blocked_range<int>(0, img.height), [&](const tbb::blocked_range<int>& range) {
        strand_ray_context context, shadow_context;
        std::vector<uint16_t> time_order;
        std::vector<uint64_t> seen;  // the strands a pixel's samples hit (object << 32 | strand)
        seen.reserve(size_t(samples));
        for (int y = range.begin(); y < range.end(); ++y) {
            const int fy = shot.y + y;
            for (int x = 0; x < img.width; ++x) {
                const int fx = shot.x + x;
                const uint64_t pixel = uint64_t(fy) * uint64_t(frame_width) + uint64_t(fx);
                pixel_rng rng(settings.seed, pixel);
                vec3f sum{};
                int hits = 0;
                double alpha_sum = 0;
                seen.clear();
                pixel_rng blur_rng(settings.seed ^ 0x9e3779b97f4a7c15ull, pixel);
                if (timed) shuffle_strata(time_order, samples, blur_rng);
                for (int j = 0; j < m; ++j)
                    for (int i = 0; i < m; ++i) {
                        const float px = float(fx) + (float(i) + rng.next()) * inv_m;
                        const float py = float(fy) + (float(j) + rng.next()) * inv_m;
                        float lx = 0, ly = 0;
                        if (lens) {
                            // A uniform point of the unit disc (rejection), from the same generator.
                            do lx = 2 * rng.next() - 1, ly = 2 * rng.next() - 1;
                            while (lx * lx + ly * ly > 1);
                        }
                        const float time =
                            timed ? std::min(1.0f, (float(time_order[size_t(j * m + i)]) + blur_rng.next()) * inv_samples)
                                  : 0.0f;
                        vec3f org, dir;
                        if (moving_camera)
                            camera_frame(camera_at(shutter_path, double(time)), frame.width, frame.height)
                                .ray(px, py, lx, ly, org, dir);
                        else
                            frame.ray(px, py, lx, ly, org, dir);
                        RTCRayHit rh;
                        rh.ray.org_x = org.x, rh.ray.org_y = org.y, rh.ray.org_z = org.z;
                        rh.ray.dir_x = dir.x, rh.ray.dir_y = dir.y, rh.ray.dir_z = dir.z;
                        rh.ray.tnear = 0;
                        rh.ray.tfar = INFINITY;
                        rh.ray.time = time;
                        rh.ray.mask = ~0u;
                        rh.ray.id = strand_geometry::no_strand;
                        rh.ray.flags = 0;
                        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
                        // The sample's key for the opacity fade's draws (camera and shadow ray
                        // alike), as the polygon pass's: its index in the frame, and the seed.
                        const unsigned sample = unsigned(splitmix64_mix(
                            pixel * uint64_t(samples) + uint64_t(j * m + i) + settings.seed * splitmix64_increment));
                        rtcInitIntersectContext(&context.context);
                        context.sample = sample;
                        rtcIntersect1(rtc, &context.context, &rh);
                        ++row_rays[size_t(y)];
                        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
                            sum = sum + miss;
                            continue;
                        }
                        ++hits;
                        const uint32_t object = direct ? 0 : object_of_instance[rh.hit.instID[0]];
                        const drawn_object& d = drawn[object];
                        const strand_geometry& sg = *d.geometry;
                        strand_hit h = sg.hit(rh.hit.geomID, rh.hit.primID, rh.hit.u);
                        if (!d.motion.empty())
                            h.tangent = normalize(affine{motion_transform(d.motion, time)}.apply_direction(h.tangent));
                        else if (d.prototype)
                            h.tangent = normalize(d.to_world.apply_direction(h.tangent));
                        const uint32_t element = sg.element_of(rh.hit.geomID, rh.hit.primID);
                        seen.push_back(uint64_t(object) << 32 | element);
                        alpha_sum += sg.alpha_of.empty() ? d.alpha : double(sg.alpha_of[element]);
                        // Kajiya-Kay: the fibre lit by its sine to the light, its
                        // highlight on the cone of reflections around the tangent.
                        const strand_shading k = kajiya_kay(h.tangent, sun_dir, dir * -1.0f);
                        // The shadow ray leaves from the hit; its own strand does not stop it
                        // (skip_own_strand), every other one does.
                        const vec3f p = org + dir * rh.ray.tfar;
                        RTCRay shadow;
                        shadow.org_x = p.x, shadow.org_y = p.y, shadow.org_z = p.z;
                        shadow.dir_x = sun_dir.x, shadow.dir_y = sun_dir.y, shadow.dir_z = sun_dir.z;
                        shadow.tnear = 0;
                        shadow.tfar = INFINITY;
                        shadow.time = time;  // the scene as the camera ray saw it
                        shadow.mask = ~0u;
                        shadow.id = element;
                        shadow.flags = 0;
                        rtcInitIntersectContext(&shadow_context.context);
                        shadow_context.instance = direct ? RTC_INVALID_GEOMETRY_ID : rh.hit.instID[0];
                        shadow_context.sample = sample;
                        rtcOccluded1(rtc, &shadow_context.context, &shadow);
                        ++row_rays[size_t(y)];
                        const bool lit = shadow.tfar >= 0;
                        vec3f light = scene.sky;
                        if (lit) light = light + scene.sun.color * k.diffuse;
                        vec3f c = mul(h.albedo, light);
                        if (lit) c = c + scene.sun.color * (strand_specular * k.highlight);
                        if (!d.shift.empty()) {
                            const uint32_t type = sg.prefix.elements[element].type;
                            if (type < d.shift.size()) c = c + d.shift[type];
                        }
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
                if (pixel_alpha && hits > 0)
                    alpha_of_pixel[size_t(y) * size_t(img.width) + size_t(x)] = float(alpha_sum / hits);
                float* out = img.pixel(x, y);
                out[0] = sum.x * inv_samples;
                out[1] = sum.y * inv_samples;
                out[2] = sum.z * inv_samples;
                out[3] = float(hits) * inv_samples;
            }
        }
    });
    device.check("rendering the strands");

    // A lone object's contrast, measured in this very pass. A covered pixel
    // whose samples hit strands with shares w_i holds about 1 / sum(w_i^2)
    // of them (pooled over the covered pixels: k_seen). Among N samples that
    // is 1 / (1 / k + 1 / N) for k strands seen whole: k = 1 / (1 / k_seen - 1 / N).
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
    if (lone) {
        // A forced alpha, or the table's (from the pixel detail it
        // measured), as set above; else this pass's.
        const object_plan& planned = layout.objects.front().planned;
        drawn_object& d = drawn.front();
        if (planned.params.contrast && !planned.unpruned && planned.plan.region.u < 1 &&
            !(scene.objects.front().alpha > 0) && !d.table) {
            d.alpha = 1;
            if (full > 0) {
                const double inv_n = double(inv_samples), inv_k = std::max(0.0, 1 / k_seen - inv_n);
                const double s_max = planned.params.area ? planned.plan.region.s_max : 1;
                d.alpha = std::sqrt(std::min(1.0, (inv_k / s_max + inv_n) / (inv_k + inv_n)));
            }
        }
        if (d.alpha < 1) contrast_about_local_mean(img, d.alpha, miss);
    } else if (pixel_alpha) {
        contrast_about_local_mean(img, alpha_of_pixel, miss);
    }
    crop_to_tile(img, shot, settings.tile);
    result.img = std::move(img);
    st.tile = settings.tile;
    st.objects_skipped = layout.culled;
    st.render_seconds = seconds_since(render_start);
    for (uint64_t r : row_rays) st.rays += r;
    st.rays_per_second = st.render_seconds > 0 ? double(st.rays) / st.render_seconds : 0;
    st.embree_bytes = uint64_t(std::max<int64_t>(0, device.bytes_peak()));
    st.embree_bytes_current = uint64_t(std::max<int64_t>(0, device.bytes_current()));
    st.peak_rss_bytes = peak_rss_bytes();
    // Per file, once however many objects share it, as the polygon pass counts it.
    for (const auto& [path, reader] : headers.readers) {
        const file_info& info = reader->info();
        st.mapped_bytes += std::min(info.file_bytes, table_bytes(info) + reader->chunks_verified() * info.chunk_bytes);
    }
    st.spp = m, st.width = scene.cam.width, st.height = scene.cam.height;
    st.prototypes = layout.prototypes.size();
    for (const object_layout& ol : layout.objects) st.instances += ol.prototype >= 0;

    for (size_t i = 0; i < count; ++i) {
        const render_object& spec = scene.objects[i];
        const object_plan& planned = layout.objects[i].planned;
        drawn_object& d = drawn[i];
        object_render_stats o;
        o.file = spec.file;
        o.elements_total = headers.get(spec.file).element_count;
        o.elements_loaded = d.geometry->strands;
        o.segments = d.geometry->segments;
        o.u = planned.plan.region.u;
        o.alpha = d.alpha;
        if (d.geometry->chunks > 0 || !d.geometry->alpha_of.empty()) {
            // Chunked: the share of the object drawn, and its chunks' range of u.
            o.u = o.elements_total > 0 ? double(o.elements_loaded) / double(o.elements_total) : 1;
            o.chunks = d.geometry->chunks;
            o.chunk_u_min = d.geometry->chunk_u_min, o.chunk_u_max = d.geometry->chunk_u_max;
            // Its strands' chunks' alpha, the mean over the strands kept.
            double sum = 0;
            uint64_t kept = 0;
            for (const curve_buffers& b : d.geometry->buffers)
                for (size_t k = 0; k < b.element_of.size(); ++k)
                    if (k == 0 || b.element_of[k] != b.element_of[k - 1]) sum += d.geometry->alpha_of[b.element_of[k]], ++kept;
            o.alpha = kept > 0 ? sum / double(kept) : 1;
        }
        if (lone) o.effective_k = k_seen, o.pooled_k = k_seen, o.counted_pixels = full;
        o.k = planned.asked.k, o.k1 = planned.asked.k1, o.z = planned.asked.z, o.kmax = planned.params.kmax;
        o.distance = planned.distance;
        o.coc_px = planned.blur.coc_px, o.motion_px = planned.blur.motion_px, o.footprint_px = planned.footprint_px, o.z_screen = planned.blur.screen_z;
        o.u_screen = planned.u_screen, o.u_defocus = planned.u_defocus, o.u_motion = planned.u_motion;
        o.calibration = planned.unpruned || (o.chunks > 0 ? o.chunk_u_min >= 1 : planned.plan.region.u >= 1) ? "none"
                        : d.table                                          ? "table"
                        : lone                                             ? "measured"
                                                                           : "formula";
        if (d.table) {
            const calibration_lookup& look = planned.lookup;
            o.area_factor = d.area_factor;
            o.table_k_unpruned = look.k_unpruned, o.table_k_pruned = look.k_pruned;
            o.table_k_effective_unpruned = look.k_effective_unpruned, o.table_k_effective_pruned = look.k_effective_pruned;
            o.table_alpha_k = look.alpha_k;
            o.table_detail_unpruned = look.detail_unpruned, o.table_detail_pruned = look.detail_pruned;
            o.mean_shaded = std::move(d.means.unpruned);
            o.mean_pruned = std::move(d.means.pruned);
        }
        st.elements_total += o.elements_total;
        st.elements_loaded += o.elements_loaded;
        st.objects.push_back(std::move(o));
    }
    st.segments = segments;
    st.elements_stored = stored;
    return result;
}

}  // namespace sprune::render_detail
