// The renderer: objects pruned for the view, put into Embree, and shot with
// m x m stratified jittered samples per pixel under a sun and a sky.
#include <sys/resource.h>
#include <unistd.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <numbers>
#include <string>

#include "calibration.h"
#include "embree_scene.h"
#include "render_detail.h"
#include "sprune/chunks.h"
#include "sprune/file.h"
#include "sprune/progress.h"
#include "sprune/random.h"
#include "sprune/render.h"

namespace sprune {

const char* to_string(contrast_mode mode) {
    switch (mode) {
        case contrast_mode::off: return "off";
        case contrast_mode::albedo: return "albedo";
        case contrast_mode::shaded: return "shaded";
    }
    return "?";
}

contrast_mode parse_contrast_mode(const std::string& text) {
    if (text == "off") return contrast_mode::off;
    if (text == "albedo") return contrast_mode::albedo;
    if (text == "shaded") return contrast_mode::shaded;
    throw error("contrast must be off, albedo or shaded (got '" + text + "')");
}

const char* to_string(compact_mode mode) {
    switch (mode) {
        case compact_mode::automatic: return "auto";
        case compact_mode::on: return "on";
        case compact_mode::off: return "off";
    }
    return "?";
}

const char* to_string(fade_mode mode) { return mode == fade_mode::opacity ? "opacity" : "area"; }

fade_mode parse_fade_mode(const std::string& text) {
    if (text == "area") return fade_mode::area;
    if (text == "opacity") return fade_mode::opacity;
    throw error("fade must be area or opacity (got '" + text + "')");
}

const char* to_string(instancing_mode mode) {
    switch (mode) {
        case instancing_mode::automatic: return "auto";
        case instancing_mode::on: return "on";
        case instancing_mode::off: return "off";
    }
    return "?";
}

instancing_mode parse_instancing_mode(const std::string& text) {
    if (text == "auto") return instancing_mode::automatic;
    if (text == "on") return instancing_mode::on;
    if (text == "off") return instancing_mode::off;
    throw error("instancing must be auto, on or off (got '" + text + "')");
}

compact_mode parse_compact_mode(const std::string& text) {
    if (text == "auto") return compact_mode::automatic;
    if (text == "on") return compact_mode::on;
    if (text == "off") return compact_mode::off;
    throw error("compact must be auto, on or off (got '" + text + "')");
}

uint64_t peak_rss_bytes() {
    rusage usage{};
    if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
    return uint64_t(usage.ru_maxrss) * 1024;  // Linux reports kilobytes
}

namespace render_detail {

// The pre-pass plans calibrated objects unpruned (the reference their
// coverage and mean shaded colour are measured on).
object_plan plan_object(const render_object& spec, const render_scene& scene, const file_info& info,
                        pass_kind pass) {
    object_plan p;
    affine xf{spec.transform};
    vec3f centre = xf.apply(info.bounds.center());
    p.distance = length(centre - scene.cam.position);
    double total_area = 0;
    for (const auto& t : info.types) total_area += t.total_area;
    // The element size make_plan uses, scaled into world units.
    double element_size = info.element_count > 0 && total_area > 0
                              ? std::sqrt(total_area / double(info.element_count)) * xf.scale()
                              : 1;

    prune_params& params = p.params;
    params = spec.params;
    int m = scene.settings.spp;
    if (!spec.kmax_given) params.kmax = double(m) * m;
    params.contrast = spec.contrast != contrast_mode::off;
    view_spec view;
    p.unpruned = !spec.prune || (pass == pass_kind::prepass && needs_calibration(spec));
    if (spec.u > 0) {
        view.u = spec.u;
    } else if (spec.z > 0) {
        view.z = spec.z;
    } else {
        // k1 is scale-free (n over covered pixels, both in element sizes), so
        // only z needs the world element size; make_plan estimates k1.
        double z = z_from_distance(p.distance, scene.cam.fov_deg, scene.cam.height, element_size);
        view.z = std::max(z, 1e-9);  // a camera at the centre: z -> 0, nothing pruned
    }
    p.plan = make_plan(info.types, info.element_count, info.bounds, view, params);
    p.asked = p.plan;
    if (p.unpruned) p.plan = make_plan(info.types, info.element_count, info.bounds, {.u = 1}, params);
    return p;
}

namespace {
chunk_view chunk_view_of(const render_object& spec, const render_scene& scene) {
    return {scene.cam.position, spec.transform, scene.cam.fov_deg, scene.cam.height};
}
// Flattened whatever the mode: calibrated objects (their corrections are
// measured on their own geometry) and varied ones (unique by design).
bool instanceable(const render_object& spec) {
    return !needs_calibration(spec) && !spec.variation.any() && !spec.chunks;
}
}  // namespace

pass_layout layout_pass(const render_scene& scene, pass_kind pass, header_cache& headers) {
    pass_layout layout;
    layout.objects.reserve(scene.objects.size());
    const render_settings& s = scene.settings;
    std::map<std::string, uint64_t> sharing;  // instanceable objects per file
    for (const render_object& o : scene.objects)
        if (instanceable(o)) ++sharing[o.file];
    // What makes two instances' geometry the same: the file, u's level, and
    // what shapes the pruned elements besides u.
    struct key {
        std::string file;
        int level;
        double transition, area_factor;
        bool area, exact_area;
        fade_mode fade;
        auto operator<=>(const key&) const = default;
    };
    std::map<key, int64_t> index;
    const double levels = double(s.u_levels);
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        const render_object& spec = scene.objects[i];
        const file_info& info = headers.get(spec.file);
        object_layout& ol = layout.objects.emplace_back();
        ol.planned = plan_object(spec, scene, info, pass);
        if (spec.chunks && !ol.planned.unpruned)  // the prefix its nearest part needs
            ol.planned.plan.kept = chunked_prefix_count(info, chunk_view_of(spec, scene), ol.planned.params);
        const bool instance = s.instancing != instancing_mode::off && instanceable(spec) &&
                              (s.instancing == instancing_mode::on || sharing[spec.file] >= 2);
        if (!instance) continue;
        object_plan& p = ol.planned;
        // u rounded up to its level 2^(-level / levels): at most a factor
        // 2^(1 / levels) more elements than the view asks for.
        const double u = p.plan.region.u;
        const int level = u >= 1 ? 0 : int(std::min(4096.0, std::floor(-levels * std::log2(u) + 1e-9)));
        const double u_level = std::exp2(-double(level) / levels);
        prune_params shape = p.params;
        shape.contrast = false;  // colours stay the file's: each instance corrects its own
        const double factor = p.unpruned ? 1.0 : spec.area_factor;
        key k{spec.file, level, shape.transition, shape.area ? factor : 1.0, shape.area, shape.exact_area, spec.fade};
        auto [it, added] = index.emplace(k, int64_t(layout.prototypes.size()));
        if (added) {
            prototype_spec& proto = layout.prototypes.emplace_back();
            proto.file = spec.file;
            proto.plan = make_plan(info.types, info.element_count, info.bounds, {.u = u_level}, shape);
            proto.first_object = i;
        }
        prototype_spec& proto = layout.prototypes[size_t(it->second)];
        ++proto.instances;
        ol.prototype = it->second;
        p.plan = proto.plan;
        if (!p.unpruned && spec.contrast != contrast_mode::off && u_level < 1)
            ol.alpha = spec.alpha > 0 ? std::min(1.0, spec.alpha)
                                      : contrast_alpha(u_level, p.asked.z, p.asked.k1, p.params.kmax);
    }
    uint64_t flat_objects = 0;
    double flat_quads = 0;
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        if (layout.objects[i].prototype >= 0) continue;
        const file_info& info = headers.get(scene.objects[i].file);
        ++flat_objects;
        if (info.element_count > 0)
            flat_quads += double(info.face_count) * double(std::min(info.element_count, layout.objects[i].planned.plan.kept)) /
                          double(info.element_count);
    }
    layout.own_bvh = s.instancing != instancing_mode::off && flat_objects >= 2;
    layout.own_compact = s.compact == compact_mode::on ||
                         (s.compact == compact_mode::automatic && flat_quads >= double(s.compact_threshold));
    return layout;
}

}  // namespace render_detail

