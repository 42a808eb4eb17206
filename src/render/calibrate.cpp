// Measuring a file's calibration table (sprune/calibrate.h): orthographic
// views of the object from directions over the whole sphere, unpruned and
// pruned at each level, traced through the renderer's own geometry
// (load_geometry, or build_strands for strands) and Embree.
// docs/calibration.md gives the reasoning.
#include "sprune/render/calibrate.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <span>

#include "curves.h"
#include "render_pass.h"
#include "sprune/prune.h"
#include "sprune/random.h"

namespace sprune {

namespace {

using namespace render_detail;

// The orthographic view along -d of the object's bounding sphere.
struct view_frame {
    vec3f d, e1, e2, centre;
    float radius = 1;
    vec3f origin(float sx, float sy) const {
        return centre + e1 * (sx * radius) + e2 * (sy * radius) + d * (2 * radius);
    }
};

view_frame frame_of(vec3f d, vec3f centre, float radius) {
    view_frame f;
    f.d = d;
    vec3f helper = std::fabs(d.z) < 0.9f ? vec3f{0, 0, 1} : vec3f{1, 0, 0};
    f.e1 = normalize(cross(helper, d));
    f.e2 = cross(d, f.e1);
    f.centre = centre;
    f.radius = radius;
    return f;
}

// A uniform draw in [0, 1) from a key: the sample patterns depend on the
// direction, cell and purpose alone (the same across builds, so that two
// builds' coverages differ by geometry, not by sampling).
float draw(uint64_t key) { return float(splitmix64_mix(key) >> 40) * 0x1.0p-24f; }

// A primary ray's closest hit as Embree reports it: its face (a strand's
// hit: its strand, the element), distance, barycentrics and geometric
// normal, and Embree's primitive and geometry. What it shows
// (tracer::surface_of) and its element are read where they are needed.
struct traced {
    bool hit = false;
    uint32_t face = 0;
    float t = 0, u = 0, v = 0;
    vec3f ng;
    unsigned prim = 0, geom = 0;
};

// What a hit shows: its albedo and normal (toward the viewer), or a strand's
// unit tangent.
struct surface {
    vec3f albedo, normal;
};

// One build's geometry as the views trace it: polygons (g) or strands (sg).
struct tracer {
    RTCScene scene;
    const geometry* g;
    const strand_geometry* sg;
    uint64_t* rays;
    // Scratch of lit_by, kept between calls.
    std::vector<vec3f> lit_origins{};
    std::vector<size_t> lit_facing{};
    std::vector<uint8_t> lit_visible{};
    std::vector<uint32_t> lit_ids{};

