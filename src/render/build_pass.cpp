// A pass built (render_pass.h): its objects' pruned prefixes loaded as the
// layout (pass_layout.cpp) places them (flattened objects in world space,
// chunked ones chunk by chunk, prototypes once in object space for their
// instances) and the Embree scene over them, one geometry id per object.
#include <algorithm>
#include <cstdio>
#include <string>

#include "calibration.h"
#include "render_pass.h"
#include "sprune/chunks.h"

namespace sprune::render_detail {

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
    prune_plan shape = faded_shape(plan, fade);
    shape.alpha = 1;  // colours are corrected per hit
    if (fades_by_opacity(plan, fade)) {
        g->face_opacity.assign(g->prefix.faces.size(), 1.0f);
        for (size_t i = 0; i < g->prefix.elements.size(); ++i) {
            const element_record& e = g->prefix.elements[i];
            float opacity = float(element_opacity(plan, i));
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

namespace {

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
    // The file's calibration table, where it replaces the pre-passes: the
    // albedo is pulled toward the mean albedo of the hits this view sees by
    // the table's alpha (its measured detail, or equation 17 with the counted
    // effective k in a table without it), and the
    // shaded colour then moves by m_u - m_p, the unpruned and pruned mean
    // shaded colours m = albedo (sky + sun sunlit) of the table for this
    // scene's sky and sun (a difference, so that the table's own
    // interpolation error, common to both, cancels; shade_alpha stays 1). A
    // type the table's views near this one never saw keeps its colours and
    // the file's type mean.
    const bool table = planned.table && !unpruned && planned.plan.region.u < 1;
    const calibration_lookup& look = planned.lookup;
    auto use_table_means = [&] {
        obj.contrast = contrast_mode::shaded;
        table_means means = shaded_means(look, scene.sky, scene.sun.color);
        obj.mean_shaded = std::move(means.unpruned);
        obj.mean_pruned = std::move(means.pruned);
        obj.mean_known = std::move(means.known);
        const std::vector<element_type>& types = headers.get(spec.file).types;
        obj.albedo_means = look.albedo_pruned;
        for (size_t t = 0; t < obj.mean_known.size(); ++t)
            if (!obj.mean_known[t] && t < types.size()) obj.albedo_means[t] = types[t].mean_color;
        obj.stats.mean_shaded = obj.mean_shaded;
        obj.stats.mean_pruned = obj.mean_pruned;
    };
    obj.contrast = spec.contrast;
    obj.motion = spec.motion;
    double alpha = 1;
    if (prototype) {
        obj.geom = prototype;
        obj.instanced = true;
        obj.normal_matrix = affine{spec.transform}.normal_matrix();
        obj.plan = prototype->plan;
        alpha = layout.alpha;
        obj.albedo_alpha = float(alpha);
        obj.plan.alpha = alpha;
        if (table && spec.contrast == contrast_mode::shaded) use_table_means();
    } else {
        prune_plan plan = planned.plan;
        if (spec.alpha > 0 && params.contrast && !unpruned) plan.alpha = std::min(1.0, spec.alpha);
        else if (table && params.contrast) plan.alpha = look.alpha;
        alpha = plan.alpha;
        // Alone in the scene, every hit of the image is this object's: its
        // albedo can be pulled toward the image's own local mean albedo after
        // the pass, which needs no estimate of that mean.
        if (table && spec.contrast == contrast_mode::shaded && scene.objects.size() == 1 && !spec.chunks) {
            obj.image_alpha = plan.alpha;
            plan.alpha = 1;
        }
        if (spec.contrast == contrast_mode::shaded && !table) {
            obj.shade_alpha = float(alpha);
            plan.alpha = 1;  // vertex colours untouched; the shaded colour is corrected instead
        }
        if (spec.chunks && !unpruned) {
            // Each chunk's alpha is in its vertices' colours already.
            owned.push_back(load_chunked(headers.reader(spec.file), spec, scene, planned));
            if (obj.contrast == contrast_mode::shaded) obj.contrast = contrast_mode::albedo;
            obj.albedo_alpha = 1;
        } else {
            const double factor = unpruned ? 1.0 : spec.area_factor * (table && spec.visible_area ? look.area_factor : 1.0);
            // A moving object stays in its own space: its motion-blur instance places it.
            owned.push_back(load_geometry(headers.reader(spec.file), plan, params, factor, spec.variation,
                                          spec.motion.empty() ? affine{spec.transform} : affine{}, spec.fade));
            obj.albedo_alpha = float(plan.alpha);
            if (table && spec.contrast == contrast_mode::shaded) use_table_means();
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
    if (table) {
        s.calibration = "table";
        s.area_factor = spec.visible_area ? (prototype ? mean_area_factor(*planned.table, g.plan.region.u) : look.area_factor) : 1.0;
        s.table_k_unpruned = look.k_unpruned;
        s.table_k_pruned = look.k_pruned;
        s.table_k_effective_unpruned = look.k_effective_unpruned;
        s.table_k_effective_pruned = look.k_effective_pruned;
        s.table_alpha_k = look.alpha_k;
        s.table_detail_unpruned = look.detail_unpruned;
        s.table_detail_pruned = look.detail_pruned;
    }
    // Drawn whole, nothing corrected: unpruned, or every chunk at u = 1.
    if (!spec.prune || (g.chunks > 0 ? g.chunk_u_min >= 1 : g.plan.region.u >= 1)) s.calibration = "none";
    s.k = asked.k;
    s.k1 = asked.k1;
    s.z = asked.z;
    s.kmax = params.kmax;
    s.distance = planned.distance;
    s.coc_px = planned.blur.coc_px;
    s.motion_px = planned.blur.motion_px;
    s.footprint_px = planned.footprint_px;
    s.z_screen = planned.blur.screen_z;
    s.u_screen = planned.u_screen;
    s.u_defocus = planned.u_defocus;
    s.u_motion = planned.u_motion;
    return obj;
}

// The object's geometry's bounds, placed (at each step, moving), added to
// world: the scale of the shadow rays' offset.
void add_bounds(bounds3f& world, const loaded_object& o, const render_object& spec) {
    const geometry& g = *o.geom;
    const bool moving = !o.motion.empty();
    if (o.instanced || moving) {
        for (const auto& m : moving ? o.motion : std::vector<std::array<float, 12>>{spec.transform}) {
            const bounds3f placed = affine{m}.apply(g.bounds);
            if (!placed.empty()) world.add(placed.lo), world.add(placed.hi);
        }
    } else if (!g.bounds.empty()) {
        world.add(g.bounds.lo), world.add(g.bounds.hi);
    }
}

// A tile's pass: the shadow offset is the whole frame's, so world must also
// hold the bounds of the objects the tile did not load. Only one whose
// conservative reach (cull_for_tile's) leaves world can change it: that one
// is loaded as the frame would load it, measured, and released at once.
void add_culled_bounds(bounds3f& world, const render_scene& scene, const pass_layout& layout, header_cache& headers) {
    auto inside = [&world](const bounds3f& b) {
        return !world.empty() && b.lo.x >= world.lo.x && b.lo.y >= world.lo.y && b.lo.z >= world.lo.z &&
               b.hi.x <= world.hi.x && b.hi.y <= world.hi.y && b.hi.z <= world.hi.z;
    };
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        const object_layout& ol = layout.objects[i];
        if (!ol.culled || ol.reach.empty() || inside(ol.reach)) continue;
        const render_object& spec = scene.objects[i];
        object_layout frame = ol;
        std::vector<std::unique_ptr<geometry>> owned;
        const geometry* proto = nullptr;
        if (ol.prototype >= 0) {
            const prototype_spec& p = layout.prototypes[size_t(ol.prototype)];
            prune_plan plan = p.plan;
            plan.kept = p.frame_kept;
            owned.push_back(load_geometry(headers.reader(p.file), plan, layout.objects[p.first_object].planned.params,
                                          p.area_factor, {}, affine{}, scene.objects[p.first_object].fade));
            proto = owned.back().get();
        } else {
            frame.planned.plan.kept = ol.frame_kept;
        }
        const loaded_object o = load_object(spec, scene, frame, headers, proto, owned);
        add_bounds(world, o, spec);
    }
}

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

}  // namespace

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
    // Packed faces: 8-bit corners where they are within a 256th of a pixel of
    // the camera's view, which a moving camera does not fix.
    packing_view view;
    view.fixed = !scene.motion.any();
    view.origin = scene.cam.position;
    view.origin_radius = float(scene.cam.lens_radius);
    view.pixel_tangent = float(2 * std::tan(scene.cam.fov_deg * std::numbers::pi / 360) / double(scene.cam.height));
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
            b.geometries.push_back(load_geometry(headers.reader(p.file), p.plan, planned.params, p.area_factor, {},
                                                 affine{}, first.fade));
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
            const bool moving = !o.motion.empty();
            add_bounds(world, o, scene.objects[i]);
            if (o.instanced) {
                ++b.instances;
            } else {
                quads += g.prefix.faces.size();
                b.elements_stored += o.stats.elements_loaded;
                if (layout.packed && !g.prefix.faces.empty() && g.prefix.faces.size() <= packed_max_faces) {
                    // A moving object is packed in its own space, where the camera's view is not fixed.
                    packing_view own = view;
                    own.fixed = view.fixed && !moving;
                    b.geometries.back()->pack(own);
                    b.packed_faces_8bit += g.packed.faces_8bit;
                    b.packed_faces_16bit += g.packed.faces_16bit;
                }
                if ((own_bvh || moving) && !g.prefix.faces.empty()) {
                    own_scene[i] = int64_t(b.object_scenes.size());
                    auto& scene_of = b.object_scenes.emplace_back(std::make_unique<embree_scene>(device, own_compact));
                    b.compact = b.compact || own_compact;
                    if (g.is_packed)
                        scene_of->add_packed(g.packed);
                    else
                        scene_of->add_quads(g.prefix.faces, g.positions.data(), g.positions.size() - 1, g.face_opacity);
                    scene_of->commit();
                }
            }
            loading.add(1);
        }
    }
    if (layout.culled > 0) add_culled_bounds(world, scene, layout, headers);
    b.prototypes = layout.prototypes.size();
    for (const auto& g : b.geometries)
        b.vertex_bytes += g->positions.capacity() * sizeof(vec3f) + g->packed.bytes() + g->own_vertices.capacity() * sizeof(vertex) +
                          g->own_faces.capacity() * sizeof(face) + g->face_element.capacity() * sizeof(uint32_t);
    // Per file, once however many objects share it: the header and tables
    // (read at open), and every chunk verified.
    for (const auto& [path, reader] : headers.readers) {
        const file_info& info = reader->info();
        b.mapped_bytes += std::min(info.file_bytes, table_bytes(info) + reader->chunks_verified() * info.chunk_bytes);
    }
    uint64_t flat_quads = 0;  // in the top-level BVH; a tile's culled objects count as the frame holds them
    for (size_t i = 0; i < b.objects.size(); ++i) {
        if (b.objects[i].instanced || own_scene[i] >= 0) continue;
        const object_layout& ol = layout.objects[i];
        const bool held_apart = (own_bvh || !scene.objects[i].motion.empty()) && ol.frame_kept > 0;  // its own BVH in the frame
        if (ol.culled && !held_apart && !scene.objects[i].chunks)
            flat_quads += headers.reader(scene.objects[i].file)->prefix(ol.frame_kept).faces.size();
        else
            flat_quads += b.objects[i].geom->prefix.faces.size();
    }
    b.culled = layout.culled;
    const bool flat_compact = compact_for(flat_quads);
    b.compact = b.compact || flat_compact;
    b.rtc = std::make_unique<embree_scene>(device, flat_compact);
    for (size_t i = 0; i < b.objects.size(); ++i) {
        // Every object takes one geometry id, its index: a mesh, an instance,
        // or (nothing kept) an empty mesh.
        const loaded_object& o = b.objects[i];
        const geometry& g = *o.geom;
        static constexpr std::array<float, 12> identity{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
        const bool moving = !o.motion.empty();
        if (o.instanced && !g.prefix.faces.empty() && moving)
            b.rtc->add_instance(*b.object_scenes[size_t(layout.objects[i].prototype)], o.motion);
        else if (o.instanced && !g.prefix.faces.empty())
            b.rtc->add_instance(*b.object_scenes[size_t(layout.objects[i].prototype)], scene.objects[i].transform);
        else if (own_scene[i] >= 0 && moving)
            b.rtc->add_instance(*b.object_scenes[size_t(own_scene[i])], o.motion);  // object space
        else if (own_scene[i] >= 0)
            b.rtc->add_instance(*b.object_scenes[size_t(own_scene[i])], identity);  // world space already
        else if (!o.instanced && g.is_packed)
            b.rtc->add_packed(g.packed);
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

}  // namespace sprune::render_detail
