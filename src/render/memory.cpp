// The renderer's memory estimate and budget: what a pass will need, from the
// files' headers and the pruning plans alone, before anything is built.
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <numbers>

#include "packed_faces.h"
#include "render_detail.h"

namespace sprune {
namespace render_detail {

namespace {

// The memory estimate's constants, measured with Embree 3.13.5's memory
// monitor (render_stats.embree_bytes, the peak) on the built-in plant loaded
// whole, 2 threads, 300 to 1.28 M quads in one object and 50 objects of 20 k:
//   default build: peak 109 to 134 bytes a quad (300 quads: 148, the per-object
//                  part included); 75 to 81 bytes a quad held after the build;
//   compact build: peak 36 to 91 bytes a quad, not monotone in size (Embree
//                  shares its primitive array with the BVH above some size:
//                  1 M quads 38, 700 k 84); about 37 bytes a quad held after;
//   one object of one quad: 1184 bytes.
// The constants are the largest peaks with a margin of 12 to 14%: the
// estimate is meant as a bound, and overstates compact builds of a million
// quads and more by up to 2.8 times.
constexpr double embree_quad_bytes = 150;
constexpr double embree_compact_quad_bytes = 104;
// A BVH of its own per prototype or flattened object (two levels): what is
// held after each build, measured the same way on landscapes (200 varied
// instances, 4.9 M quads: 78.5 default, 37.2 compact; 40 prototypes of 1 M
// quads in all: 81 default), with a margin of 10%; and on top, one build's
// scratch, the peak constant less the held one times the largest BVH.
constexpr double embree_held_quad_bytes = 89;
constexpr double embree_held_compact_quad_bytes = 41;
constexpr uint64_t embree_object_bytes = 2048;
// Packed faces (packed_faces.h), measured the same way on landscapes of
// varied bushes (200 and 2,000 of 50 k leaves, clusters of 16): Embree's
// user geometry holds about 75 bytes a cluster at its peak, with a margin
// of 10%; the faces' own bytes are counted exactly below.
constexpr double embree_packed_cluster_bytes = 82;
// sprune's own per object: the loaded object, its reader, its stats (measured
// sizeof about 0.6 KiB), and its reader's byte per checksum chunk (added below).
constexpr uint64_t object_bytes = 1024;

std::string bytes_text(uint64_t bytes) {
    char text[32];
    if (bytes >= (uint64_t(1) << 30))
        std::snprintf(text, sizeof text, "%.2f GiB", double(bytes) / double(uint64_t(1) << 30));
    else if (bytes >= (uint64_t(1) << 20))
        std::snprintf(text, sizeof text, "%.1f MiB", double(bytes) / double(1 << 20));
    else
        std::snprintf(text, sizeof text, "%.1f KiB", double(bytes) / 1024);
    return text;
}

}  // namespace

namespace {

// The share of an object's packed faces whose clusters take 8-bit corners
// (pack_faces): a cluster of packed_cluster_faces faces spans about the cube
// root of its share of the object's volume, or two of its elements (as the
// area correction grows them) where those are larger; its 8-bit grid's error
// against the pixel's size at the nearest and farthest points of the
// object's bounds, linear between them.
double packed_share_8bit(const render_object& spec, const render_scene& scene, const file_info& info, uint64_t kept) {
    if (scene.motion.any() || !spec.motion.empty() || kept == 0 || info.bounds.empty()) return 0;
    const affine xf{spec.transform};
    const bounds3f box = xf.apply(info.bounds);
    const vec3f size = box.hi - box.lo;
    const double volume = std::max(1e-30, double(size.x) * double(size.y) * double(size.z));
    const double u = std::max(1e-9, double(kept) / double(std::max<uint64_t>(1, info.element_count)));
    const double element = element_size(info.types, info.element_count, xf.scale()) / std::sqrt(u);
    const double extent = std::max(std::cbrt(volume * packed_cluster_faces / double(kept)), 2 * element);
    const double error = 0.5 * std::sqrt(3.0) * extent / 255;
    const double pixel = 2 * std::tan(scene.cam.fov_deg * std::numbers::pi / 360) / double(scene.cam.height);
    const vec3f c = scene.cam.position;
    const vec3f nearest{std::clamp(c.x, box.lo.x, box.hi.x), std::clamp(c.y, box.lo.y, box.hi.y),
                        std::clamp(c.z, box.lo.z, box.hi.z)};
    const vec3f farthest{c.x < box.center().x ? box.hi.x : box.lo.x, c.y < box.center().y ? box.hi.y : box.lo.y,
                         c.z < box.center().z ? box.hi.z : box.lo.z};
    // The distance at which the grid's error is packed_pixel_tolerance of a pixel.
    const double from = error / (double(packed_pixel_tolerance) * pixel) + scene.cam.lens_radius;
    const double near = length(nearest - c), far = length(farthest - c);
    if (from <= near) return 1;
    if (from >= far) return 0;
    return (far - from) / (far - near);
}

}  // namespace

memory_estimate estimate_pass(const render_scene& scene, pass_kind pass, header_cache& headers) {
    memory_estimate e;
    const render_settings& s = scene.settings;
    const pass_layout layout = layout_pass(scene, pass, headers);
    uint64_t types = 0;
    // Per file, the largest prefix any of its objects reads: the pages mapped.
    struct prefix_size {
        uint64_t kept = 0, faces = 0, vertices = 0;
    };
    std::map<std::string, prefix_size> largest;
    uint64_t scratch = 0;  // the largest prefix's pruned vertices, a transient copy while loading
    // The geometry held: a prefix's faces and vertices in proportion to its
    // elements (exact for u = 1; elements of one object are alike in size,
    // and their order is random).
    // chunked: the object's kept faces and vertices are copies (recoloured),
    // with a face-to-element table, besides the positions.
    // A packed object: its faces' corners, 12 bytes (8 bits) or 24, the
    // share of 8 bits from where its clusters are (packed_share_8bit), its
    // face indices, clusters, and Embree's bytes a cluster; its positions
    // only while it is packed.
    double packed_embree = 0;
    auto hold = [&](const std::string& file, uint64_t kept_elements, bool chunked = false,
                    const render_object* packed = nullptr) -> uint64_t {
        const file_info& info = headers.get(file);
        const uint64_t n = info.element_count;
        const uint64_t kept = std::min(n, kept_elements);
        auto share = [&](uint64_t count) {
            return n == 0 ? 0 : std::min(count, uint64_t(std::ceil(double(count) * double(kept) / double(n))));
        };
        const uint64_t faces = share(info.face_count), vertices = share(info.vertex_count);
        e.quads += faces;
        if (packed && faces > 0 && faces <= packed_max_faces) {
            const uint64_t clusters = (faces + packed_cluster_faces - 1) / packed_cluster_faces;
            const double narrow = packed_share_8bit(*packed, scene, info, kept);
            e.vertex_bytes += uint64_t(double(clusters * packed_cluster_faces * 12) * (2 - narrow)) +
                              faces * (faces <= 65536 ? 2 : 4) + clusters * sizeof(packed_faces::cluster);
            packed_embree += double(clusters) * embree_packed_cluster_bytes;
            scratch = std::max(scratch, vertices * (sizeof(vertex) + sizeof(vec3f)));
        } else {
            e.vertex_bytes += (vertices + 1) * sizeof(vec3f);
            scratch = std::max(scratch, vertices * sizeof(vertex));
        }
        if (chunked) e.vertex_bytes += vertices * sizeof(vertex) + faces * (sizeof(face) + sizeof(uint32_t));
        prefix_size& l = largest[file];
        if (kept > l.kept) l = {kept, faces, vertices};
        return faces;
    };
    // Embree's bytes: BVHs of their own (prototypes, and flattened objects
    // under two levels) keep the held constant and add one build's scratch;
    // one BVH over the flattened objects peaks at the peak constant.
    auto compact_for = [&s](uint64_t quads) {
        return s.compact == compact_mode::on || (s.compact == compact_mode::automatic && quads >= s.compact_threshold);
    };
    double embree = 0, scratch_bvh = 0;
    auto chunked = [](const render_object& spec, const object_layout& ol) { return spec.chunks && !ol.planned.unpruned; };
    auto own_bvh = [&](uint64_t quads, bool compact) {
        e.compact = e.compact || compact;
        embree += double(quads) * (compact ? embree_held_compact_quad_bytes : embree_held_quad_bytes);
        scratch_bvh = std::max(scratch_bvh, double(quads) * (compact ? embree_compact_quad_bytes - embree_held_compact_quad_bytes
                                                                      : embree_quad_bytes - embree_held_quad_bytes));
    };
    for (const prototype_spec& p : layout.prototypes) {
        uint64_t quads = hold(p.file, p.plan.kept);
        own_bvh(quads, compact_for(quads));
    }
    e.prototypes = layout.prototypes.size();
    uint64_t flat_quads = 0;
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        const render_object& spec = scene.objects[i];
        const object_layout& ol = layout.objects[i];
        if (ol.prototype >= 0) {
            ++e.instances;
        } else {
            // Packed where it fits (hold counts it), else Embree's quads.
            const uint64_t quads = hold(spec.file, ol.planned.plan.kept, chunked(spec, ol), layout.packed ? &spec : nullptr);
            const bool packs = layout.packed && quads <= packed_max_faces;
            if (!packs && layout.own_bvh)
                own_bvh(quads, layout.own_compact);
            else if (!packs)
                flat_quads += quads;
        }
        e.objects += 1;
        e.fixed_bytes += object_bytes;
        types += std::max<uint64_t>(1, headers.get(spec.file).types.size());
    }
    for (const auto& [file, l] : largest) {
        const file_info& info = headers.get(file);
        e.mapped_bytes += prefix_bytes(info, l.kept, l.faces, l.vertices);
        e.fixed_bytes += info.chunk_bytes > 0 ? info.file_bytes / info.chunk_bytes + 1 : 0;  // the reader's chunk flags
    }
    e.fixed_bytes += scratch;
    e.triangles = 2 * e.quads;
    if (flat_quads > 0) {
        e.compact = e.compact || compact_for(flat_quads);
        embree += double(flat_quads) * (compact_for(flat_quads) ? embree_compact_quad_bytes : embree_quad_bytes);
    }
    embree += scratch_bvh + packed_embree;
    e.embree_bytes = uint64_t(embree) + (e.objects + e.prototypes) * embree_object_bytes;
    // The image, and the calibration's images (at most three held at once):
    // whole frames, which they are where the objects cover few of the sparse
    // pixels (render.cpp), and an upper bound on the sparse ones.
    const uint64_t pixels = uint64_t(scene.cam.width) * uint64_t(scene.cam.height);
    e.fixed_bytes += 4 * sizeof(float) * pixels;
    if (std::any_of(scene.objects.begin(), scene.objects.end(), needs_calibration))
        e.fixed_bytes += 3 * 4 * sizeof(float) * pixels;
    // A lone object's shaded contrast from its table, applied after the
    // pass (render.cpp): per pixel its hit colour and coverage, and their
    // sums along rows and over the window (an upper bound: the object's
    // table is not read here, and the sums cover its rectangle alone).
    if (pass == pass_kind::image && scene.objects.size() == 1 && scene.objects[0].contrast == contrast_mode::shaded)
        e.fixed_bytes += 3 * 4 * sizeof(double) * pixels;
    // The per-row sums (pass_sums, one per image row): per object a vector of
    // 4 doubles a type and three counters, with the vectors' own headers.
    // Only passes that measure per object (calibration, counting) keep them.
    e.fixed_bytes += uint64_t(scene.cam.height) * 128;
    if (s.count_elements || std::any_of(scene.objects.begin(), scene.objects.end(), needs_calibration))
        e.fixed_bytes += uint64_t(scene.cam.height) * (e.objects * (24 + 3 * 8 + 16) + types * 4 * sizeof(double));
    return e;
}

void check_budget(const memory_estimate& e, uint64_t budget, bool prepass) {
    if (e.total() <= budget) return;
    char counts[96];
    std::snprintf(counts, sizeof counts, "%llu %s, %.3g million triangles kept", (unsigned long long)e.objects,
                  e.objects == 1 ? "object" : "objects", double(e.triangles) * 1e-6);
    if (prepass)
        throw error("the calibration pre-pass (calibrated objects unpruned) needs an estimated " +
                    bytes_text(e.total()) + " (" + counts + ") over the memory budget of " + bytes_text(budget) +
                    "; skip it with --area on --contrast albedo, lower the resolution, or raise --memory-budget");
    throw error("scene needs an estimated " + bytes_text(e.total()) + " (" + counts +
                ") over the memory budget of " + bytes_text(budget) +
                "; prune more (--prune on), lower the resolution, or raise --memory-budget");
}

}  // namespace render_detail