namespace {

using namespace render_detail;
using render_detail::embree_device;
using render_detail::embree_scene;
using clock_type = std::chrono::steady_clock;

double seconds_since(clock_type::time_point start) {
    return std::chrono::duration<double>(clock_type::now() - start).count();
}

vec3f normalize(vec3f v) {
    float len = length(v);
    return len > 0 ? v * (1 / len) : v;
}
vec3f mul(vec3f a, vec3f b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }

// The per-pixel sample generator (random.h), seeded by (seed, pixel index).
struct pixel_rng {
    splitmix64 bits;
    pixel_rng(uint64_t seed, uint64_t pixel)
        : bits{splitmix64_mix(seed * splitmix64_increment + splitmix64_mix(pixel))} {}
    float next() { return bits.next_float(); }  // uniform in [0, 1)
};

// A pruned prefix of a file, ready for Embree: a flattened object's own
// (world space), or a prototype shared by instances (object space).
struct geometry {
    std::shared_ptr<sprune_reader> reader;
    prune_plan plan;  // what was applied to the positions (colours: see loaded_object::albedo)
    element_prefix prefix;
    // The kept vertices' positions, pruned (and varied, and placed), one
    // padding position at the end: Embree's vertex buffer. Colours are not
    // copied: they are read from the prefix (the file's mapping) and corrected per hit.
    std::vector<vec3f> positions;
    bool single_type = true;
    // Chunked objects: the kept faces and vertices (recoloured) are copies,
    // prefix.faces and prefix.vertices point at them, and each face's element.
    std::vector<face> own_faces;
    std::vector<vertex> own_vertices;
    std::vector<uint32_t> face_element;
    uint64_t chunks = 0;
    double chunk_u_min = 1, chunk_u_max = 1;
    // Opacity fade: per face, its element's opacity s(x) / s_max (empty: all opaque).
    std::vector<float> face_opacity;
    // Computed once (finish()), not per instance: thousands of instances share it.
    bounds3f bounds;         // of positions
    uint64_t triangles = 0;  // quads count twice

    void finish() {
        for (size_t v = 0; v + 1 < positions.size(); ++v) bounds.add(positions[v]);
        for (const face& f : prefix.faces) triangles += f.is_triangle() ? 1 : 2;
    }

    uint32_t element_of_face(uint32_t face_index) const {
        if (!face_element.empty()) return face_element[face_index];
        // Elements own consecutive face ranges in order: the last one starting at or before it.
        auto it = std::upper_bound(prefix.elements.begin(), prefix.elements.end(), face_index,
                                   [](uint32_t f, const element_record& e) { return f < e.first_face; });
        return uint32_t(it - prefix.elements.begin()) - 1;
    }
    uint16_t type_of_face(uint32_t face_index) const {
        return single_type ? 0 : prefix.elements[element_of_face(face_index)].type;
    }
};

// One object of a pass: its geometry (its own, or its prototype's) and what
// is applied to it per hit.
struct loaded_object {
    const geometry* geom = nullptr;  // owned by the pass
    prune_plan plan;                 // the object's: its geometry's, with its own alpha
    bool instanced = false;
    std::array<float, 9> normal_matrix{};  // instances: object to world for normals (the cofactors)
    float albedo_alpha = 1;  // albedo contrast (equation 8) applied per hit to the file's colours
    contrast_mode contrast = contrast_mode::off;
    float shade_alpha = 1;                  // shaded contrast: alpha applied to shaded colours
    std::vector<vec3f> mean_shaded;         // shaded contrast: per type, the unpruned mean (the target)
    std::vector<vec3f> mean_pruned;         // shaded contrast: per type, the pruned mean (the origin)
    std::vector<uint8_t> mean_known;        // per type: the pre-pass saw it
    object_render_stats stats;

    // The albedo at a hit: the file's, corrected by the object's alpha.
    vec3f albedo(vec3f c, uint32_t face_index) const {
        if (albedo_alpha == 1) return c;
        const auto& means = geom->plan.type_means;
        const uint16_t type = geom->type_of_face(face_index);
        if (means.empty()) return c;
        vec3f mean = means[type < means.size() ? type : 0];
        return c * albedo_alpha + mean * (1 - albedo_alpha);
    }
    vec3f normal_to_world(vec3f n) const {
        if (!instanced) return n;
        const auto& m = normal_matrix;
        return {m[0] * n.x + m[1] * n.y + m[2] * n.z, m[3] * n.x + m[4] * n.y + m[5] * n.z,
                m[6] * n.x + m[7] * n.y + m[8] * n.z};
    }
};

// The cofactor matrix of a transform's linear part: normals map by it (the
// inverse transpose times the determinant; its sign and size do not matter
// to a two-sided normal that is normalised).
std::array<float, 9> cofactors(const std::array<float, 12>& t) {
    auto a = [&](int r, int c) { return double(t[size_t(4 * r + c)]); };
    std::array<float, 9> m;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
            int r1 = (r + 1) % 3, r2 = (r + 2) % 3, c1 = (c + 1) % 3, c2 = (c + 2) % 3;
            m[size_t(3 * r + c)] = float(a(r1, c1) * a(r2, c2) - a(r1, c2) * a(r2, c1));
        }
    return m;
}

