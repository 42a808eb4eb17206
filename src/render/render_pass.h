// Internal to the renderer: one pass, built and shot. build_pass.cpp loads
// a pass's objects (pruned prefixes, flattened or as instances of shared
// prototypes) and builds the Embree scene over them; render_pass.cpp shoots
// its image and adds up what the calibration and counting measure. render()
// (render.cpp) runs the pre-passes and the image pass through them.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <cmath>
#include <memory>
#include <numbers>
#include <vector>

#include "embree_scene.h"
#include "packed_faces.h"
#include "render_detail.h"
#include "sprune/file.h"
#include "sprune/random.h"
#include "sprune/render/image.h"
#include "sprune/render/progress.h"
#include "sprune/render/render.h"

namespace sprune::render_detail {

// The per-pixel sample generator (random.h), seeded by (seed, pixel index).
struct pixel_rng {
    splitmix64 bits;
    pixel_rng(uint64_t seed, uint64_t pixel)
        : bits{splitmix64_mix(seed * splitmix64_increment + splitmix64_mix(pixel))} {}
    float next() { return bits.next_float(); }  // uniform in [0, 1)
};

// A random order of the n strata of one pixel's samples, from its own
// generator: sample k takes stratum order[k] of the lens (m x m) and of the
// shutter (m m intervals), so that each dimension is stratified and the
// pairing with the film's strata is random (distribution ray tracing's
// uncorrelated strata).
inline void shuffle_strata(std::vector<uint16_t>& order, int n, pixel_rng& rng) {
    order.resize(size_t(n));
    for (int k = 0; k < n; ++k) order[size_t(k)] = uint16_t(k);
    for (int k = n - 1; k > 0; --k) {
        const int other = std::min(k, int(rng.next() * float(k + 1)));
        std::swap(order[size_t(k)], order[size_t(other)]);
    }
}

// The camera's film: a ray direction for each position on it, and with a
// thin lens, a ray through each point of the lens too.
struct camera_frame {
    vec3f origin, forward, right, up;
    float tan_half_y, tan_half_x;
    float lens_radius, focus;
    int width, height;

    camera_frame(const camera& c, int w, int h) : width(w), height(h) {
        origin = c.position;
        forward = normalize(c.look_at - c.position);
        right = normalize(cross(forward, c.up));
        up = cross(right, forward);
        tan_half_y = float(std::tan(c.fov_deg * std::numbers::pi / 360));
        tan_half_x = tan_half_y * float(w) / float(h);
        lens_radius = float(c.lens_radius);
        focus = float(c.focus());
    }
    // Film position in pixels, (0, 0) the top left corner.
    vec3f direction(float px, float py) const {
        float sx = (2 * px / float(width) - 1) * tan_half_x;
        float sy = (1 - 2 * py / float(height)) * tan_half_y;
        return normalize(forward + right * sx + up * sy);
    }
    // The ray through film position (px, py) and the lens at (lx, ly) of the
    // unit disc: from that point of the lens toward where the pinhole ray
    // meets the plane in focus, so that the plane is sharp and a point at
    // depth d spreads over 2 lens_radius |1/d - 1/focus| of the film's
    // tangent units (camera::lens_radius).
    void ray(float px, float py, float lx, float ly, vec3f& org, vec3f& dir) const {
        dir = direction(px, py);
        org = origin;
        if (!(lens_radius > 0)) return;
        const vec3f in_focus = origin + dir * (focus / dot(dir, forward));
        org = origin + (right * lx + up * ly) * lens_radius;
        dir = normalize(in_focus - org);
    }
    // The inverse of direction(): the film position (px, py) of a point in
    // front of the camera; false where it is not in front by more than float
    // error, or its position is not finite.
    bool film_position(vec3f p, float& px, float& py) const {
        const vec3f d = p - origin;
        const float depth = dot(d, forward);
        if (!(depth > 1e-6f * std::max(1.0f, length(d)))) return false;
        px = (dot(d, right) / depth / tan_half_x + 1) * 0.5f * float(width);
        py = (1 - dot(d, up) / depth / tan_half_y) * 0.5f * float(height);
        return std::isfinite(px) && std::isfinite(py);
    }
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
    // Packed (pack()): the faces' corners in packed, positions released.
    bool is_packed = false;
    packed_faces packed;
    // Computed once (finish()), not per instance: thousands of instances share it.
    bounds3f bounds;         // of positions
    uint64_t triangles = 0;  // quads count twice

    void finish() {
        for (size_t v = 0; v + 1 < positions.size(); ++v) bounds.add(positions[v]);
        for (const face& f : prefix.faces) triangles += f.is_triangle() ? 1 : 2;
    }

    // Packs the faces (packed_faces.h) and releases the positions; bounds
    // and triangles stay as finish() found them.
    void pack(const packing_view& view) {
        packed = pack_faces(prefix.faces, positions.data(), view);
        if (!face_opacity.empty()) packed.opacity = face_opacity.data();
        std::vector<vec3f>().swap(positions);
        is_packed = true;
    }