using render_detail::header_cache;
using render_detail::needs_calibration;
using render_detail::pass_kind;

memory_estimate estimate_render_memory(const render_scene& input, bool unpruned) {
    const render_scene scene = render_detail::resolve_tables(input);
    header_cache headers;
    if (unpruned) {
        render_scene whole = scene;
        for (render_object& o : whole.objects) o.prune = false;
        return estimate_pass(whole, pass_kind::image, headers);
    }
    memory_estimate image = estimate_pass(scene, pass_kind::image, headers);
    if (!std::any_of(scene.objects.begin(), scene.objects.end(), needs_calibration)) return image;
    memory_estimate pre = estimate_pass(scene, pass_kind::prepass, headers);
    return pre.total() > image.total() ? pre : image;
}

uint64_t default_memory_budget() {
    long pages = ::sysconf(_SC_PHYS_PAGES), page_size = ::sysconf(_SC_PAGESIZE);
    uint64_t physical = pages > 0 && page_size > 0 ? uint64_t(pages) * uint64_t(page_size) : 0;
    // A container's limit (cgroup v2) is what the kernel kills at, when lower.
    std::ifstream limit_file("/sys/fs/cgroup/memory.max");
    uint64_t limit = 0;
    if (limit_file >> limit && limit > 0 && (physical == 0 || limit < physical)) physical = limit;
    if (physical == 0) physical = uint64_t(8) << 30;  // unknown: assume 8 GiB
    return physical / 5 * 4;
}

}  // namespace sprune
