// Strands drawn by Embree's curves (curves.cpp). Internal to src/render.
//
// A scene whose object's file has strands (sprune/strands.h) is rendered
// here, not by the polygon passes: the object's pruned prefix, its widths
// scaled by the plan (prune_widths), as one Embree curve geometry per basis (polylines: *_LINEAR_CURVE; B-splines:
// *_BSPLINE_CURVE), flat (ribbons facing the ray) or round (tubes) by
// render_settings::strand_shape.
//
// Shading, per sample (Kajiya and Kay 1989, with T the unit tangent at the
// hit, L toward the sun, E toward the eye):
//   albedo (sky + sun sin(T, L) visible) + sun ks (max(0, sin(T,L) sin(T,E) - cos(T,L) cos(T,E)))^p visible
// with ks = strand_specular and p = strand_shininess, visible 0 or 1 from a
// shadow ray toward the sun (the sky, as for polygons, is unoccluded).
//
// Contrast is corrected on the image: each hit colour pulled toward the
// local mean hit colour (render.cpp's contrast_about_local_mean) by its
// object's alpha. A lone object's alpha is measured in the image's own pass,
// from the strands the covered pixels see (their effective count, in the
// stats' effective_k; curves.cpp has the formula); in a scene of several
// objects each takes equation 17's from its header (or its table's, or a
// forced one), and a pixel the mean alpha of the objects its samples hit.
//
// Several strand objects: laid out as polygon objects are (layout_pass):
// objects sharing a file drawn as Embree instances of one pruned prototype
// per u level, the others flattened, each an instance of its own geometry
// under one top-level scene.
//
// The opacity fade: a fading strand is kept or passed by a draw per sample
// (stochastic transparency; the polygon pass composites its layers).
//
// Chunks (render_object::chunks): each chunk of the object's strands pruned
// by its own distance, as a polygon object's (sprune/chunks.h), a pixel
// pulled toward its local mean by its strands' chunks' mean alpha.
//
// Motion over the shutter: a moving object is an instance under its
// transforms, the camera where its path has it, at each sample's time.
//
// A tile (render_settings::tile): its pixels and the local mean's reach
// around them, seeded by their index in the frame (every object loaded); a
// lone object's alpha measured in the frame's own pass is refused there.
//
// Limits, each refused with an error naming the file: polygon and strand
// objects in one scene, variation, a non-uniform scale.
#pragma once

#include <cmath>
#include <memory>
#include <vector>

#include "embree_scene.h"
#include "sprune/chunks.h"
#include "sprune/file.h"
#include "sprune/render/render.h"
#include "sprune/transform.h"