// Reads and prunes a prefix: the plan's kept elements, their area scaled by
// it (exact area and a further area factor applied first), with the
// object's variation, then moved by xf. Only positions are kept: the pruned
// vertices pass through a scratch copy that is freed on return.
std::unique_ptr<geometry> load_geometry(std::shared_ptr<sprune_reader> reader, prune_plan plan,
                                        const prune_params& params, double area_factor,
                                        const element_variation& variation, const affine& xf, fade_mode fade) {
    auto g = std::make_unique<geometry>();
    g->reader = std::move(reader);
    const file_info& info = g->reader->info();
    g->single_type = info.types.size() <= 1;
    g->prefix = g->reader->prefix(plan.kept);
    if (params.exact_area) apply_exact_area(plan, info.types, g->prefix.elements);
    if (params.area && area_factor != 1)
        for (double& f : plan.type_factor) f *= area_factor;
    g->plan = plan;
    prune_plan shape = plan;
    shape.alpha = 1;  // colours are corrected per hit
    const transition_region& region = plan.region;
    if (fade == fade_mode::opacity && region.u < 1 && region.s_min < region.s_max) {
        // Every kept element at the full scale; the transition is in its opacity.
        shape.region.s_min = shape.region.s_max;
        g->face_opacity.assign(g->prefix.faces.size(), 1.0f);
        for (size_t i = 0; i < g->prefix.elements.size(); ++i) {
            const element_record& e = g->prefix.elements[i];
            float opacity = float(area_scale(region, (double(i) + 0.5) / double(plan.total)) / region.s_max);
            for (uint32_t f = 0; f < e.face_count && e.first_face + f < g->face_opacity.size(); ++f)
                g->face_opacity[e.first_face + f] = opacity;
        }
    }
    std::vector<vertex> scratch(g->prefix.vertices.size());
    prune_vertices(shape, g->prefix.elements, g->prefix.vertices, {}, scratch, {});
    apply_variation(variation, g->prefix.elements, scratch, info.bounds);
    g->positions.resize(scratch.size() + 1);
    const bool moved = !xf.identity();
    for (size_t i = 0; i < scratch.size(); ++i)
        g->positions[i] = moved ? xf.apply(scratch[i].position) : scratch[i].position;
    g->finish();
    return g;
}

// An object spanning distances, pruned chunk by chunk (sprune/chunks.h),
// then moved by its transform. planned.plan.kept is the prefix its nearest
// part needs (layout_pass).
std::unique_ptr<geometry> load_chunked(std::shared_ptr<sprune_reader> reader, const render_object& spec,
                                       const render_scene& scene, const object_plan& planned) {
    auto g = std::make_unique<geometry>();
    g->reader = std::move(reader);
    const file_info& info = g->reader->info();
    g->single_type = info.types.size() <= 1;
    g->plan = planned.plan;
    g->prefix = g->reader->prefix(planned.plan.kept);
    chunk_layout layout = form_chunks(info, g->prefix, chunk_view_of(spec, scene), planned.params, {});
    for (chunk& c : layout.chunks) {
        if (planned.params.area && spec.area_factor != 1)
            for (double& f : c.plan.type_factor) f *= spec.area_factor;
        if (spec.alpha > 0 && planned.params.contrast) c.plan.alpha = std::min(1.0, spec.alpha);
    }
    const std::vector<uint32_t> members = layout.members;
    chunked_result r = build_chunks(std::move(layout), g->prefix);
    // Each chunk's kept elements are the first of its ascending ranks, their faces in order.
    g->face_element.reserve(r.faces.size());
    for (const chunk& c : r.chunks)
        for (uint64_t m = 0; m < c.kept; ++m) {
            uint32_t rank = members[c.first_member + m];
            g->face_element.insert(g->face_element.end(), g->prefix.elements[rank].face_count, rank);
        }
    if (g->face_element.size() != r.faces.size())
        throw error(spec.file + ": internal error: chunked faces do not match their elements");
    g->chunks = r.chunks.size();
    g->chunk_u_min = 1, g->chunk_u_max = 0;
    for (const chunk& c : r.chunks) {
        g->chunk_u_min = std::min(g->chunk_u_min, c.plan.region.u);
        g->chunk_u_max = std::max(g->chunk_u_max, c.plan.region.u);
    }
    if (r.chunks.empty()) g->chunk_u_max = 1;
    const affine xf{spec.transform};
    g->positions.resize(r.vertices.size() + 1);
    for (size_t i = 0; i < r.vertices.size(); ++i) g->positions[i] = xf.apply(r.vertices[i].position);
    g->own_faces = std::move(r.faces);
    g->own_vertices = std::move(r.vertices);
    g->prefix.faces = g->own_faces;
    g->prefix.vertices = g->own_vertices;
    g->prefix.normals = {};
    g->finish();
    return g;
}

// An object as the layout places it: flattened (its own geometry, loaded
// here and added to owned) or an instance of a prototype's geometry.
loaded_object load_object(const render_object& spec, const render_scene& scene, const object_layout& layout,
                          header_cache& headers,
                          const geometry* prototype, std::vector<std::unique_ptr<geometry>>& owned) {
    loaded_object obj;
    const object_plan& planned = layout.planned;
    const prune_plan& asked = planned.asked;
    const prune_params& params = planned.params;
    const bool unpruned = planned.unpruned;
    obj.contrast = spec.contrast;
    double alpha = 1;
    if (prototype) {
        obj.geom = prototype;
        obj.instanced = true;
        obj.normal_matrix = cofactors(spec.transform);
        obj.plan = prototype->plan;
        alpha = layout.alpha;
        obj.albedo_alpha = float(alpha);
        obj.plan.alpha = alpha;
    } else {
        prune_plan plan = planned.plan;
        if (spec.alpha > 0 && params.contrast && !unpruned) plan.alpha = std::min(1.0, spec.alpha);
        alpha = plan.alpha;
        if (spec.contrast == contrast_mode::shaded) {
            obj.shade_alpha = float(alpha);
            plan.alpha = 1;  // vertex colours untouched; the shaded colour is corrected instead
        }
        if (spec.chunks && !unpruned) {
            // Each chunk's alpha is in its vertices' colours already.
            owned.push_back(load_chunked(headers.reader(spec.file), spec, scene, planned));
            if (obj.contrast == contrast_mode::shaded) obj.contrast = contrast_mode::albedo;
            obj.albedo_alpha = 1;
        } else {
            owned.push_back(load_geometry(headers.reader(spec.file), plan, params, unpruned ? 1.0 : spec.area_factor,
                                          spec.variation, affine{spec.transform}, spec.fade));
            obj.albedo_alpha = float(plan.alpha);
        }
        obj.geom = owned.back().get();
        obj.plan = obj.geom->plan;
    }

    const geometry& g = *obj.geom;
    object_render_stats& s = obj.stats;
    s.file = spec.file;
    s.elements_total = g.reader->info().element_count;
    s.elements_loaded = g.prefix.elements.size();
    s.triangles = g.triangles;
    s.u = g.plan.region.u;
    if (!g.face_element.empty() || g.chunks > 0) {
        uint64_t kept = 0;
        for (size_t f = 0; f < g.face_element.size(); ++f) kept += f == 0 || g.face_element[f] != g.face_element[f - 1];
        s.elements_loaded = kept;
        s.u = s.elements_total > 0 ? double(kept) / double(s.elements_total) : 1;
        s.chunks = g.chunks;
        s.chunk_u_min = g.chunk_u_min;
        s.chunk_u_max = g.chunk_u_max;
    }
    s.alpha = alpha;
    s.k = asked.k;
    s.k1 = asked.k1;
    s.z = asked.z;
    s.kmax = params.kmax;
    s.distance = planned.distance;
    return obj;
}

