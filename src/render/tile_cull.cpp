// A tile's pass loads only what its pixels can show (render_detail.h's
// cull_for_tile). A pixel's colour comes from its camera rays' hits and
// their shadow rays toward the sun, so an object matters to a tile where
//   (a) its bounds meet the tile's frustum (camera rays can hit it), or
//   (b) its bounds, swept away from the sun, meet the region where (a)'s
//       objects can be hit: the frustum and the box around (a)'s bounds
//       (it can then stand between a hit and the sun); the sweep is cut to
//       the stretch that stays in that box before it is tested against the
//       frustum's planes.
// Both tests are conservative (a plane that separates, a slab test), so a
// culled object cannot change a pixel: the tile is the frame's, bit for bit.
//
// An object's bounds are its file's bounds grown by what pruning and
// variation can move a kept element's vertex: area scaling s (at most
// s_max times the object's area factors) moves it at most |s - 1| R, R the
// largest pivot-to-vertex distance among the kept elements (measured over
// the file's kept prefix, once a file); jitter turns it about its pivot by
// at most jitter pi / 4 and moves the pivot by at most jitter sqrt(largest
// area), and the wind bend moves a vertex at most bend h across and
// bend^2 h / 2 down (variation.cpp, h the file's height). A strand's points
// do not move: it reaches half its widened width past them. An unpruned,
// unvaried object (a ground) keeps its file's bounds. Objects with exact area (its factors are known only once
// loaded) and chunked objects are never culled, nor is anything when the
// camera has a lens or moves (its rays no longer share an origin).
#include <algorithm>
#include <cmath>
#include <map>

#include "render_pass.h"
#include "sprune/transform.h"

