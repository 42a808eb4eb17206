// One pass shot (render_pass.h): m x m stratified jittered samples per
// pixel, each a camera ray and, where the sun is above the surface, a shadow
// ray, lit by the sun and the sky; per row, the pre-passes' shaded colours
// and the counted elements, summed in row order.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "render_pass.h"
#include "sprune/random.h"

namespace sprune::render_detail {

namespace {

// Per channel: a colour lit by a light.

// A point of the unit square to the unit disc, preserving area and keeping
// a stratum of the square a compact patch of the disc (the concentric map of
// Shirley and Chiu): the lens samples stay stratified.
void square_to_disc(float a, float b, float& x, float& y) {
    a = 2 * a - 1, b = 2 * b - 1;
    if (a == 0 && b == 0) {
        x = y = 0;
        return;
    }
    constexpr float quarter = float(std::numbers::pi / 4);
    float r, phi;
    if (std::fabs(a) > std::fabs(b))
        r = a, phi = quarter * (b / a);
    else
        r = b, phi = 2 * quarter - quarter * (a / b);
    x = r * std::cos(phi), y = r * std::sin(phi);
}

// The film rectangle, in full-frame pixels, outside which no camera ray can
// hit anything: the corners of the scene's bounds projected, a pixel to spare.
// A pixel wholly outside it is the background, as its rays would have found,
// and is not traced: a far object costs its own pixels, not the frame's.
struct film_window {
    float x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    bool everywhere = true;  // a corner at or behind the camera: no window
    bool outside(int fx, int fy) const {
        return !everywhere && (float(fx + 1) < x0 || float(fx) > x1 || float(fy + 1) < y0 || float(fy) > y1);
    }
};

// With a lens, the rectangle grows by the largest circle of confusion over
// the bounds' depths (at their nearest or farthest corner: it is monotone on
// either side of the focus); with a moving camera, it is the union over
// shutter_steps + 1 times, grown by the farthest a corner's projection moves
// between two of them (its path between the times is within that of the chord).
constexpr int shutter_steps = 16;

film_window hit_window(const render_scene& scene, RTCScene rtc) {
    RTCBounds b;
    rtcGetSceneBounds(rtc, &b);
    film_window w;
    const float bound[6] = {b.lower_x, b.lower_y, b.lower_z, b.upper_x, b.upper_y, b.upper_z};
    if (std::any_of(bound, bound + 6, [](float v) { return std::isnan(v); })) return w;
    if (!(b.lower_x <= b.upper_x && b.lower_y <= b.upper_y && b.lower_z <= b.upper_z)) {
        // An empty scene (Embree's bounds are then inverted): no ray hits.
        w.everywhere = false;
        w.x0 = w.y0 = INFINITY;
        w.x1 = w.y1 = -INFINITY;
        return w;
    }
    const bounds3f box{{b.lower_x, b.lower_y, b.lower_z}, {b.upper_x, b.upper_y, b.upper_z}};
    float x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
    const int steps = scene.motion.any() ? shutter_steps : 0;
    float moved = 0;  // the most a corner's projection moved between two times
    float last_x[8], last_y[8];
    for (int step = 0; step <= steps; ++step) {
        const camera c = steps > 0 ? camera_at({scene.cam, scene.motion.camera}, double(step) / steps) : scene.cam;
        const camera_frame frame(c, scene.cam.width, scene.cam.height);
        double near = INFINITY, far = 0;
        float sx0 = INFINITY, sy0 = INFINITY, sx1 = -INFINITY, sy1 = -INFINITY;
        for (int corner = 0; corner < 8; ++corner) {
            // Every corner in front of the camera: the box's projection is then
            // the hull of its corners' projections.
            float px, py;
            const vec3f p = box.corner(corner);
            if (!frame.film_position(p, px, py)) return w;
            sx0 = std::min(sx0, px), sx1 = std::max(sx1, px);
            sy0 = std::min(sy0, py), sy1 = std::max(sy1, py);
            const double depth = dot(p - frame.origin, frame.forward);
            near = std::min(near, depth), far = std::max(far, depth);
            if (step > 0) moved = std::max(moved, std::hypot(px - last_x[corner], py - last_y[corner]));
            last_x[corner] = px, last_y[corner] = py;
        }
        const float spread = 0.5f * float(std::max(lens_coc_pixels(c, near), lens_coc_pixels(c, far)));
        if (!std::isfinite(spread)) return w;
        x0 = std::min(x0, sx0 - spread), x1 = std::max(x1, sx1 + spread);
        y0 = std::min(y0, sy0 - spread), y1 = std::max(y1, sy1 + spread);
    }
    w.everywhere = false;
    w.x0 = x0 - 1 - moved, w.y0 = y0 - 1 - moved, w.x1 = x1 + 1 + moved, w.y1 = y1 + 1 + moved;
    return w;
}

// The object a hit belongs to: an instance's hit names it in instID[0] (its
// top-level geometry id, which is its object index), a flattened object's in
// geomID.
unsigned object_index(unsigned inst, unsigned geom) { return inst != RTC_INVALID_GEOMETRY_ID ? inst : geom; }

}  // namespace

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
    img.opaque = scene.settings.background.has_value();
    const vec3f miss = scene.settings.background.value_or(vec3f{0, 0, 0});
    std::vector<pass_sums> rows(size_t(in.height));
    if (in.measure_shaded || in.count_elements)
        for (auto& r : rows) r.resize(objects);
    const film_window window = scene.settings.trace_every_pixel ? film_window{} : hit_window(scene, in.rtc);
    const bool lens = scene.cam.lens_radius > 0, moving = scene.motion.any();
    // Rays carry times where anything moves over the shutter: the camera or an object.
    const bool timed = moving || std::any_of(objects.begin(), objects.end(),
                                             [](const loaded_object& o) { return !o.motion.empty(); });
    const camera_path shutter_path{scene.cam, scene.motion.camera};