struct camera_frame {
    vec3f origin, forward, right, up;
    float tan_half_y, tan_half_x;
    int width, height;

    camera_frame(const camera& c, int w, int h) : width(w), height(h) {
        origin = c.position;
        forward = normalize(c.look_at - c.position);
        right = normalize(cross(forward, c.up));
        up = cross(right, forward);
        tan_half_y = float(std::tan(c.fov_deg * std::numbers::pi / 360));
        tan_half_x = tan_half_y * float(w) / float(h);
    }
    // Film position in pixels, (0, 0) the top left corner.
    vec3f direction(float px, float py) const {
        float sx = (2 * px / float(width) - 1) * tan_half_x;
        float sy = (1 - 2 * py / float(height)) * tan_half_y;
        return normalize(forward + right * sx + up * sy);
    }
};

// What a pass adds up besides its image: per object and type the shaded
// colour of hit samples (pre-pass), and the distinct elements of fully
// covered pixels (counting). Kept per row and summed in row order, so that
// the totals do not depend on how rows were shared among threads.
struct pass_sums {
    std::vector<std::vector<double>> shaded;  // [object][4 * type]: r, g, b, samples
    std::vector<double> counted;              // [object]: sum of distinct elements
    std::vector<double> effective;            // [object]: sum of effective element counts
    std::vector<uint64_t> counted_pixels;     // [object]
    uint64_t rays = 0;

    void resize(const std::vector<loaded_object>& objects) {
        shaded.resize(objects.size());
        for (size_t o = 0; o < objects.size(); ++o)
            shaded[o].assign(4 * std::max<size_t>(1, objects[o].geom->reader->info().types.size()), 0.0);
        counted.assign(objects.size(), 0.0);
        effective.assign(objects.size(), 0.0);
        counted_pixels.assign(objects.size(), 0);
    }
    // A row that measured nothing per object holds no per-object sums (with
    // thousands of objects they would cost rows x objects of memory).
    void add(const pass_sums& row) {
        for (size_t o = 0; o < shaded.size() && !row.shaded.empty(); ++o)
            for (size_t i = 0; i < shaded[o].size(); ++i) shaded[o][i] += row.shaded[o][i];
        for (size_t o = 0; o < counted.size() && !row.counted.empty(); ++o) {
            counted[o] += row.counted[o];
            effective[o] += row.effective[o];
            counted_pixels[o] += row.counted_pixels[o];
        }
        rays += row.rays;
    }
};

struct pass_input {
    const render_scene* scene;
    RTCScene rtc;
    const std::vector<loaded_object>* objects;
    int width, height;
    bool measure_shaded;  // pre-pass: add up shaded colours per type
    bool count_elements;
    float shadow_epsilon;
    // > 1: a sparse pass over pairs of horizontally adjacent pixels, one pair
    // every stride pixels of the full frame (pass column 2i and 2i + 1 are
    // full-frame columns stride i + stride / 2 and the one after it).
    int stride = 1;
    progress_bar* progress = nullptr;  // counts rows done
};