    // The file's colour at a hit on face face_index with Embree's u, v:
    // Embree's quad is the triangles (v0, v1, v3) and (v2, v3, v1), the
    // second's u, v mirrored to 1 - u, 1 - v, so it is interpolated linearly
    // in the triangle that was hit.
    vec3f color_at(uint32_t face_index, float u, float v) const {
        const face& f = prefix.faces[face_index];
        const vertex* vs = prefix.vertices.data();
        return u + v <= 1 ? vs[f.v[0]].color * (1 - u - v) + vs[f.v[1]].color * u + vs[f.v[3]].color * v
                          : vs[f.v[2]].color * (u + v - 1) + vs[f.v[1]].color * (1 - v) + vs[f.v[3]].color * (1 - u);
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

// Reads and prunes a prefix: the plan's kept elements, their area scaled by
// it (exact area and a further area factor applied first), with the
// object's variation, then moved by xf (build_pass.cpp; calibrate.cpp builds
// its levels through it, so that they are the renderer's geometry).
std::unique_ptr<geometry> load_geometry(std::shared_ptr<sprune_reader> reader, prune_plan plan,
                                        const prune_params& params, double area_factor,
                                        const element_variation& variation, const affine& xf, fade_mode fade);

// One object of a pass: its geometry (its own, or its prototype's) and what
// is applied to it per hit.
struct loaded_object {
    const geometry* geom = nullptr;  // owned by the pass
    prune_plan plan;                 // the object's: its geometry's, with its own alpha
    bool instanced = false;
    std::array<float, 9> normal_matrix{};  // instances: object to world for normals (affine::normal_matrix)
    // A moving object (render_object::motion): its transform's steps over
    // the shutter; it is drawn as a motion-blur instance, its normals turned
    // by the transform at the ray's time.
    std::vector<std::array<float, 12>> motion;
    float albedo_alpha = 1;  // albedo contrast (equation 8) applied per hit to the file's colours
    contrast_mode contrast = contrast_mode::off;
    float shade_alpha = 1;                  // shaded contrast: alpha applied to shaded colours
    std::vector<vec3f> mean_shaded;         // shaded contrast: per type, the unpruned mean (the target)
    std::vector<vec3f> mean_pruned;         // shaded contrast: per type, the pruned mean (the origin)
    std::vector<uint8_t> mean_known;        // per type: the pre-pass saw it
    // Per type, what albedo contrast pulls toward, where not the file's type
    // means: the table's mean albedo of the hits this view sees.
    std::vector<vec3f> albedo_means;
    // A lone object with a table's shaded contrast: alpha applied to the
    // image afterwards, around the local mean hit colour the image itself has
    // (render.cpp's contrast_about_local_mean); 1: none.
    double image_alpha = 1;
    object_render_stats stats;

    // The albedo at a hit: the file's, corrected by the object's alpha.
    vec3f albedo(vec3f c, uint32_t face_index) const {
        if (albedo_alpha == 1) return c;
        const auto& means = albedo_means.empty() ? geom->plan.type_means : albedo_means;
        const uint16_t type = geom->type_of_face(face_index);
        if (means.empty()) return c;
        vec3f mean = means[type < means.size() ? type : 0];
        return c * albedo_alpha + mean * (1 - albedo_alpha);
    }
    vec3f normal_to_world(vec3f n, float time) const {
        if (!instanced && motion.empty()) return n;
        const std::array<float, 9> m = motion.empty() ? normal_matrix : affine{motion_transform(motion, time)}.normal_matrix();
        return {m[0] * n.x + m[1] * n.y + m[2] * n.z, m[3] * n.x + m[4] * n.y + m[5] * n.z,
                m[6] * n.x + m[7] * n.y + m[8] * n.z};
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
    std::vector<double> share_squared;        // [object]: sum of sum(w_i^2)
    std::vector<uint64_t> counted_pixels;     // [object]
    uint64_t rays = 0;

    void resize(const std::vector<loaded_object>& objects) {
        shaded.resize(objects.size());
        for (size_t o = 0; o < objects.size(); ++o)
            shaded[o].assign(4 * std::max<size_t>(1, objects[o].geom->reader->info().types.size()), 0.0);
        counted.assign(objects.size(), 0.0);
        effective.assign(objects.size(), 0.0);
        share_squared.assign(objects.size(), 0.0);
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
            share_squared[o] += row.share_squared[o];
            counted_pixels[o] += row.counted_pixels[o];
        }
        rays += row.rays;
    }
};

// A pass to shoot: the scene and its Embree scene, the size of the image, and
// what to add up besides it.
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
    // stride 1: the pass's pixel (0, 0) is the frame's (x0, y0) (a tile's corner).
    int x0 = 0, y0 = 0;
    // A shading pre-pass that blends fading faces as the image pass does, its
    // sums weighted by each layer's share (else each sample's one hit, a
    // fading face kept or passed by a draw).
    bool blend = false;
};

// Shoots a pass: its image, and what it adds up added to totals (render_pass.cpp).
image render_pass(const pass_input& in, pass_sums& totals);

// A built pass: its objects and the Embree scene over them.
struct built_pass {
    std::vector<std::unique_ptr<geometry>> geometries;  // prototypes and flattened objects' own
    std::vector<std::unique_ptr<embree_scene>> object_scenes;  // prototypes', then flattened objects' own
    std::vector<loaded_object> objects;
    std::unique_ptr<embree_scene> rtc;
    bool compact = false;  // any of its BVHs built compact
    uint64_t packed_faces_8bit = 0, packed_faces_16bit = 0;  // faces packed (packed_faces.h), by corner size
    float shadow_epsilon = 0;
    uint64_t vertex_bytes = 0, mapped_bytes = 0;  // measured: the vertex copies, the file bytes touched
    uint64_t prototypes = 0, instances = 0, elements_stored = 0;
    uint64_t culled = 0;  // a tile's pass: the objects not loaded (cull_for_tile)
};

// Loads a pass's objects as layout_pass places them and builds the Embree
// scene over them (build_pass.cpp).
built_pass build_pass(const render_scene& scene, embree_device& device, pass_kind pass);

}  // namespace sprune::render_detail