    tbb::parallel_for(tbb::blocked_range<int>(0, in.height), [&](const tbb::blocked_range<int>& range) {
        camera_context context;
        // Fading faces (the opacity fade) are blended by their opacities, except
        // in the shading pre-passes, whose sums take each sample's one hit
        // (they keep or pass a fading face by a draw: the same in expectation).
        context.composite = !in.measure_shaded || in.blend;
        std::vector<uint64_t> seen;  // counting: (object << 32 | element) per hit sample
        seen.reserve(size_t(samples));
        std::vector<uint16_t> lens_order, time_order;
        // A camera ray's hit on face prim of object index, at distance t (u, v
        // and the geometric normal ng as Embree gives them; inst and geom its
        // ids, which its shadow ray does not hit again): its colour, lit by the
        // sky and, unless shadowed, the sun, and corrected for contrast.
        auto shade = [&](unsigned index, unsigned prim, float u, float v, vec3f ng, float t, unsigned inst,
                         unsigned geom_id, vec3f org, vec3f dir, float time, unsigned ray_id, float weight,
                         pass_sums& row) -> vec3f {
            const loaded_object& obj = objects[index];
            const geometry& g = *obj.geom;
            const vec3f albedo = obj.albedo(g.color_at(prim, u, v), prim);
            // Two-sided Lambert: the normal turned toward the viewer.
            vec3f n = normalize(obj.normal_to_world(ng, time));
            if (dot(n, dir) > 0) n = n * -1.0f;
            float cosine = dot(n, sun_dir);
            vec3f light = scene.sky;
            if (cosine > 0) {
                vec3f p = org + dir * t;
                RTCRay shadow;
                // Off the surface along its normal: far enough for float error in
                // p (which grows with the hit distance), much less than an element.
                vec3f start = p + n * (in.shadow_epsilon + 4e-6f * t);
                shadow.org_x = start.x;
                shadow.org_y = start.y;
                shadow.org_z = start.z;
                shadow.dir_x = sun_dir.x;
                shadow.dir_y = sun_dir.y;
                shadow.dir_z = sun_dir.z;
                shadow.tnear = 0;
                shadow.tfar = INFINITY;
                shadow.time = time;  // the scene as the camera ray saw it
                shadow.mask = ~0u;
                shadow.id = ray_id ^ 0x5bd1e995u;
                shadow.flags = 0;
                shadow_context leaving;
                leaving.inst = inst;
                leaving.geom = geom_id;
                leaving.face = prim;
                leaving.composite = context.composite;
                rtcOccluded1(in.rtc, &leaving.rtc, &shadow);
                ++row.rays;
                if (shadow.tfar >= 0) light = light + scene.sun.color * (cosine * leaving.transmittance);
            }
            vec3f c = mul(albedo, light);
            if (obj.contrast == contrast_mode::shaded || in.measure_shaded) {
                uint16_t type = g.type_of_face(prim);
                if (in.measure_shaded) {
                    double* acc = &row.shaded[index][4 * size_t(type)];
                    acc[0] += c.x * weight;
                    acc[1] += c.y * weight;
                    acc[2] += c.z * weight;
                    acc[3] += weight;
                } else if (type < obj.mean_known.size() && obj.mean_known[type]) {
                    // From the pruned mean toward the unpruned one, deviations
                    // scaled by the measured alpha: corrects the mean shift
                    // (survivors lose their pruned neighbours' shadows) and the
                    // contrast together.
                    c = obj.mean_shaded[type] + (c - obj.mean_pruned[type]) * obj.shade_alpha;
                }
            }
            return c;
        };
        for (int y = range.begin(); y < range.end(); ++y) {
            pass_sums& row = rows[size_t(y)];
            for (int x = 0; x < in.width; ++x) {
                const int fx = in.stride == 1 ? in.x0 + x : std::min(scene.cam.width - 1, (x / 2) * in.stride + offset + x % 2);
                const int fy = in.stride == 1 ? in.y0 + y : y * in.stride + offset;
                pixel_rng rng(scene.settings.seed,
                              uint64_t(fy) * uint64_t(frame.width) + uint64_t(fx));
                vec3f sum{};
                int hits = 0;         // samples whose ray met a face
                float covered = 0;    // and their coverage, with the fading faces' shares
                unsigned pixel_object = RTC_INVALID_GEOMETRY_ID;
                bool one_object = true;
                seen.clear();
                // Untraced, the samples sum the background as the missing rays would.
                const bool traced = !window.outside(fx, fy);
                if (!traced)
                    for (int k = 0; k < samples; ++k) sum = sum + miss;
                // The lens's and the shutter's draws come from a generator of their
                // own, so that the film's jitter is the same with and without blur.
                pixel_rng blur_rng(scene.settings.seed ^ 0x9e3779b97f4a7c15ull,
                                   uint64_t(fy) * uint64_t(frame.width) + uint64_t(fx));
                if (traced && lens) shuffle_strata(lens_order, samples, blur_rng);
                if (traced && timed) shuffle_strata(time_order, samples, blur_rng);
                for (int j = 0; traced && j < m; ++j) {
                    for (int i = 0; i < m; ++i) {
                        float px = float(fx) + (float(i) + rng.next()) * inv_m;
                        float py = float(fy) + (float(j) + rng.next()) * inv_m;
                        const int k = j * m + i;
                        float lx = 0, ly = 0, time = 0;
                        if (lens) {
                            // Drawn in a stated order: as two arguments of one call,
                            // their order was the compiler's (GCC and Clang differ).
                            const int stratum = lens_order[size_t(k)];
                            const float jitter_y = blur_rng.next(), jitter_x = blur_rng.next();
                            square_to_disc((float(stratum % m) + jitter_x) * inv_m,
                                           (float(stratum / m) + jitter_y) * inv_m, lx, ly);
                        }
                        if (timed) time = std::min(1.0f, (float(time_order[size_t(k)]) + blur_rng.next()) * inv_samples);
                        vec3f org, dir;
                        if (moving)
                            camera_frame(camera_at(shutter_path, double(time)), frame.width, frame.height)
                                .ray(px, py, lx, ly, org, dir);
                        else
                            frame.ray(px, py, lx, ly, org, dir);
                        RTCRayHit rh;
                        rh.ray.org_x = org.x;
                        rh.ray.org_y = org.y;
                        rh.ray.org_z = org.z;
                        rh.ray.dir_x = dir.x;
                        rh.ray.dir_y = dir.y;
                        rh.ray.dir_z = dir.z;
                        rh.ray.tnear = 0;
                        rh.ray.tfar = INFINITY;
                        rh.ray.time = time;
                        rh.ray.mask = ~0u;
                        // The opacity fade's draw for this sample (embree_scene.cpp's filter).
                        const unsigned ray_id = unsigned(splitmix64_mix(
                            (uint64_t(fy) * uint64_t(frame.width) + uint64_t(fx)) * uint64_t(samples) +
                            uint64_t(j * m + i) + scene.settings.seed * splitmix64_increment));
                        rh.ray.id = ray_id;
                        rh.ray.flags = 0;
                        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
                        rtcInitIntersectContext(&context.rtc);
                        context.count = 0;
                        rtcIntersect1(in.rtc, &context.rtc, &rh);
                        ++row.rays;
                        // The sample's light: the fading faces in front of the
                        // nearest opaque one, nearest first, each taking its
                        // opacity's share of what still comes through, then the
                        // opaque face or the background with the rest.
                        float through = 1;
                        bool met = false;  // a face: the pixel's object and counting take the nearest
                        auto meet = [&](unsigned index, unsigned prim) {
                            if (pixel_object == RTC_INVALID_GEOMETRY_ID) pixel_object = index;
                            if (index != pixel_object) one_object = false;
                            if (!met && in.count_elements)
                                seen.push_back(uint64_t(index) << 32 | objects[index].geom->element_of_face(prim));
                            met = true;
                        };
                        if (context.count > 0) {
                            std::sort(context.layers.begin(), context.layers.begin() + context.count,
                                      [](const fading_hit& a, const fading_hit& b) { return a.t < b.t; });
                            for (int l = 0; l < context.count && through > 0; ++l) {
                                const fading_hit& layer = context.layers[size_t(l)];
                                if (!(layer.t < rh.ray.tfar)) break;
                                const unsigned index = object_index(layer.inst, layer.geom);
                                const float share = through * layer.opacity;
                                sum = sum + shade(index, layer.prim, layer.u, layer.v,
                                                  {layer.ng_x, layer.ng_y, layer.ng_z}, layer.t, layer.inst,
                                                  layer.geom, org, dir, time, ray_id, share, row) *
                                                share;
                                covered += share;
                                through -= share;
                                meet(index, layer.prim);
                            }
                        }
                        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
                            sum = sum + miss * through;
                            if (met)
                                ++hits;
                            else
                                one_object = false;
                            continue;
                        }
                        ++hits;
                        covered += through;
                        const unsigned geom = object_index(rh.hit.instID[0], rh.hit.geomID);
                        sum = sum + shade(geom, rh.hit.primID, rh.hit.u, rh.hit.v, {rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z},
                                          rh.ray.tfar, rh.hit.instID[0], rh.hit.geomID, org, dir, time, ray_id, through, row) *
                                        through;
                        meet(geom, rh.hit.primID);
                    }
                }
                float* out = img.pixel(x, y);
                out[0] = sum.x * inv_samples;
                out[1] = sum.y * inv_samples;
                out[2] = sum.z * inv_samples;
                out[3] = covered * inv_samples;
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
                    row.share_squared[pixel_object] += sum_w2;
                    row.counted_pixels[pixel_object] += 1;
                }
            }
            if (in.progress) in.progress->add(1);
        }
    });
    for (const pass_sums& r : rows) totals.add(r);
    return img;
}

}  // namespace sprune::render_detail