image render_pass(const pass_input& in, pass_sums& totals) {
    const render_scene& scene = *in.scene;
    const std::vector<loaded_object>& objects = *in.objects;
    const int m = scene.settings.spp;
    const int samples = m * m;
    const float inv_m = 1.0f / float(m), inv_samples = 1.0f / float(samples);
    // A sparse pass keeps the full frame's pixel footprint (what k depends on).
    const camera_frame frame(scene.cam, scene.cam.width, scene.cam.height);
    const int offset = in.stride / 2;
    const vec3f sun_dir = normalize(scene.sun.direction);
    image img(in.width, in.height);
    std::vector<pass_sums> rows(size_t(in.height));
    if (in.measure_shaded || in.count_elements)
        for (auto& r : rows) r.resize(objects);

    tbb::parallel_for(tbb::blocked_range<int>(0, in.height), [&](const tbb::blocked_range<int>& range) {
        RTCIntersectContext context;
        std::vector<uint64_t> seen;  // counting: (object << 32 | element) per hit sample
        seen.reserve(size_t(samples));
        for (int y = range.begin(); y < range.end(); ++y) {
            pass_sums& row = rows[size_t(y)];
            for (int x = 0; x < in.width; ++x) {
                const int fx = in.stride == 1 ? x : std::min(scene.cam.width - 1, (x / 2) * in.stride + offset + x % 2);
                const int fy = in.stride == 1 ? y : y * in.stride + offset;
                pixel_rng rng(scene.settings.seed,
                              uint64_t(fy) * uint64_t(frame.width) + uint64_t(fx));
                vec3f sum{};
                int hits = 0;
                unsigned pixel_object = RTC_INVALID_GEOMETRY_ID;
                bool one_object = true;
                seen.clear();
                for (int j = 0; j < m; ++j) {
                    for (int i = 0; i < m; ++i) {
                        float px = float(fx) + (float(i) + rng.next()) * inv_m;
                        float py = float(fy) + (float(j) + rng.next()) * inv_m;
                        vec3f dir = frame.direction(px, py);
                        RTCRayHit rh;
                        rh.ray.org_x = frame.origin.x;
                        rh.ray.org_y = frame.origin.y;
                        rh.ray.org_z = frame.origin.z;
                        rh.ray.dir_x = dir.x;
                        rh.ray.dir_y = dir.y;
                        rh.ray.dir_z = dir.z;
                        rh.ray.tnear = 0;
                        rh.ray.tfar = INFINITY;
                        rh.ray.time = 0;
                        rh.ray.mask = ~0u;
                        // The opacity fade's draw for this sample (embree_scene.cpp's filter).
                        const unsigned ray_id = unsigned(splitmix64_mix(
                            (uint64_t(fy) * uint64_t(frame.width) + uint64_t(fx)) * uint64_t(samples) +
                            uint64_t(j * m + i) + scene.settings.seed * splitmix64_increment));
                        rh.ray.id = ray_id;
                        rh.ray.flags = 0;
                        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
                        rtcInitIntersectContext(&context);
                        rtcIntersect1(in.rtc, &context, &rh);
                        ++row.rays;
                        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
                            sum = sum + scene.settings.background;
                            one_object = false;
                            continue;
                        }
                        ++hits;
                        // An instance's hit names it in instID[0] (its top-level geometry id,
                        // which is its object index), a flattened object's in geomID.
                        const unsigned geom =
                            rh.hit.instID[0] != RTC_INVALID_GEOMETRY_ID ? rh.hit.instID[0] : rh.hit.geomID;
                        if (pixel_object == RTC_INVALID_GEOMETRY_ID) pixel_object = geom;
                        if (geom != pixel_object) one_object = false;
                        const loaded_object& obj = objects[geom];
                        const geometry& g = *obj.geom;
                        const face& f = g.prefix.faces[rh.hit.primID];
                        // Embree's quad is the triangles (v0, v1, v3) and (v2, v3, v1),
                        // the second's u, v mirrored to 1 - u, 1 - v: interpolate linearly
                        // in the triangle that was hit.
                        float u = rh.hit.u, v = rh.hit.v;
                        const vertex* vs = g.prefix.vertices.data();  // the file's colours
                        vec3f albedo = u + v <= 1 ? vs[f.v[0]].color * (1 - u - v) + vs[f.v[1]].color * u +
                                                        vs[f.v[3]].color * v
                                                  : vs[f.v[2]].color * (u + v - 1) + vs[f.v[1]].color * (1 - v) +
                                                        vs[f.v[3]].color * (1 - u);
                        // Two-sided Lambert: the normal turned toward the viewer.
                        albedo = obj.albedo(albedo, rh.hit.primID);
                        vec3f n = normalize(obj.normal_to_world({rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z}));
                        if (dot(n, dir) > 0) n = n * -1.0f;
                        float cosine = dot(n, sun_dir);
                        vec3f light = scene.sky;
                        if (cosine > 0) {
                            vec3f p = frame.origin + dir * rh.ray.tfar;
                            RTCRay shadow;
                            // Off the surface along its normal: far enough for float error in
                            // p (which grows with the hit distance), much less than an element.
                            vec3f start = p + n * (in.shadow_epsilon + 4e-6f * rh.ray.tfar);
                            shadow.org_x = start.x;
                            shadow.org_y = start.y;
                            shadow.org_z = start.z;
                            shadow.dir_x = sun_dir.x;
                            shadow.dir_y = sun_dir.y;
                            shadow.dir_z = sun_dir.z;
                            shadow.tnear = 0;
                            shadow.tfar = INFINITY;
                            shadow.time = 0;
                            shadow.mask = ~0u;
                            shadow.id = ray_id ^ 0x5bd1e995u;
                            shadow.flags = 0;
                            rtcInitIntersectContext(&context);
                            rtcOccluded1(in.rtc, &context, &shadow);
                            ++row.rays;
                            if (shadow.tfar >= 0) light = light + scene.sun.color * cosine;
                        }
                        vec3f c = mul(albedo, light);
                        if (obj.contrast == contrast_mode::shaded || in.measure_shaded) {
                            uint16_t type = g.type_of_face(rh.hit.primID);
                            if (in.measure_shaded) {
                                double* acc = &row.shaded[geom][4 * size_t(type)];
                                acc[0] += c.x;
                                acc[1] += c.y;
                                acc[2] += c.z;
                                acc[3] += 1;
                            } else if (type < obj.mean_known.size() && obj.mean_known[type]) {
                                // From the pruned mean toward the unpruned one, deviations
                                // scaled by the measured alpha: corrects the mean shift
                                // (survivors lose their pruned neighbours' shadows) and the
                                // contrast together.
                                c = obj.mean_shaded[type] + (c - obj.mean_pruned[type]) * obj.shade_alpha;
                            }
                        }
                        sum = sum + c;
                        if (in.count_elements)
                            seen.push_back(uint64_t(geom) << 32 | g.element_of_face(rh.hit.primID));
                    }
                }
                float* out = img.pixel(x, y);
                out[0] = sum.x * inv_samples;
                out[1] = sum.y * inv_samples;
                out[2] = sum.z * inv_samples;
                out[3] = float(hits) * inv_samples;
                if (in.count_elements && hits == samples && one_object) {
                    // Distinct elements, and the effective number 1 / sum(w_i^2) with w_i
                    // the fraction of samples element i took (the k of the variance
                    // argument, which tiny fragments barely raise).
                    std::sort(seen.begin(), seen.end());
                    double distinct = 0, sum_w2 = 0;
                    for (size_t a = 0; a < seen.size();) {
                        size_t b = a;
                        while (b < seen.size() && seen[b] == seen[a]) ++b;
                        double w = double(b - a) / double(samples);
                        distinct += 1;
                        sum_w2 += w * w;
                        a = b;
                    }
                    row.counted[pixel_object] += distinct;
                    row.effective[pixel_object] += 1 / sum_w2;
                    row.counted_pixels[pixel_object] += 1;
                }
            }
            if (in.progress) in.progress->add(1);
        }
    });
    for (const pass_sums& r : rows) totals.add(r);
    return img;
}