namespace sprune::render_detail {

inline constexpr float strand_specular = 0.06f;  // ks: a dielectric fibre's reflectance, roughly
inline constexpr float strand_shininess = 40.0f;  // p: a highlight about 20 degrees wide

// Kajiya-Kay's two terms at unit tangent t, toward the light l and the eye e:
// the fibre's diffuse sin(T, L) and its highlight (without ks).
struct strand_shading {
    float diffuse = 0, highlight = 0;
};
inline strand_shading kajiya_kay(vec3f t, vec3f l, vec3f e) {
    const float cos_l = dot(t, l), cos_e = dot(t, e);
    const float sin_l = std::sqrt(std::max(0.0f, 1 - cos_l * cos_l));
    const float sin_e = std::sqrt(std::max(0.0f, 1 - cos_e * cos_e));
    return {sin_l, std::pow(std::max(0.0f, sin_l * sin_e - cos_l * cos_e), strand_shininess)};
}

// One Embree curve geometry: its control points (x, y, z, radius) and, per
// segment, the index of its first control point; shared with Embree.
struct curve_buffers {
    std::vector<float> points;     // 4 per control point, and 4 of padding
    std::vector<uint32_t> segments;
    std::vector<uint32_t> element_of;  // per segment, its strand's index in the prefix
    // Drawn through instances (a scene of several objects): shadow rays are
    // traced with a strand_ray_context naming the instance they leave, and a
    // strand does not shadow its own instance's copy of itself (another
    // instance's copy it does).
    bool instanced = false;
    // The opacity fade: per segment, its strand's opacity (empty: every
    // strand opaque). A ray, camera or shadow, keeps or passes a fading
    // strand by a draw (opacity_keeps) keyed by its context's sample, the
    // strand and the instance; it then needs a strand_ray_context. A
    // geometry neither instanced nor fading (calibrate.cpp's) reads nothing
    // of its rays' contexts: any context will do there.
    std::vector<float> opacity;
};

// The context of a ray through strands: the instance (top-level geometry
// id) of the strand a shadow ray leaves, and the sample's key for the
// opacity fade's draws.
struct strand_ray_context {
    RTCIntersectContext context;
    unsigned instance = RTC_INVALID_GEOMETRY_ID;
    unsigned sample = 0;
};

struct strand_hit {
    vec3f point, tangent, albedo;
};

// An object's kept strands as Embree curves, one geometry per basis, in one
// committed scene: what render_strands draws and calibrate measures. Shadow
// rays must carry the strand they leave as their id (a strand does not
// shadow itself); any other ray an id no strand has (no_strand).
struct strand_geometry {
    static constexpr uint32_t no_strand = 0xffffffffu;
    std::shared_ptr<sprune_reader> reader;
    element_prefix prefix;
    curve_buffers buffers[2];          // linear, B-spline
    std::vector<vertex> colours[2];    // each buffer's colours, in its point order
    unsigned geometry_id[2] = {RTC_INVALID_GEOMETRY_ID, RTC_INVALID_GEOMETRY_ID};
    RTCScene scene = nullptr;
    uint64_t strands = 0, segments = 0;
    // Chunked (strand_chunking): the chunks, their least and largest u, and
    // per prefix element its chunk's alpha (empty when not chunked).
    uint64_t chunks = 0;
    double chunk_u_min = 1, chunk_u_max = 1;
    std::vector<float> alpha_of;
    uint64_t vertex_bytes = 0;  // the points and segment indices shared with Embree
    bounds3f bounds;            // of the placed control points, widened by their radii

    strand_geometry() = default;
    strand_geometry(const strand_geometry&) = delete;
    strand_geometry& operator=(const strand_geometry&) = delete;
    ~strand_geometry();
    int basis_of(unsigned geom_id) const { return geom_id == geometry_id[1] ? 1 : 0; }
    // The hit's curve point, unit tangent and colour from Embree's geometry, primitive and u.
    strand_hit hit(unsigned geom_id, unsigned prim, float u) const;
    uint32_t element_of(unsigned geom_id, unsigned prim) const { return buffers[basis_of(geom_id)].element_of[prim]; }
    uint32_t type_of(unsigned geom_id, unsigned prim) const { return prefix.elements[element_of(geom_id, prim)].type; }
};

// An object pruned chunk by chunk (sprune/chunks.h): seen from view, with
// params, its widths by area_factor further, and alpha forced where > 0.
struct strand_chunking {
    chunk_view view;
    prune_params params;
    double area_factor = 1;
    double alpha = 0;
};

// The plan's kept strands (polygons of the file are left out), their widths
// scaled by the plan's type factors (exact_area: apply_exact_area's
// instead) times area_factor, placed by xf (widths by its uniform scale),
// built on device. Under the opacity fade (fades_by_opacity) every kept
// strand takes the full width s_max and its opacity s(x) / s_max. With
// chunking, plan.kept is the prefix its nearest part needs (layout_pass),
// and each chunk is pruned by its own plan instead (exact_area and
// area_factor are chunking's).
std::unique_ptr<strand_geometry> build_strands(embree_device& device, std::shared_ptr<sprune_reader> reader,
                                               prune_plan plan, bool exact_area, double area_factor,
                                               const affine& xf, strand_shape shape,
                                               fade_mode fade = fade_mode::area,
                                               const strand_chunking* chunking = nullptr);

// Whether any object of the scene is a file with strands (headers only).
bool scene_has_strands(const render_scene& scene);

// Renders a scene of strand objects, as render() does polygon ones.
render_result render_strands(const render_scene& scene);

}  // namespace sprune::render_detail