namespace sprune::render_detail {

namespace {

struct dvec {
    double x = 0, y = 0, z = 0;
};
dvec of(vec3f v) { return {v.x, v.y, v.z}; }
double dot(dvec a, dvec b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
dvec cross(dvec a, dvec b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
dvec minus(dvec a, dvec b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }

// A plane through origin with normal n; inside is dot(n, p - origin) <= 0.
struct plane {
    dvec origin, n;
};

// The tile's frustum: four side planes through the camera's centre and
// the edges of what the tile's pass shoots (the tile and the local mean's
// reach around it, whose pixels a local-mean contrast reads; a pixel to
// spare on every side), and the camera's plane.
std::vector<plane> tile_frustum(const render_scene& scene) {
    const camera_frame frame(scene.cam, scene.cam.width, scene.cam.height);
    const pixel_rect t = tile_shot(scene.settings.tile, scene.cam.width, scene.cam.height, contrast_radius);
    const float x0 = float(t.x - 1), x1 = float(t.x + t.width + 1), y0 = float(t.y - 1), y1 = float(t.y + t.height + 1);
    // Unnormalised film directions (direction() normalises: the same planes).
    auto dir = [&](float px, float py) { return of(frame.direction(px, py)); };
    const dvec centre = dir(0.5f * (x0 + x1), 0.5f * (y0 + y1));
    const dvec corner[4] = {dir(x0, y0), dir(x1, y0), dir(x1, y1), dir(x0, y1)};
    std::vector<plane> planes;
    const dvec o = of(frame.origin);
    for (int i = 0; i < 4; ++i) {
        dvec n = cross(corner[i], corner[(i + 1) % 4]);
        if (dot(n, centre) > 0) n = {-n.x, -n.y, -n.z};
        planes.push_back({o, n});
    }
    planes.push_back({o, {-frame.forward.x, -frame.forward.y, -frame.forward.z}});
    return planes;
}

// Whether the box, moved along `away` by every t in [t0, t1] (away zero: not
// moved), lies wholly outside one of the planes. Its distance to a plane is
// linear in t: the least is at t0 or t1.
bool separated(const bounds3f& box, dvec away, double t0, double t1, const std::vector<plane>& planes) {
    for (const plane& p : planes) {
        double least = INFINITY;
        for (int k = 0; k < 8; ++k) least = std::min(least, dot(p.n, minus(of(box.corner(k)), p.origin)));
        const double along = dot(p.n, away);
        least += along >= 0 ? t0 * along : (std::isinf(t1) ? -INFINITY : t1 * along);
        // A little slack for the float error of the corners and the rays.
        const double slack = 1e-6 * (std::fabs(dot(p.n, minus(of(box.center()), p.origin))) + 1e-9);
        if (least > slack) return true;
    }
    return false;
}

// The t >= 0 for which the box moved along away by t meets the box target
// (slabs): false where there are none, else [t0, t1].
bool sweep_meets(const bounds3f& box, dvec away, const bounds3f& target, double& t0, double& t1) {
    t0 = 0, t1 = INFINITY;
    const double lo[3] = {box.lo.x, box.lo.y, box.lo.z}, hi[3] = {box.hi.x, box.hi.y, box.hi.z};
    const double tlo[3] = {target.lo.x, target.lo.y, target.lo.z}, thi[3] = {target.hi.x, target.hi.y, target.hi.z};
    const double d[3] = {away.x, away.y, away.z};
    for (int a = 0; a < 3; ++a) {
        // Overlap on axis a at t: lo + t d <= thi and hi + t d >= tlo.
        const double slack = 1e-6 * (std::fabs(hi[a]) + std::fabs(thi[a]) + 1e-9);
        if (d[a] == 0) {
            if (lo[a] > thi[a] + slack || hi[a] < tlo[a] - slack) return false;
            continue;
        }
        double a0 = (tlo[a] - slack - hi[a]) / d[a], a1 = (thi[a] + slack - lo[a]) / d[a];
        if (a0 > a1) std::swap(a0, a1);
        t0 = std::max(t0, a0), t1 = std::min(t1, a1);
        if (t0 > t1) return false;
    }
    return true;
}

// Over a file's first `kept` elements: the largest pivot-to-vertex distance
// and area, and a strand file's widest point.
struct element_reach {
    double radius = 0, area = 0, width = 0;
};
element_reach reach_of(sprune_reader& reader, uint64_t kept) {
    element_reach r;
    const element_prefix p = reader.prefix(kept);
    for (float w : p.widths) r.width = std::max(r.width, double(w));
    for (const element_record& e : p.elements) {
        r.area = std::max(r.area, double(e.area));
        for (uint32_t k = 0; k < e.vertex_count && e.first_vertex + uint64_t(k) < p.vertices.size(); ++k) {
            const vec3f d = p.vertices[e.first_vertex + k].position - e.pivot;
            r.radius = std::max(r.radius, double(length(d)));
        }
    }
    return r;
}

// The most a calibration table widens strands (its largest area factor; 1
// without a table).
double table_widening(const calibration_table* table) {
    double most = 1;
    if (table)
        for (float f : table->area_factor) most = std::max(most, double(f));
    return most;
}

}  // namespace

void cull_for_tile(const render_scene& scene, pass_layout& layout, header_cache& headers) {
    if (scene.cam.lens_radius > 0 || scene.motion.any()) return;
    const size_t n = scene.objects.size();
    // What each object keeps, and over all objects of a file the most.
    std::vector<uint64_t> kept(n);
    std::map<std::string, uint64_t> most_kept;
    for (size_t i = 0; i < n; ++i) {
        const object_layout& ol = layout.objects[i];
        kept[i] = ol.prototype >= 0 ? layout.prototypes[size_t(ol.prototype)].plan.kept : ol.planned.plan.kept;
        uint64_t& m = most_kept[scene.objects[i].file];
        m = std::max(m, kept[i]);
    }
    std::map<std::string, element_reach> reach;
    for (const auto& [file, count] : most_kept) reach[file] = reach_of(*headers.reader(file), count);

    std::vector<bounds3f> world(n);
    std::vector<bool> cullable(n, false);
    for (size_t i = 0; i < n; ++i) {
        const render_object& spec = scene.objects[i];
        const object_layout& ol = layout.objects[i];
        const file_info& info = headers.get(spec.file);
        cullable[i] = !spec.chunks && !ol.planned.params.exact_area;
        bounds3f b = info.bounds;
        if (b.empty()) continue;  // nothing to draw anywhere
        const element_reach& r = reach[spec.file];
        double factor = ol.planned.plan.region.s_max;
        if (ol.planned.params.area && !ol.planned.unpruned) {
            if (ol.prototype >= 0) {
                factor *= layout.prototypes[size_t(ol.prototype)].area_factor;
            } else {
                factor *= spec.area_factor;
                if (ol.planned.table && spec.visible_area) factor *= ol.planned.lookup.area_factor;
            }
        }
        for (double f : ol.planned.plan.type_factor) factor *= std::max(1.0, f);
        // A vertex v of an element pivoted at p moves to p + S (v - p), |S| at
        // most max(factor, 1): by at most |factor - 1| R. The jitter then turns
        // it about p by at most jitter pi / 4 and moves p by jitter sqrt(area).
        const double height = double(b.hi.z - b.lo.z);
        const double jitter = spec.variation.jitter;
        double grow = 0;
        if (!info.has_strands) {
            grow = 1.001 * (std::fabs(factor - 1) * r.radius +
                            jitter * (std::sqrt(r.area) + 0.7854 * std::max(1.0, factor) * r.radius)) +
                   1e-6 * double(length(b.extent()));
        } else {
            // A strand's points stay where they are; it is drawn half its
            // width around them (a B-spline inside its points' hull), widened
            // by the plan, the object's factor and the table's (the strand
            // pass takes the table's factor whatever the laid-out copy says:
            // its largest is the bound).
            double widen = ol.planned.plan.region.s_max * std::max(1.0, spec.area_factor);
            for (double f : ol.planned.plan.type_factor) widen *= std::max(1.0, f);
            // Grown here, in the object's space, it is stretched by the
            // transform's least scale, while a flattened object's widths take
            // its one scale (curves.cpp): uniform within 2% (render_strands
            // refuses more), which 1.1 covers.
            grow = 1.1 * 0.5 * r.width * widen * table_widening(ol.planned.table.get()) + 1e-6 * double(length(b.extent()));
        }
        const double across = spec.variation.bend * height, down = 0.5 * spec.variation.bend * spec.variation.bend * height;
        b.lo = b.lo - vec3f{float(grow + across), float(grow + across), float(grow + down)};
        b.hi = b.hi + vec3f{float(grow + across), float(grow + across), float(grow)};
        for (const auto& m : spec.motion.empty() ? std::vector<std::array<float, 12>>{spec.transform} : spec.motion) {
            const bounds3f placed = affine{m}.apply(b);
            if (!placed.empty()) world[i].add(placed.lo), world[i].add(placed.hi);
        }
    }

    const std::vector<plane> frustum = tile_frustum(scene);
    const vec3f sun = normalize(scene.sun.direction);
    const dvec away{-sun.x, -sun.y, -sun.z};
    std::vector<bool> keep(n, false);
    bounds3f seen;  // around the objects camera rays can hit
    for (size_t i = 0; i < n; ++i) {
        keep[i] = !cullable[i] || (!world[i].empty() && !separated(world[i], {}, 0, 0, frustum));
        if (keep[i] && !world[i].empty()) seen.add(world[i].lo), seen.add(world[i].hi);
    }
    // A shadow ray leaves a hit p toward the sun and meets the object at q:
    // p = q + s away, s >= 0, and p lies in the frustum and in `seen`.
    for (size_t i = 0; i < n; ++i) {
        double t0 = 0, t1 = 0;
        if (!keep[i] && !world[i].empty() && !seen.empty())
            keep[i] = sweep_meets(world[i], away, seen, t0, t1) && !separated(world[i], away, t0, t1, frustum);
    }

    std::vector<bool> prototype_used(layout.prototypes.size(), false);
    for (prototype_spec& p : layout.prototypes) p.frame_kept = p.plan.kept;
    for (size_t i = 0; i < n; ++i) {
        object_layout& ol = layout.objects[i];
        ol.frame_kept = ol.planned.plan.kept;
        ol.reach = world[i];
        if (keep[i]) {
            if (ol.prototype >= 0) prototype_used[size_t(ol.prototype)] = true;
            continue;
        }
        ol.culled = true;
        ++layout.culled;
        if (ol.prototype < 0) ol.planned.plan.kept = 0;
    }
    for (size_t p = 0; p < layout.prototypes.size(); ++p)
        if (!prototype_used[p]) layout.prototypes[p].plan.kept = 0;
    for (object_layout& ol : layout.objects)
        if (ol.prototype >= 0 && !prototype_used[size_t(ol.prototype)]) ol.planned.plan.kept = 0;
}

}  // namespace sprune::render_detail