void validate(const render_scene& scene) {
    const camera& c = scene.cam;
    const render_settings& s = scene.settings;
    if (s.spp < 1 || s.spp > 64) throw error("spp must be in [1, 64] (got " + std::to_string(s.spp) + ")");
    if (c.width < 1 || c.width > 1 << 16) throw error("width must be in [1, 65536] (got " + std::to_string(c.width) + ")");
    if (c.height < 1 || c.height > 1 << 16)
        throw error("height must be in [1, 65536] (got " + std::to_string(c.height) + ")");
    if (!(c.fov_deg > 0 && c.fov_deg < 180)) throw error("fov must be in (0, 180) degrees");
    if (!is_finite(c.position) || !is_finite(c.look_at) || !is_finite(c.up))
        throw error("camera position, look_at and up must be finite");
    vec3f forward = c.look_at - c.position;
    if (!(length(forward) > 0)) throw error("camera look_at must differ from its position");
    if (!(length(cross(normalize(forward), normalize(c.up))) > 1e-6f))
        throw error("camera up must not be parallel to the view direction");
    if (!is_finite(scene.sun.direction) || !(length(scene.sun.direction) > 0))
        throw error("sun direction must be finite and not zero");
    if (!is_finite(scene.sun.color) || !is_finite(scene.sky) || !is_finite(s.background))
        throw error("sun, sky and background colours must be finite");
    if (s.prepass_divisor < 1) throw error("prepass divisor must be at least 1");
    if (s.threads < 0) throw error("threads must be >= 0");
    if (s.u_levels < 1 || s.u_levels > 64) throw error("u levels must be in [1, 64] (got " + std::to_string(s.u_levels) + ")");
    for (const render_object& o : scene.objects) {
        if (o.u != 0 && !(o.u > 0 && o.u <= 1)) throw error(o.file + ": u must be in (0, 1]");
        if (o.z != 0 && !(o.z > 0 && std::isfinite(o.z))) throw error(o.file + ": z must be > 0");
        if (!(o.alpha >= 0 && o.alpha <= 1)) throw error(o.file + ": alpha must be in (0, 1], or 0 for the formula");
        if (!(o.area_factor > 0 && std::isfinite(o.area_factor)))
            throw error(o.file + ": area factor must be a finite number > 0");
        for (float v : o.transform)
            if (!std::isfinite(v)) throw error(o.file + ": transform must be finite");
        if (!(affine{o.transform}.scale() > 0)) throw error(o.file + ": transform must be invertible");
        if (!(o.variation.bend >= 0 && o.variation.bend <= 10 && o.variation.jitter >= 0 && o.variation.jitter <= 10))
            throw error(o.file + ": variation bend and jitter must be in [0, 10]");
        if (o.chunks && o.variation.any()) throw error(o.file + ": a chunked object cannot be varied");
        if (o.chunks && o.fade == fade_mode::opacity) throw error(o.file + ": a chunked object fades by area only");
    }
}

// A built pass: its objects and the Embree scene over them.
struct built_pass {
    std::vector<std::unique_ptr<geometry>> geometries;  // prototypes and flattened objects' own
    std::vector<std::unique_ptr<embree_scene>> object_scenes;  // prototypes', then flattened objects' own
    std::vector<loaded_object> objects;
    std::unique_ptr<embree_scene> rtc;
    bool compact = false;  // any of its BVHs built compact
    float shadow_epsilon = 0;
    uint64_t vertex_bytes = 0, mapped_bytes = 0;  // measured: the vertex copies, the file bytes touched
    uint64_t prototypes = 0, instances = 0, elements_stored = 0;
};

// "1.23 M", "45.6 k", "789": a count for people.
std::string count_text(uint64_t n) {
    char text[32];
    if (n >= 1000000)
        std::snprintf(text, sizeof text, "%.3g M", double(n) * 1e-6);
    else if (n >= 1000)
        std::snprintf(text, sizeof text, "%.3g k", double(n) * 1e-3);
    else
        std::snprintf(text, sizeof text, "%llu", (unsigned long long)n);
    return text;
}

built_pass build_pass(const render_scene& scene, embree_device& device, pass_kind pass) {
    FILE* progress_out = progress_stream(scene.settings.progress);
    const render_settings& s = scene.settings;
    auto compact_for = [&s](uint64_t quads) {
        return s.compact == compact_mode::on || (s.compact == compact_mode::automatic && quads >= s.compact_threshold);
    };
    header_cache headers;
    pass_layout layout = layout_pass(scene, pass, headers);
    built_pass b;
    b.objects.reserve(scene.objects.size());
    uint64_t quads = 0;  // held: each prototype once
    bounds3f world;
    const bool own_bvh = layout.own_bvh, own_compact = layout.own_compact;
    std::vector<int64_t> own_scene(scene.objects.size(), -1);  // index into b.object_scenes
    {
        progress_bar loading(progress_out,
                             "loading " + count_text(scene.objects.size()) +
                                 (scene.objects.size() == 1 ? " object" : " objects"),
                             scene.objects.size() + layout.prototypes.size());
        // Prototypes first: each the prefix of its file at its level, in object space.
        std::vector<const geometry*> prototypes;
        for (const prototype_spec& p : layout.prototypes) {
            const render_object& first = scene.objects[p.first_object];
            const object_plan& planned = layout.objects[p.first_object].planned;
            b.geometries.push_back(load_geometry(headers.reader(p.file), p.plan, planned.params,
                                                 planned.unpruned ? 1.0 : first.area_factor, {}, affine{}, first.fade));
            const geometry& g = *b.geometries.back();
            prototypes.push_back(&g);
            quads += g.prefix.faces.size();
            b.elements_stored += g.prefix.elements.size();
            auto& scene_of = b.object_scenes.emplace_back(
                std::make_unique<embree_scene>(device, compact_for(g.prefix.faces.size())));
            b.compact = b.compact || compact_for(g.prefix.faces.size());
            scene_of->add_quads(g.prefix.faces, g.positions.data(), g.positions.size() - 1, g.face_opacity);
            scene_of->commit();
            loading.add(1);
        }
        for (size_t i = 0; i < scene.objects.size(); ++i) {
            const object_layout& ol = layout.objects[i];
            const geometry* proto = ol.prototype >= 0 ? prototypes[size_t(ol.prototype)] : nullptr;
            b.objects.push_back(load_object(scene.objects[i], scene, ol, headers, proto, b.geometries));
            const loaded_object& o = b.objects.back();
            const geometry& g = *o.geom;
            if (o.instanced) {
                // The prototype's bounds, placed: enough for the shadow offset's scale.
                const bounds3f& local = g.bounds;
                affine xf{scene.objects[i].transform};
                if (!local.empty())
                    for (int corner = 0; corner < 8; ++corner)
                        world.add(xf.apply({corner & 1 ? local.hi.x : local.lo.x, corner & 2 ? local.hi.y : local.lo.y,
                                            corner & 4 ? local.hi.z : local.lo.z}));
                ++b.instances;
            } else {
                quads += g.prefix.faces.size();
                b.elements_stored += o.stats.elements_loaded;
                if (!g.bounds.empty()) world.add(g.bounds.lo), world.add(g.bounds.hi);
                if (own_bvh && !g.prefix.faces.empty()) {
                    own_scene[i] = int64_t(b.object_scenes.size());
                    auto& scene_of = b.object_scenes.emplace_back(std::make_unique<embree_scene>(device, own_compact));
                    b.compact = b.compact || own_compact;
                    scene_of->add_quads(g.prefix.faces, g.positions.data(), g.positions.size() - 1, g.face_opacity);
                    scene_of->commit();
                }
            }
            loading.add(1);
        }
    }
    b.prototypes = layout.prototypes.size();
    for (const auto& g : b.geometries)
        b.vertex_bytes += g->positions.capacity() * sizeof(vec3f) + g->own_vertices.capacity() * sizeof(vertex) +
                          g->own_faces.capacity() * sizeof(face) + g->face_element.capacity() * sizeof(uint32_t);
    // Per file, once however many objects share it: the header and tables
    // (read at open), and every chunk verified.
    for (const auto& [path, reader] : headers.readers) {
        const file_info& info = reader->info();
        b.mapped_bytes += std::min(info.file_bytes, table_bytes(info) + reader->chunks_verified() * info.chunk_bytes);
    }
    uint64_t flat_quads = 0;  // in the top-level BVH
    for (size_t i = 0; i < b.objects.size(); ++i)
        if (!b.objects[i].instanced && own_scene[i] < 0) flat_quads += b.objects[i].geom->prefix.faces.size();
    const bool flat_compact = compact_for(flat_quads);
    b.compact = b.compact || flat_compact;
    b.rtc = std::make_unique<embree_scene>(device, flat_compact);
    for (size_t i = 0; i < b.objects.size(); ++i) {
        // Every object takes one geometry id, its index: a mesh, an instance,
        // or (nothing kept) an empty mesh.
        const loaded_object& o = b.objects[i];
        const geometry& g = *o.geom;
        static constexpr std::array<float, 12> identity{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
        if (o.instanced && !g.prefix.faces.empty())
            b.rtc->add_instance(*b.object_scenes[size_t(layout.objects[i].prototype)], scene.objects[i].transform);
        else if (own_scene[i] >= 0)
            b.rtc->add_instance(*b.object_scenes[size_t(own_scene[i])], identity);  // world space already
        else
            b.rtc->add_quads(o.instanced ? std::span<const face>() : g.prefix.faces, g.positions.data(),
                             o.instanced ? 0 : g.positions.size() - 1,
                             o.instanced ? std::span<const float>() : std::span<const float>(g.face_opacity));
    }
    {
        progress_bar building(progress_out,
                              "building: " + count_text(b.objects.size()) +
                                  (b.objects.size() == 1 ? " object, " : " objects, ") + count_text(quads) + " quads",
                              1000);
        b.rtc->commit(progress_out ? &building : nullptr);
    }
    // Shadow rays leave the surface by a ten-thousandth of the scene's size.
    vec3f e = world.extent();
    b.shadow_epsilon = 1e-4f * std::max({e.x, e.y, e.z, 1e-3f});
    return b;
}

}  // namespace