    // One ray (tnear 0), Embree's single-ray kernel: its barycentrics (the
    // albedo's weights) are rounded otherwise than its packet kernels'.
    traced trace(vec3f org, vec3f dir, float tfar) const {
        RTCIntersectContext context;
        rtcInitIntersectContext(&context);
        RTCRayHit rh{};
        rh.ray.org_x = org.x, rh.ray.org_y = org.y, rh.ray.org_z = org.z;
        rh.ray.dir_x = dir.x, rh.ray.dir_y = dir.y, rh.ray.dir_z = dir.z;
        rh.ray.tnear = 0, rh.ray.tfar = tfar, rh.ray.mask = ~0u, rh.ray.id = no_id();
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(scene, &context, &rh);
        ++*rays;
        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return {};
        return {true,        face_of(rh.hit.geomID, rh.hit.primID), rh.ray.tfar, rh.hit.u, rh.hit.v,
                {rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z}, rh.hit.primID, rh.hit.geomID};
    }
    uint32_t face_of(unsigned geom, unsigned prim) const { return sg ? sg->element_of(geom, prim) : prim; }
    uint32_t element_of(uint32_t face) const { return sg ? face : g->element_of_face(face); }
    size_t type_of(const traced& h) const { return sg ? sg->type_of(h.geom, h.prim) : g->type_of_face(h.face); }
    const bounds3f& bounds() const { return sg ? sg->bounds : g->bounds; }
    // The id a ray that leaves no strand carries (strand_geometry's filter).
    uint32_t no_id() const { return sg ? strand_geometry::no_strand : 0; }
    // Rays origins[at, at + 16) along dir (tnear 0, tfar) as a packet, the
    // lanes past the end masked off; how many are real.
    // Each ray's id ids[i] (a shadow ray's strand), or id where ids is empty.
    static size_t load_packet(std::span<const vec3f> origins, size_t at, vec3f dir, float tfar, int* valid,
                              RTCRay16& r, uint32_t id, std::span<const uint32_t> ids = {}) {
        const size_t n = std::min<size_t>(16, origins.size() - at);
        for (size_t i = 0; i < 16; ++i) {
            const size_t k = at + std::min(i, n - 1);
            const vec3f o = origins[k];
            valid[i] = i < n ? -1 : 0;
            r.org_x[i] = o.x, r.org_y[i] = o.y, r.org_z[i] = o.z;
            r.dir_x[i] = dir.x, r.dir_y[i] = dir.y, r.dir_z[i] = dir.z;
            r.tnear[i] = 0, r.tfar[i] = tfar, r.time[i] = 0;
            r.mask[i] = ~0u, r.id[i] = ids.empty() ? id : ids[k], r.flags[i] = 0;
        }
        return n;
    }
    // The faces that rays along one direction from origins close together
    // (a pixel's samples) hit first, 16 to a packet: the same faces and
    // distances as one ray at a time, not the same barycentrics (trace's).
    void faces_hit(std::span<const vec3f> origins, vec3f dir, float tfar, std::vector<traced>& hits) const {
        hits.resize(origins.size());
        for (size_t at = 0; at < origins.size(); at += 16) {
            alignas(64) int valid[16];
            alignas(64) RTCRayHit16 rh;
            const size_t n = load_packet(origins, at, dir, tfar, valid, rh.ray, no_id());
            for (size_t i = 0; i < 16; ++i) rh.hit.geomID[i] = rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
            RTCIntersectContext context;
            rtcInitIntersectContext(&context);
            rtcIntersect16(valid, scene, &context, &rh);
            for (size_t i = 0; i < n; ++i) {
                traced& h = hits[at + i];
                h = {};
                if (rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) continue;
                h.hit = true, h.face = face_of(rh.hit.geomID[i], rh.hit.primID[i]), h.t = rh.ray.tfar[i];
                h.ng = {rh.hit.Ng_x[i], rh.hit.Ng_y[i], rh.hit.Ng_z[i]};
                h.prim = rh.hit.primID[i], h.geom = rh.hit.geomID[i];
            }
            *rays += n;
        }
    }
    // As the renderer reads a hit (render_pass.cpp, curves.cpp), h from trace.
    surface surface_of(const traced& h, vec3f dir) const {
        surface out;
        if (sg) {
            const strand_hit s = sg->hit(h.geom, h.prim, h.u);
            out.albedo = s.albedo, out.normal = s.tangent;
            return out;
        }
        out.albedo = g->color_at(h.face, h.u, h.v);
        out.normal = normalize(h.ng);
        if (dot(out.normal, dir) > 0) out.normal = out.normal * -1.0f;  // two-sided, toward the viewer
        return out;
    }
    // Where a hit's shadow rays start: off a face along its normal; on a
    // strand at the hit (its own strand does not stop them).
    vec3f start_of(vec3f p, const surface& s, float t, float epsilon) const {
        return sg ? p : p + s.normal * (epsilon + 4e-6f * t);
    }
    // What a hit of albedo luminance lum reflects toward the eye from a sun
    // of colour 1 along l, where the sun sees it (lum times the cosine on a
    // face; a strand's Kajiya-Kay diffuse and highlight); and whether a
    // shadow ray is worth tracing (a face turned away gets nothing).
    bool faces(vec3f normal, vec3f l) const { return sg || dot(normal, l) > 0; }
    double sunlight(vec3f normal, double lum, vec3f l, vec3f eye) const {
        if (sg) {
            const strand_shading k = kajiya_kay(normal, l, eye);
            return lum * k.diffuse + strand_specular * k.highlight;
        }
        const float cosine = dot(normal, l);
        return cosine > 0 ? lum * cosine : 0.0;
    }
    // Shadow rays toward one direction from many origins, 16 to a packet:
    // neighbouring origins toward one sun are coherent, which Embree's
    // packet kernels trace for less than one at a time. visible[i] is
    // whether origins[i] sees dir up to tfar (its tfar not set to -inf by a hit).
    void visible_toward(std::span<const vec3f> origins, vec3f dir, std::vector<uint8_t>& visible,
                        float tfar = INFINITY, std::span<const uint32_t> ids = {}) const {
        visible.resize(origins.size());
        for (size_t at = 0; at < origins.size(); at += 16) {
            alignas(64) int valid[16];
            alignas(64) RTCRay16 rays16;
            const size_t n = load_packet(origins, at, dir, tfar, valid, rays16, no_id(), ids);
            shadow_context context;
            rtcOccluded16(valid, scene, &context.rtc, &rays16);
            for (size_t i = 0; i < n; ++i) visible[at + i] = !(rays16.tfar[i] < 0);
            *rays += n;
        }
    }
    // lit[i * directions.size() + j]: whether hit i (its .normal, the
    // .start of its shadow rays and the .id they carry) faces direction j
    // and sees along it; each direction's shadow rays traced together
    // (visible_toward).
    template <class Hit>
    void lit_by(const std::vector<Hit>& hits, std::span<const vec3f> directions, std::vector<uint8_t>& lit) {
        const size_t D = directions.size();
        lit.assign(hits.size() * D, 0);
        for (size_t j = 0; j < D; ++j) {
            lit_origins.clear(), lit_facing.clear(), lit_ids.clear();
            for (size_t i = 0; i < hits.size(); ++i)
                if (faces(hits[i].normal, directions[j]))
                    lit_origins.push_back(hits[i].start), lit_facing.push_back(i), lit_ids.push_back(hits[i].id);
            visible_toward(lit_origins, directions[j], lit_visible, INFINITY, lit_ids);
            for (size_t i = 0; i < lit_facing.size(); ++i) lit[lit_facing[i] * D + j] = lit_visible[i];
        }
    }
};

// The range of a stored area factor.
constexpr double min_factor = 1.0 / 64, max_factor = 64;

// The fewest pairs of adjacent covered pixels a view's detail is
// measured from (its relative error about 1 / sqrt(pairs / 2)).
constexpr uint64_t min_detail_pairs = 8;
// The coverage both pixels of a measured pair need.
constexpr double min_detail_coverage = 0.5;

// The suns the detail is shaded under: the upper half of an 8-direction
// Fibonacci sphere (in the object's frame, z up).
constexpr size_t detail_sun_count = 4;
const std::vector<vec3f>& detail_suns() {
    static const std::vector<vec3f> suns = [] {
        std::vector<vec3f> up;
        for (vec3f v : sphere_directions(8))
            if (v.z > 0) up.push_back(v);
        if (up.size() != detail_sun_count) throw error("calibrate: the detail's suns are not 4");
        return up;
    }();
    return suns;
}

// What one view of one build measures.
struct view_measure {
    double coverage = 0;
    std::vector<double> hits, albedo, lum, sunlit;  // [T], [T][3], [T], [T][D]
    std::vector<double> k, k_effective;             // [F]
    // [F] each: the pixel pairs' whole detail (0: too few pairs), its flat
    // and colour parts (calibration_table.h).
    std::vector<double> detail, detail_flat, detail_colour;
    uint64_t rays = 0;
};

struct measure_setup {
    const calibrate_params* params;
    const std::vector<vec3f>* directions;
    const std::vector<float>* footprints;
    vec3f centre;
    float radius;
    bounds3f bounds;  // the unpruned object's
    float margin;     // in view-plane units: how far the largest survivors reach past them
    double element_size;
    float shadow_epsilon;
    size_t types;
};

view_measure measure_view(const measure_setup& m, RTCScene scene, const geometry* g, const strand_geometry* sg,
                          size_t d, bool full, int shading_resolution) {
    view_measure out;
    tracer tr{scene, g, sg, &out.rays};
    const view_frame fr = frame_of((*m.directions)[d], m.centre, m.radius);
    const vec3f dir = fr.d * -1.0f, eye = fr.d;
    const float tfar = 4 * m.radius;
    const int R = m.params->resolution;
    const size_t D = m.directions->size(), T = m.types, F = m.footprints->size();
    // The samples cover the object's projected bounds (with the margin) rather
    // than its whole square, most of which a plant leaves empty: the same rays
    // see several times more of it.
    float lo[2] = {1, 1}, hi[2] = {-1, -1};
    auto include = [&](const bounds3f& box, float margin) {
        if (box.empty()) return;
        for (int corner = 0; corner < 8; ++corner) {
            const vec3f c = box.corner(corner) - m.centre;
            const float along[2] = {dot(c, fr.e1) / m.radius, dot(c, fr.e2) / m.radius};
            for (int a = 0; a < 2; ++a)
                if (std::isfinite(along[a]))
                    lo[a] = std::min(lo[a], along[a] - margin), hi[a] = std::max(hi[a], along[a] + margin);
        }
    };
    include(m.bounds, m.margin);
    // Survivors the margin does not reach (elongated elements grown about a
    // pivot at one end, a large area factor, a type much larger than the
    // mean): the build's own bounds widen the rectangle, so nothing the
    // build holds goes unsampled. A build inside the margin leaves it as is.
    include(tr.bounds(), 0);
    for (int a = 0; a < 2; ++a) lo[a] = std::max(-1.0f, lo[a]), hi[a] = std::min(1.0f, hi[a]);
    const float width = hi[0] - lo[0], height = hi[1] - lo[1];
    auto at = [&](int x, int y, float jx, float jy, int n) {
        return std::pair<float, float>{lo[0] + width * (x + jx) / n, lo[1] + height * (y + jy) / n};
    };
    // The coverage grid: whether each cell's jittered sample hits anything
    // (an occlusion test: any hit, not the first), 4 x 4 neighbouring cells
    // to a packet; counted row by row.
    std::vector<uint32_t> tile_cells;
    std::vector<vec3f> tile_origins;
    std::vector<std::pair<float, float>> positions(size_t(R) * size_t(R));  // by cell
    for (int ty = 0; ty < R; ty += 4)
        for (int tx = 0; tx < R; tx += 4)
            for (int y = ty; y < std::min(R, ty + 4); ++y)
                for (int x = tx; x < std::min(R, tx + 4); ++x) {
                    const uint64_t key = (uint64_t(d) * R + y) * R + x;
                    const uint32_t cell = uint32_t(y) * uint32_t(R) + uint32_t(x);
                    positions[cell] = at(x, y, draw(key * 4 + 0), draw(key * 4 + 1), R);
                    tile_cells.push_back(cell);
                    tile_origins.push_back(fr.origin(positions[cell].first, positions[cell].second));
                }
    std::vector<uint8_t> clear;  // by tile_cells' order
    tr.visible_toward(tile_origins, dir, clear, tfar);
    std::vector<uint8_t> cell_hit(positions.size());
    for (size_t i = 0; i < tile_cells.size(); ++i) cell_hit[tile_cells[i]] = !clear[i];
    std::vector<std::pair<float, float>> hit_cells;  // view-plane positions of hits
    uint64_t hit_count = 0;
    for (size_t cell = 0; cell < positions.size(); ++cell) {
        if (!cell_hit[cell]) continue;
        ++hit_count;
        if (full) hit_cells.push_back(positions[cell]);
    }
    // As a fraction of the whole square (side 2).
    out.coverage = double(hit_count) / (double(R) * R) * (double(width) * height / 4);
    if (!full) return out;

    // Shading: every hit of a finer grid of its own (S x S jittered samples of
    // the same square), each with a shadow ray toward every direction. The
    // pruned-over-unpruned shift of the mean shaded colour is a difference of
    // two estimates whose hits are mostly different leaves, and the sunlit
    // part rests on the few visible hits that see the sun: the coverage
    // grid's hits alone leave it a few percent off.
    out.hits.assign(T, 0), out.albedo.assign(3 * T, 0), out.lum.assign(T, 0), out.sunlit.assign(T * D, 0);
    // The hits first, then each direction's shadow rays in packets, then the
    // sums in the hits' order.
    const int S = shading_resolution;
    struct shading_hit {
        vec3f start, normal;
        double lum;
        size_t type;
        uint32_t id;  // its shadow rays' (a strand's own)
    };
    std::vector<shading_hit> shading_hits;
    for (int y = 0; y < S; ++y)
        for (int x = 0; x < S; ++x) {
            const uint64_t key = (uint64_t(d) * S + y) * S + x;
            const auto [sx, sy] = at(x, y, draw(key * 4 + 2), draw(key * 4 + 3), S);
            const vec3f org = fr.origin(sx, sy);
            const traced h = tr.trace(org, dir, tfar);
            if (!h.hit) continue;
            const surface hs = tr.surface_of(h, dir);
            const size_t type = std::min<size_t>(tr.type_of(h), T - 1);
            out.hits[type] += 1;
            out.albedo[3 * type] += hs.albedo.x, out.albedo[3 * type + 1] += hs.albedo.y, out.albedo[3 * type + 2] += hs.albedo.z;
            const double lum = luminance(hs.albedo);
            out.lum[type] += lum;
            const vec3f p = org + dir * h.t;
            shading_hits.push_back({tr.start_of(p, hs, h.t, m.shadow_epsilon), hs.normal, lum, type,
                                    sg ? h.face : tr.no_id()});
        }
    std::vector<uint8_t> lit;  // [hit][direction]
    tr.lit_by(shading_hits, *m.directions, lit);
    for (size_t i = 0; i < shading_hits.size(); ++i) {
        const shading_hit& h = shading_hits[i];
        for (size_t j = 0; j < D; ++j)
            if (lit[i * D + j]) out.sunlit[h.type * D + j] += tr.sunlight(h.normal, h.lum, (*m.directions)[j], eye);
    }
    // k: distinct elements of fully covered pixels, footprint by footprint,
    // pixels centred on hits spread over the view. Detail: each pixel's
    // coverage and mean shaded luminance against its neighbour's one pixel
    // over (its own samples), where both are at least half covered.
    out.k.assign(F, 0);
    out.k_effective.assign(F, 0);
    out.detail.assign(F, 0);
    out.detail_flat.assign(F, 0);
    out.detail_colour.assign(F, 0);
    const int K = m.params->k_samples;
    const size_t pixel_stride = std::max<size_t>(1, hit_cells.size() / size_t(std::max(1, m.params->k_pixels)));
    const int KD = m.params->detail_samples;
    const size_t detail_stride = std::max<size_t>(1, hit_cells.size() / size_t(std::max(1, m.params->detail_pixels)));
    std::vector<uint32_t> seen;                                   // a pixel's samples' faces
    std::vector<std::pair<uint32_t, uint32_t>> seen_elements;  // (element, samples)
    std::vector<vec3f> pixel_origins;  // a pixel's samples
    std::vector<traced> pixel_hits;
    const std::vector<vec3f>& suns = detail_suns();
    struct pixel_hit {
        vec3f start, normal;
        double lum;
        uint32_t id;
    };
    struct measured_pixel {
        size_t first, count;  // its hits in pair_hits
        double coverage;
    };
    struct pixel_shade {
        double coverage = 0;
        double shaded[detail_sun_count] = {};
    };
    std::vector<pixel_hit> pair_hits;
    std::vector<std::pair<measured_pixel, measured_pixel>> measured;  // (here, next)
    std::vector<uint8_t> hit_lit;                                      // [pair hit][sun]
    for (size_t f = 0; f < F; ++f) {
        const double side = (*m.footprints)[f] * m.element_size / m.radius;  // in view-plane units
        double sum = 0, sum_effective = 0, sum_detail = 0, sum_flat = 0, sum_colour = 0;
        uint64_t pixels = 0, pairs = 0;
        // k: a pixel's K x K samples; stops at the first miss (not fully covered).
        for (size_t i = pixel_stride / 2; i < hit_cells.size(); i += pixel_stride) {
            seen.clear();
            bool full_pixel = true;
            // A packet's worth at a time (a packet of the first miss traced whole).
            for (int first = 0; first < K * K && full_pixel; first += 16) {
                pixel_origins.clear();
                for (int s = first; s < std::min(K * K, first + 16); ++s) {
                    const int a = s / K, b = s % K;
                    const uint64_t key = ((((uint64_t(d) * F + f) * hit_cells.size() + i) * K + a) * K + b) * 2;
                    float sx = hit_cells[i].first + float(side * ((a + draw(key)) / K - 0.5));
                    float sy = hit_cells[i].second + float(side * ((b + draw(key + 1)) / K - 0.5));
                    pixel_origins.push_back(fr.origin(sx, sy));
                }
                tr.faces_hit(pixel_origins, dir, tfar, pixel_hits);
                for (const traced& h : pixel_hits) {
                    if (!h.hit) {
                        full_pixel = false;
                        break;
                    }
                    seen.push_back(h.face);
                }
            }
            if (!full_pixel) continue;
            // The samples' elements in order, counted: each face seen once
            // looked up (a few faces make a pixel's hundreds of samples).
            std::sort(seen.begin(), seen.end());
            seen_elements.clear();
            for (size_t a = 0; a < seen.size();) {
                size_t b = a;
                while (b < seen.size() && seen[b] == seen[a]) ++b;
                seen_elements.push_back({tr.element_of(seen[a]), uint32_t(b - a)});
                a = b;
            }
            std::sort(seen_elements.begin(), seen_elements.end());
            double distinct = 0, sum_w2 = 0;
            for (size_t a = 0; a < seen_elements.size();) {
                size_t b = a;
                uint32_t count = 0;
                while (b < seen_elements.size() && seen_elements[b].first == seen_elements[a].first)
                    count += seen_elements[b++].second;
                const double w = double(count) / double(seen.size());
                distinct += 1;
                sum_w2 += w * w;
                a = b;
            }
            sum += distinct;
            sum_effective += 1 / sum_w2;
            ++pixels;
        }
        // Detail: a pixel's KD x KD samples, offset by `over` pixels along
        // e1: the fraction that hit and the mean shaded luminance of those
        // hits under each of 4 suns of the upper hemisphere (sky 0.3, sun 1),
        // whose details are averaged: shadows that fewer, larger neighbours
        // cast are part of what pruning adds. The pairs' hits first; the
        // shadow rays only for pairs that are measured (both pixels at least
        // half covered): most of a sparse object's pairs are not, and their
        // shading would be thrown away. Then all measured pairs' shadow rays
        // toward each sun together: a pixel's few alone would leave much of
        // their packets empty.
        pair_hits.clear();
        measured.clear();
        auto trace_pixel = [&](size_t i, int over) {
            pixel_origins.clear();
            for (int a = 0; a < KD; ++a)
                for (int b = 0; b < KD; ++b) {
                    // Keys of their own (odd), apart from k's (even).
                    const uint64_t key =
                        ((((((uint64_t(d) * F + f) * hit_cells.size() + i) * KD + a) * KD + b) * 2 + uint64_t(over)) * 2 + 1) * 2;
                    float sx = hit_cells[i].first + float(side * (over + (a + draw(key)) / KD - 0.5));
                    float sy = hit_cells[i].second + float(side * ((b + draw(key + 1)) / KD - 0.5));
                    pixel_origins.push_back(fr.origin(sx, sy));
                }
            // Stops once it can no longer be half covered (its pair is then
            // not measured).
            measured_pixel px{pair_hits.size(), 0, 0};
            for (size_t s = 0; s < pixel_origins.size(); ++s) {
                const size_t rest = pixel_origins.size() - s;
                if (!(double(pair_hits.size() - px.first + rest) / double(KD * KD) >= min_detail_coverage)) break;
                const vec3f org = pixel_origins[s];
                const traced h = tr.trace(org, dir, tfar);
                if (!h.hit) continue;
                const surface hs = tr.surface_of(h, dir);
                const vec3f p = org + dir * h.t;
                pair_hits.push_back({tr.start_of(p, hs, h.t, m.shadow_epsilon), hs.normal, luminance(hs.albedo),
                                     sg ? h.face : tr.no_id()});
            }
            px.count = pair_hits.size() - px.first;
            px.coverage = double(px.count) / double(KD * KD);
            return px;
        };
        for (size_t i = detail_stride / 2; i < hit_cells.size(); i += detail_stride) {
            // Inside the object, as an image metric's mask is (pixels over
            // half covered): the silhouette's outline is not detail, and its
            // sparse fringe, where enlarged survivors make neighbours alike,
            // would dilute what pruning adds inside.
            const size_t mark = pair_hits.size();
            const measured_pixel here = trace_pixel(i, 0);
            if (!(here.coverage >= min_detail_coverage)) {
                pair_hits.resize(mark);
                continue;
            }
            const measured_pixel next = trace_pixel(i, 1);
            if (!(next.coverage >= min_detail_coverage)) {
                pair_hits.resize(mark);
                continue;
            }
            measured.push_back({here, next});
        }
        tr.lit_by(pair_hits, suns, hit_lit);
        auto shade_pixel = [&](const measured_pixel& mp) {
            pixel_shade px;
            px.coverage = mp.coverage;
            for (size_t i = mp.first; i < mp.first + mp.count; ++i) {
                const pixel_hit& h = pair_hits[i];
                for (size_t j = 0; j < detail_sun_count; ++j) {
                    double shaded = 0.3 * h.lum;
                    if (hit_lit[i * detail_sun_count + j]) shaded += tr.sunlight(h.normal, h.lum, suns[j], eye);
                    px.shaded[j] += shaded;
                }
            }
            if (mp.count > 0)
                for (double& v : px.shaded) v /= double(mp.count);
            return px;
        };
        for (const auto& [measured_here, measured_next] : measured) {
            const pixel_shade here = shade_pixel(measured_here), next = shade_pixel(measured_next);
            // Pixel values c m (against black) and, about the pair's
            // coverage-weighted mean colour M, the flat part (c1 - c2) M
            // and the colour part c1 (m1 - M) - c2 (m2 - M).
            const double c1 = here.coverage, c2 = next.coverage;
            double whole = 0, flat = 0, colour = 0;
            for (size_t j = 0; j < detail_sun_count; ++j) {
                const double m1 = here.shaded[j], m2 = next.shaded[j];
                const double mean = (c1 * m1 + c2 * m2) / (c1 + c2);
                const double step = c1 * m1 - c2 * m2, step_flat = (c1 - c2) * mean;
                whole += step * step, flat += step_flat * step_flat;
                colour += (step - step_flat) * (step - step_flat);
            }
            const double per_sun = 0.5 / double(detail_sun_count);
            sum_detail += per_sun * whole, sum_flat += per_sun * flat, sum_colour += per_sun * colour;
            ++pairs;
        }
        out.k[f] = pixels > 0 ? sum / double(pixels) : 0;
        out.k_effective[f] = pixels > 0 ? sum_effective / double(pixels) : 0;
        // Too few pairs to estimate a variance: not measured (0), and a
        // lookup there takes equation 17's alpha instead.
        if (pairs >= min_detail_pairs && sum_detail > 0) {
            out.detail[f] = sum_detail / double(pairs);
            out.detail_flat[f] = sum_flat / double(pairs);
            out.detail_colour[f] = sum_colour / double(pairs);
        }
    }
    return out;
}

// How far past the unpruned bounds the survivors of level u may reach, in
// view-plane units: an element grown by 1/u reaches about 1/sqrt(u) times
// its size from its pivot; twice that, and a few sizes more.
float survivor_margin(double element_size, double u, float radius) {
    return float(element_size * (4 + 2 / std::sqrt(std::max(u, 1e-12))) / radius);
}

// One build of the object: pruned to u (1: unpruned) with area factor f;
// polygons (g and scene) or strands (strands: widths by f).
struct build {
    std::unique_ptr<geometry> g;
    std::unique_ptr<embree_scene> scene;
    std::unique_ptr<strand_geometry> strands;
    RTCScene rtc() const { return strands ? strands->scene : scene->get(); }
};

build make_build(embree_device& device, const std::shared_ptr<sprune_reader>& reader, double u, double f,
                 const prune_params& params) {
    const file_info& info = reader->info();
    build b;
    prune_plan plan = make_plan(info.types, info.element_count, info.bounds, {.u = u}, params);
    if (info.has_strands) {
        b.strands = build_strands(device, reader, plan, params.exact_area, u < 1 && params.area ? f : 1.0, affine{},
                                  strand_shape::flat);
        return b;
    }
    b.g = load_geometry(reader, plan, params, u < 1 ? f : 1.0, {}, affine{}, fade_mode::area);
    b.scene = std::make_unique<embree_scene>(device, false);
    b.scene->add_quads(b.g->prefix.faces, b.g->positions.data(), b.g->positions.size() - 1);
    b.scene->commit();
    return b;
}

// The f at which coverage reaches target, from coverages measured at a few
// factors: linear in log-log between the measured points that bracket the
// target, else along the nearest segment (its slope kept positive).
double solve_factor(std::vector<std::pair<double, double>> points, double target) {
    std::sort(points.begin(), points.end());
    auto log_of = [](double v) { return std::log(std::max(v, 1e-12)); };
    const double t = log_of(target);
    for (size_t i = 0; i + 1 < points.size(); ++i) {
        double c0 = log_of(points[i].second), c1 = log_of(points[i + 1].second);
        if ((t - c0) * (t - c1) <= 0 && c0 != c1) {
            double w = (t - c0) / (c1 - c0);
            return std::exp((1 - w) * std::log(points[i].first) + w * std::log(points[i + 1].first));
        }
    }
    // Outside the measured range: extrapolate from the end nearest the target.
    const bool below = t < log_of(points.front().second);
    const auto& a = below ? points[0] : points[points.size() - 2];
    const auto& b = below ? points[1] : points.back();
    double slope = (log_of(b.second) - log_of(a.second)) / (std::log(b.first) - std::log(a.first));
    slope = std::clamp(std::isfinite(slope) ? slope : 0.2, 0.02, 2.0);
    const auto& from = below ? a : b;
    return std::exp(std::log(from.first) + (t - log_of(from.second)) / slope);
}

}  // namespace

calibration_table calibrate(const std::string& path, const calibrate_params& params, calibrate_report* report) {
    auto start = std::chrono::steady_clock::now();
    if (params.directions != 0 && (params.directions < 4 || params.directions > 256))
        throw error("calibrate: directions must be 0 (automatic) or in [4, 256]");
    if (params.resolution < 16 || params.resolution > 2048) throw error("calibrate: resolution must be in [16, 2048]");
    if (params.shading_resolution < 1 || params.shading_resolution > 4096 || params.reference_shading_resolution < 1 ||
        params.reference_shading_resolution > 4096)
        throw error("calibrate: shading resolutions must be in [1, 4096]");
    auto reader = std::make_shared<sprune_reader>(path);
    const file_info& info = reader->info();
    if (info.element_count == 0) throw error(path + ": cannot calibrate an object with no elements");
    if (!(total_area(info.types) > 0)) throw error(path + ": cannot calibrate an object with no area");

    calibration_table table;
    table.type_count = uint32_t(std::max<size_t>(1, info.types.size()));
    table.transition = float(params.transition);
    table.footprints = {0.25, 0.5, 1, 2, 4, 8, 16, 32};
    table.levels = {1};
    for (int l = 1; l <= 64; ++l) {
        double u = std::exp2(-0.5 * l);
        if (u < params.min_u * (1 - 1e-9)) break;
        transition_region region = make_transition(u, params.transition);
        if (kept_count(region, info.element_count) < params.min_kept) break;
        table.levels.push_back(float(u));
    }
    // Automatic: the most directions whose table stays within 5% of the
    // file without it (the sun table grows with their square, the file with
    // its elements; a table the file already has does not count). Never
    // fewer than 6: a file too small for even their table (the built-in
    // plant under about 1,300 leaves, 230 KB) gets them anyway, as views
    // between fewer would interpolate too badly.
    int directions = params.directions;
    if (directions == 0) {
        const double budget = 0.05 * double(uncalibrated_bytes(info));
        for (int candidate : {42, 26, 12, 6}) {
            directions = candidate;
            table.directions = sphere_directions(candidate);
            table.allocate();  // every array sized, so that its bytes count
            if (double(serialized_bytes(table)) <= budget) break;
        }
    }
    table.directions = sphere_directions(directions);
    table.allocate();
    const size_t L = table.level_count(), D = table.direction_count(), F = table.footprint_count(), T = table.type_count;

    prune_params pp;
    pp.transition = params.transition;
    pp.area = true;
    pp.contrast = false;
    measure_setup setup;
    setup.params = &params;
    setup.directions = &table.directions;
    setup.footprints = &table.footprints;
    setup.centre = info.bounds.center();
    const vec3f extent = info.bounds.hi - info.bounds.lo;
    setup.types = T;
    setup.element_size = element_size(info.types, info.element_count);
    setup.shadow_epsilon = 1e-4f * std::max({extent.x, extent.y, extent.z, 1e-3f});

    embree_device device;
    tbb::task_arena arena(params.threads > 0 ? params.threads : tbb::task_arena::automatic);
    calibrate_report rep;
    // Views of one build, in parallel; their order of summation fixed.
    // full: the coverage and, at shading resolution S (0: none), the shading and k.
    auto measure_all = [&](const build& b, int shading_resolution) {
        const bool full = shading_resolution > 0;
        std::vector<view_measure> views(D);
        arena.execute([&] {
            tbb::parallel_for(size_t(0), D, [&](size_t d) {
                views[d] = measure_view(setup, b.rtc(), b.g.get(), b.strands.get(), d, full, shading_resolution);
            });
        });
        device.check("calibrating");
        for (const view_measure& v : views) rep.rays += v.rays;
        ++rep.builds;
        return views;
    };
    auto store = [&](size_t l, const std::vector<view_measure>& views) {
        for (size_t d = 0; d < D; ++d) {
            const view_measure& v = views[d];
            table.coverage[l * D + d] = float(v.coverage);
            double all_hits = 0;
            for (size_t t = 0; t < T; ++t) all_hits += v.hits[t];
            for (size_t f = 0; f < F; ++f) {
                // No fully covered pixel at this footprint (an object smaller than
                // the pixel): a pixel's elements grow with its area from the last count.
                auto counted = [&](double measured, const std::vector<float>& a) {
                    if (measured > 0) return measured;
                    double prev = f > 0 ? a[(l * F + f - 1) * D + d] : 1.0;
                    double ratio = f > 0 ? table.footprints[f] / table.footprints[f - 1] : 1.0;
                    return std::max(1.0, prev * ratio * ratio);
                };
                table.k[(l * F + f) * D + d] = float(counted(v.k[f], table.k));
                table.k_effective[(l * F + f) * D + d] = float(counted(v.k_effective[f], table.k_effective));
                table.detail[(l * F + f) * D + d] = float(v.detail[f]);
                table.detail_flat[(l * F + f) * D + d] = float(v.detail_flat[f]);
                table.detail_colour[(l * F + f) * D + d] = float(v.detail_colour[f]);
            }
            for (size_t t = 0; t < T; ++t) {
                const double h = v.hits[t];
                table.hit_share[(l * T + t) * D + d] = all_hits > 0 ? float(h / all_hits) : 0.0f;
                for (int c = 0; c < 3; ++c)
                    table.albedo[((l * T + t) * D + d) * 3 + size_t(c)] = h > 0 ? float(v.albedo[3 * t + size_t(c)] / h) : 0.0f;
                for (size_t j = 0; j < D; ++j)
                    table.sunlit[((l * T + t) * D + d) * D + j] =
                        v.lum[t] > 0 ? float(v.sunlit[t * D + j] / v.lum[t]) : 0.0f;
            }
        }
    };

    // Prefer the parallel build of a fresh arena: every build is one object.
    const float radius = std::max(1e-6f, 0.5f * length(extent)) * 1.02f + float(setup.element_size);
    setup.radius = radius;
    setup.bounds = info.bounds;
    setup.margin = survivor_margin(setup.element_size, table.levels.back(), radius);
    std::vector<double> unpruned_coverage(D);
    {
        build b;
        arena.execute([&] { b = make_build(device, reader, 1.0, 1.0, pp); });
        auto views = measure_all(b, params.reference_shading_resolution);
        store(0, views);
        for (size_t d = 0; d < D; ++d) {
            unpruned_coverage[d] = views[d].coverage;
            table.area_factor[d] = 1;
        }
    }
    for (size_t l = 1; l < L; ++l) {
        const double u = table.levels[l];
        std::vector<std::vector<std::pair<double, double>>> points(D);  // per direction: (f, coverage)
        auto add_points = [&](double f, const std::vector<view_measure>& views) {
            for (size_t d = 0; d < D; ++d) points[d].push_back({f, views[d].coverage});
        };
        auto mean_log_solution = [&] {
            double s = 0;
            for (size_t d = 0; d < D; ++d)
                s += std::log(std::clamp(solve_factor(points[d], unpruned_coverage[d]), min_factor, max_factor));
            return std::exp(s / double(D));
        };
        auto coverage_build = [&](double f) {
            build b;
            arena.execute([&] { b = make_build(device, reader, u, f, pp); });
            add_points(f, measure_all(b, 0));
        };
        coverage_build(1.0);
        // A first guess with coverage ~ f^0.2 (a silhouette that grows with the
        // survivors), then the solution of the two measurements.
        double ratio = 0;
        for (size_t d = 0; d < D; ++d) ratio += std::log(std::max(unpruned_coverage[d], 1e-9) / std::max(points[d][0].second, 1e-9));
        double f2 = std::clamp(std::exp(ratio / double(D) / 0.2), min_factor, max_factor);
        if (std::fabs(std::log(f2)) < 0.02) f2 = f2 >= 1 ? 1.05 : 0.95;
        coverage_build(f2);
        const double f3 = mean_log_solution();
        build b;
        arena.execute([&] { b = make_build(device, reader, u, f3, pp); });
        auto views = measure_all(b, params.shading_resolution);
        add_points(f3, views);
        store(l, views);
        for (size_t d = 0; d < D; ++d) {
            const double solved = solve_factor(points[d], unpruned_coverage[d]);
            const double kept = std::clamp(solved, min_factor, max_factor);
            ++rep.solved_factors;
            if (kept != solved) {
                ++rep.clamped_factors;
                rep.clamped_largest_u = std::max(rep.clamped_largest_u, u);
            }
            table.area_factor[l * D + d] = float(kept);
        }
    }
    rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (report) *report = rep;
    table.validate(path);
    round_to_stored_precision(table);
    return table;
}

}  // namespace sprune