render_result render(const render_scene& scene) {
    validate(scene);
    render_result result;
    render_stats& st = result.stats;
    const render_settings& s = scene.settings;

    // The memory budget, checked for every pass before anything is built:
    // the pre-pass's unpruned geometry is usually the largest.
    const bool calibrated = std::any_of(scene.objects.begin(), scene.objects.end(), needs_calibration);
    const uint64_t budget = s.memory_budget > 0 ? s.memory_budget : default_memory_budget();
    {
        header_cache headers;
        memory_estimate image_estimate = estimate_pass(scene, pass_kind::image, headers);
        if (calibrated) {
            memory_estimate prepass_estimate = estimate_pass(scene, pass_kind::prepass, headers);
            check_budget(prepass_estimate, budget, true);
            st.estimated_prepass_bytes = prepass_estimate.total();
        }
        check_budget(image_estimate, budget, false);
        st.estimated_bytes = std::max(image_estimate.total(), st.estimated_prepass_bytes);
        st.memory_budget = budget;
    }
    FILE* progress_out = progress_stream(s.progress);
    const bool visible = std::any_of(scene.objects.begin(), scene.objects.end(), [](const render_object& o) {
        return needs_calibration(o) && o.visible_area && o.params.area;
    });
    const int prepass_count = calibrated ? (visible ? 3 : 2) : 0;
    int prepasses_done = 0;
    auto record_memory = [&st](const built_pass& pass) {
        st.vertex_bytes = std::max(st.vertex_bytes, pass.vertex_bytes);
        st.mapped_bytes = std::max(st.mapped_bytes, pass.mapped_bytes);
    };

    embree_device device;
    tbb::task_arena arena(s.threads > 0 ? s.threads : tbb::task_arena::automatic);

    // Calibration (visible area, shaded contrast) by sparse pre-passes over
    // pairs of adjacent pixels, one every prepass_divisor pixels of the full
    // frame (all pixels when it is 1), so that each pixel's
    // footprint, and with it the number of elements it sees, is the image's:
    //  1. the calibrated objects unpruned: coverage C_u and Y per pixel, and
    //     per type the mean shaded colour of hits m_u (the target);
    //  2. pruned with 1/u area scaling: coverage C_p per pixel. Visible area:
    //     if pruned elements overlapped like independent ones, a pixel's
    //     coverage with a further area factor f would be 1 - (1 - C_p)^f
    //     (Poisson); f solves sum(1 - (1 - C_p)^f) = sum(C_u), and the pruned
    //     geometry is rebuilt with it;
    //  3. pruned again (with f), uncorrected: per type the mean shaded colour
    //     m_p, and the pixel noise V_p of the hit colour's luminance over the
    //     pixels the unpruned object covers (V_u likewise from pass 1; see
    //     pixel_noise below).
    // Shaded contrast then maps each hit's colour c to
    //     c' = m_u + alpha (c - m_p),  alpha^2 = V_u / V_p (capped at 1):
    // the pruned object gets the unpruned mean and pixel contrast, measured
    // rather than modelled (equation 16 with measured variances).
    // The pre-passes see the whole frame: with several calibrated objects, they
    // share one factor and one alpha (a per-object split is not done).
    struct calibration {
        image img;                       // the sparse pass
        std::vector<std::vector<vec3f>> mean;  // [object][type]
        std::vector<std::vector<uint8_t>> known;
    };
    auto calibrate = [&](built_pass& pass) {
        // Sparse pairs need room: a frame under two strides is shot whole.
        int stride = s.prepass_divisor;
        if (scene.cam.width < 2 * stride || scene.cam.height < 2 * stride) stride = 1;
        int w = stride == 1 ? scene.cam.width : 2 * std::max(1, scene.cam.width / stride);
        int h = stride == 1 ? scene.cam.height : std::max(1, scene.cam.height / stride);
        pass_sums sums;
        sums.resize(pass.objects);
        pass_input in{&scene, pass.rtc->get(), &pass.objects, w, h, true, false, pass.shadow_epsilon, stride};
        ++prepasses_done;
        progress_bar bar(progress_out,
                         "calibrating (pre-pass " + std::to_string(prepasses_done) + " of " +
                             std::to_string(prepass_count) + ")",
                         uint64_t(h));
        if (progress_out) in.progress = &bar;
        calibration c;
        arena.execute([&] { c.img = render_pass(in, sums); });
        bar.finish();
        device.check("rendering a pre-pass");
        c.mean.resize(pass.objects.size());
        c.known.resize(pass.objects.size());
        for (size_t o = 0; o < pass.objects.size(); ++o) {
            size_t types = sums.shaded[o].size() / 4;
            c.mean[o].assign(types, vec3f{});
            c.known[o].assign(types, 0);
            for (size_t t = 0; t < types; ++t) {
                const double* acc = &sums.shaded[o][4 * t];
                if (acc[3] <= 0) continue;
                c.mean[o][t] = {float(acc[0] / acc[3]), float(acc[1] / acc[3]), float(acc[2] / acc[3])};
                c.known[o][t] = 1;
            }
        }
        return c;
    };
    // Full pre-pass images: every neighbour pair (calibration.h's pixel_noise).
    const double background_y = luminance(s.background);
    const bool dense = s.prepass_divisor == 1 || scene.cam.width < 2 * s.prepass_divisor ||
                       scene.cam.height < 2 * s.prepass_divisor;
    render_scene adjusted = scene;
    calibration reference, first;
    double area_factor = 1;
    if (calibrated) {
        auto start = clock_type::now();
        {
            built_pass pre;
            arena.execute([&] { pre = build_pass(scene, device, pass_kind::prepass); });
            st.build_seconds += seconds_since(start);
            record_memory(pre);
            start = clock_type::now();
            reference = calibrate(pre);
            st.prepass_seconds += seconds_since(start);
        }  // the unpruned geometry is released before the pruned is loaded
        if (visible) {
            start = clock_type::now();
            built_pass trial;
            arena.execute([&] { trial = build_pass(scene, device, pass_kind::image); });
            st.build_seconds += seconds_since(start);
            record_memory(trial);
            start = clock_type::now();
            first = calibrate(trial);
            st.prepass_seconds += seconds_since(start);
            area_factor = solve_area_factor(reference.img, first.img);
            for (size_t o = 0; o < adjusted.objects.size(); ++o) {
                render_object& spec = adjusted.objects[o];
                // An object the view does not prune (u = 1) keeps its geometry.
                if (needs_calibration(spec) && spec.visible_area && spec.params.area &&
                    trial.objects[o].plan.region.u < 1)
                    spec.area_factor *= area_factor;
            }
        }
    }

    auto start = clock_type::now();
    built_pass main_pass;
    arena.execute([&] { main_pass = build_pass(adjusted, device, pass_kind::image); });
    st.build_seconds += seconds_since(start);
    record_memory(main_pass);
    if (calibrated) {
        start = clock_type::now();
        calibration pruned = calibrate(main_pass);
        st.prepass_seconds += seconds_since(start);
        // alpha in [0, 1] that brings the pruned image's pixel noise to the
        // unpruned one's (the closest, where coverage noise alone exceeds it).
        noise_curve ref_noise = pixel_noise(reference.img, reference.img, background_y, dense);
        noise_curve now = pixel_noise(reference.img, pruned.img, background_y, dense);
        double v_ref = ref_noise.at(1), v_now = now.at(1);
        bool measured = ref_noise.pairs > 0 && now.pairs > 0;
        double alpha = measured ? solve_alpha(now, v_ref) : 1;
        for (size_t o = 0; o < main_pass.objects.size(); ++o) {
            loaded_object& obj = main_pass.objects[o];
            if (!needs_calibration(scene.objects[o]) || obj.plan.region.u >= 1) {
                if (obj.contrast == contrast_mode::shaded) obj.contrast = contrast_mode::off;  // unpruned
                continue;
            }
            obj.stats.area_factor = obj.plan.area ? adjusted.objects[o].area_factor : 1;
            double by_inverse_u = first.img.rgba.empty() ? coverage_of(pruned.img) : coverage_of(first.img);
            obj.stats.prepass_coverage = {coverage_of(reference.img), by_inverse_u, coverage_of(pruned.img)};
            obj.stats.prepass_variance = {v_ref, v_now};
            if (obj.contrast != contrast_mode::shaded) continue;
            obj.mean_shaded = reference.mean[o];
            obj.mean_pruned = pruned.mean[o];
            obj.mean_known.assign(obj.mean_shaded.size(), 0);
            for (size_t t = 0; t < obj.mean_known.size() && t < pruned.known[o].size(); ++t)
                obj.mean_known[t] = reference.known[o][t] && pruned.known[o][t];
            obj.stats.mean_shaded = obj.mean_shaded;
            obj.stats.mean_pruned = obj.mean_pruned;
            // Too small on screen to measure (no fully covered neighbours): equation 17's alpha.
            double a = measured ? alpha : obj.stats.alpha;
            obj.shade_alpha = float(a);
            obj.stats.alpha = a;
        }
    }

    start = clock_type::now();
    pass_sums sums;
    sums.resize(main_pass.objects);
    pass_input in{&scene,         main_pass.rtc->get(), &main_pass.objects, scene.cam.width, scene.cam.height,
                  false,          s.count_elements,     main_pass.shadow_epsilon};
    progress_bar bar(progress_out, "rendering", uint64_t(scene.cam.height));
    if (progress_out) in.progress = &bar;
    arena.execute([&] { result.img = render_pass(in, sums); });
    bar.finish();
    device.check("rendering");
    st.render_seconds = seconds_since(start);

    for (size_t o = 0; o < main_pass.objects.size(); ++o) {
        object_render_stats os = main_pass.objects[o].stats;
        if (s.count_elements) {
            os.counted_pixels = sums.counted_pixels[o];
            os.counted_k = os.counted_pixels > 0 ? sums.counted[o] / double(os.counted_pixels) : 0;
            os.effective_k = os.counted_pixels > 0 ? sums.effective[o] / double(os.counted_pixels) : 0;
        }
        st.elements_total += os.elements_total;
        st.elements_loaded += os.elements_loaded;
        st.triangles += os.triangles;
        st.objects.push_back(std::move(os));
    }
    st.rays = sums.rays;
    st.rays_per_second = st.render_seconds > 0 ? double(sums.rays) / st.render_seconds : 0;
    st.embree_bytes = uint64_t(std::max<int64_t>(0, device.bytes_peak()));
    st.embree_bytes_current = uint64_t(std::max<int64_t>(0, device.bytes_current()));
    st.peak_rss_bytes = peak_rss_bytes();
    st.compact = main_pass.compact;
    st.prototypes = main_pass.prototypes;
    st.instances = main_pass.instances;
    st.elements_stored = main_pass.elements_stored;
    st.counted = s.count_elements;
    st.spp = s.spp;
    st.width = scene.cam.width;
    st.height = scene.cam.height;
    return result;
}

}  // namespace sprune
