// Objects that span many distances: a z per chunk of elements (chunks.h).
#include "sprune/chunks.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>

#include "sprune/transform.h"

namespace sprune {

namespace {

double diagonal(const bounds3f& b) { return b.empty() ? 0 : double(length(b.extent())); }

// The object's plan at a world distance: z as the renderer computes it for a
// whole object (a camera at the point itself: z -> 0, nothing pruned).
prune_plan plan_at(const file_info& info, double distance, double element_size, const chunk_view& view,
                   const prune_params& params) {
    double z = z_from_distance(distance, view.fov_deg, view.height_px, element_size);
    return make_plan(info.types, info.element_count, info.bounds, {.z = std::max(z, 1e-9)}, params);
}

// A node of the k-d tree over the prefix's world pivots: members[begin, end).
struct node {
    uint64_t begin = 0, end = 0;
    bounds3f bounds;
    double distance = 0;
    int64_t left = -1, right = -1;
};

// How far over max_spread a node is: diagonal over distance (infinite for a
// node around the camera, 0 for one point).
double spread(const node& n) {
    double d = diagonal(n.bounds);
    if (d == 0) return 0;
    return n.distance > 0 ? d / n.distance : std::numeric_limits<double>::infinity();
}

}  // namespace

void validate(const chunk_view& view) {
    if (!is_finite(view.camera)) throw error("the camera position must be finite");
    for (float v : view.transform)
        if (!std::isfinite(v)) throw error("the object's transform must be finite");
    double scale = affine{view.transform}.scale();
    if (!(scale > 0) || !std::isfinite(scale))
        throw error("the object's transform must not flatten space (its determinant is " +
                    short_number(scale * scale * scale) + ")");
    if (!(view.fov_deg > 0 && view.fov_deg < 180))
        throw error("fov must be in (0, 180) degrees (got " + short_number(view.fov_deg) + ")");
    if (view.height_px < 1) throw error("height must be at least 1 pixel (got " + short_number(view.height_px) + ")");
}

void validate(const chunk_params& params) {
    if (!(params.max_spread > 0) || !std::isfinite(params.max_spread))
        throw error("max_spread must be a finite number > 0 (got " + short_number(params.max_spread) + ")");
    if (params.min_elements < 1) throw error("min_elements must be at least 1");
    if (params.max_chunks < 1) throw error("max_chunks must be at least 1");
}

double world_element_size(const file_info& info, const chunk_view& view) {
    return element_size(info.types, info.element_count, affine{view.transform}.scale());
}

prune_plan nearest_plan(const file_info& info, const chunk_view& view, const prune_params& params) {
    validate(view);
    // The world bounds of the transformed box hold every transformed point,
    // so no element is nearer than their nearest point.
    const bounds3f world = affine{view.transform}.apply(info.bounds);
    double distance = 0;
    if (!world.empty()) {
        vec3f c = view.camera;
        vec3f nearest{std::clamp(c.x, world.lo.x, world.hi.x), std::clamp(c.y, world.lo.y, world.hi.y),
                      std::clamp(c.z, world.lo.z, world.hi.z)};
        distance = length(nearest - c);
    }
    return plan_at(info, distance, world_element_size(info, view), view, params);
}

uint64_t chunked_prefix_count(const file_info& info, const chunk_view& view, const prune_params& params) {
    return nearest_plan(info, view, params).kept;
}

chunk_layout form_chunks(const file_info& info, const element_prefix& prefix, const chunk_view& view,
                         const prune_params& params, const chunk_params& chunking) {
    validate(params);
    validate(chunking);
    uint64_t needed = chunked_prefix_count(info, view, params);  // validates view
    uint64_t count = prefix.elements.size();
    if (count > info.element_count)
        throw error("the prefix holds " + std::to_string(count) + " elements, more than the object's " +
                    std::to_string(info.element_count));
    if (count < needed)
        throw error("the prefix holds " + std::to_string(count) + " elements; this view needs " +
                    std::to_string(needed) + " (chunked_prefix_count)");
    if (count > std::numeric_limits<uint32_t>::max())
        throw error("at most 2^32 - 1 elements can be chunked (got " + std::to_string(count) + ")");

    chunk_layout layout;
    layout.prefix = count;
    if (count == 0) return layout;
    // World pivots beside their ranks, contiguous, so that the splits and the
    // bounds scans stream through memory.
    struct item {
        vec3f pivot;
        uint32_t rank;
    };
    std::vector<item> items(count);
    const affine xf{view.transform};
    for (uint64_t i = 0; i < count; ++i) items[i] = {xf.apply(prefix.elements[i].pivot), uint32_t(i)};
    std::vector<node> nodes;
    auto make_node = [&](uint64_t begin, uint64_t end) {
        node n;
        n.begin = begin;
        n.end = end;
        vec3f lo = items[begin].pivot, hi = lo;
        for (uint64_t i = begin + 1; i < end; ++i) {
            vec3f p = items[i].pivot;
            lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
            hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
        }
        n.bounds.lo = lo;
        n.bounds.hi = hi;
        n.distance = length(n.bounds.center() - view.camera);
        nodes.push_back(n);
        return int64_t(nodes.size() - 1);
    };
    auto splittable = [&](const node& n) {
        return n.end - n.begin > chunking.min_elements && diagonal(n.bounds) > chunking.max_spread * n.distance;
    };
    // Most over first; equal ones in the order they were made, for determinism.
    auto later = [&](int64_t a, int64_t b) {
        double sa = spread(nodes[a]), sb = spread(nodes[b]);
        return sa != sb ? sa < sb : a > b;
    };
    std::priority_queue<int64_t, std::vector<int64_t>, decltype(later)> queue(later);
    if (splittable(nodes[make_node(0, count)])) queue.push(0);
    uint64_t leaves = 1;
    while (!queue.empty() && leaves < chunking.max_chunks) {
        int64_t id = queue.top();
        queue.pop();
        node n = nodes[id];
        vec3f e = n.bounds.extent();
        int axis = e.x >= e.y && e.x >= e.z ? 0 : e.y >= e.z ? 1 : 2;
        uint64_t mid = n.begin + (n.end - n.begin) / 2;
        // (position, rank) is a strict order, so the halves are one set whatever
        // the nth_element implementation.
        std::nth_element(items.begin() + n.begin, items.begin() + mid, items.begin() + n.end,
                         [axis](const item& a, const item& b) {
                             float pa = component(a.pivot, axis), pb = component(b.pivot, axis);
                             return pa != pb ? pa < pb : a.rank < b.rank;
                         });
        int64_t left = make_node(n.begin, mid), right = make_node(mid, n.end);
        nodes[id].left = left;
        nodes[id].right = right;
        ++leaves;
        for (int64_t child : {left, right})
            if (splittable(nodes[child])) queue.push(child);
    }
    layout.members.resize(count);
    for (uint64_t i = 0; i < count; ++i) layout.members[i] = items[i].rank;
    items = {};

    double element_size = world_element_size(info, view);
    std::vector<int64_t> stack{0};
    while (!stack.empty()) {  // leaves left to right: the members array's order
        const node n = nodes[stack.back()];
        stack.pop_back();
        if (n.left >= 0) {
            stack.push_back(n.right);
            stack.push_back(n.left);
            continue;
        }
        auto begin = layout.members.begin() + n.begin, end = layout.members.begin() + n.end;
        std::sort(begin, end);
        chunk c;
        c.bounds = n.bounds;
        c.distance = n.distance;
        c.first_member = n.begin;
        c.elements = n.end - n.begin;
        c.plan = plan_at(info, n.distance, element_size, view, params);
        c.kept = std::lower_bound(begin, end, c.plan.kept) - begin;
        if (params.exact_area) {
            // Per type: the kept elements' scaled area made equal to the
            // chunk's whole area, estimated as its prefix area times n / prefix.
            std::vector<double> whole(info.types.size(), 0.0), kept(info.types.size(), 0.0);
            for (auto it = begin; it != end; ++it) {
                const element_record& r = prefix.elements[*it];
                if (r.type >= whole.size()) continue;
                whole[r.type] += r.area;
                if (*it < c.plan.kept) kept[r.type] += element_scale(c.plan, *it, r.type) * r.area;
            }
            double to_whole = double(info.element_count) / double(count);
            for (size_t t = 0; t < whole.size(); ++t)
                if (kept[t] > 0) c.plan.type_factor[t] = whole[t] * to_whole / kept[t];
        }
        layout.chunks.push_back(std::move(c));
    }
    return layout;
}

chunked_result build_chunks(chunk_layout layout, const element_prefix& prefix) {
    chunked_result result;
    result.prefix = layout.prefix;
    if (layout.prefix > prefix.elements.size() || layout.members.size() != layout.prefix)
        throw error("build_chunks: the layout was formed from a longer prefix than the one given");
    bool normals = !prefix.normals.empty();
    uint64_t faces = 0, verts = 0;
    for (chunk& c : layout.chunks) {
        c.first_face = faces;
        c.first_vertex = verts;
        for (uint64_t m = c.first_member; m < c.first_member + c.kept; ++m) {
            const element_record& e = prefix.elements[layout.members[m]];
            faces += e.face_count;
            verts += e.vertex_count;
        }
        c.face_count = faces - c.first_face;
        c.vertex_count = verts - c.first_vertex;
        result.kept += c.kept;
    }
    result.faces.resize(faces);
    result.vertices.resize(verts);
    if (normals) result.normals.resize(verts);

    // Per chunk: whether it is copied as it is (nothing pruned, nothing
    // recoloured, as prune_vertices does), its colour offsets, and where its
    // next element goes.
    struct writer {
        bool verbatim;
        float alpha;
        std::vector<vec3f> color_offset;
        uint64_t face_at, vertex_at;
    };
    std::vector<writer> writers;
    writers.reserve(layout.chunks.size());
    constexpr uint32_t dropped = std::numeric_limits<uint32_t>::max();
    std::vector<uint32_t> chunk_of(layout.prefix, dropped);  // by rank: the chunk keeping it
    uint64_t last = 0;
    for (size_t ci = 0; ci < layout.chunks.size(); ++ci) {
        const chunk& c = layout.chunks[ci];
        const prune_plan& plan = c.plan;
        writer w{plan.region.u >= 1 && plan.alpha == 1, float(plan.alpha), {}, c.first_face, c.first_vertex};
        for (const vec3f& mean : plan.type_means) w.color_offset.push_back(mean * (1 - w.alpha));
        writers.push_back(std::move(w));
        for (uint64_t m = c.first_member; m < c.first_member + c.kept; ++m) {
            chunk_of[layout.members[m]] = uint32_t(ci);
            last = std::max<uint64_t>(last, layout.members[m] + 1);
        }
    }
    // In rank order, so the file's prefix is read front to back; each chunk's
    // elements land in rank order in its own range.
    for (uint64_t rank = 0; rank < last; ++rank) {
        if (chunk_of[rank] == dropped) continue;
        const chunk& c = layout.chunks[chunk_of[rank]];
        writer& w = writers[chunk_of[rank]];
        const element_record& e = prefix.elements[rank];
        uint32_t shift = uint32_t(w.vertex_at) - e.first_vertex;  // mod 2^32: old index + shift = new
        for (uint32_t f = 0; f < e.face_count; ++f) {
            face out = prefix.faces[e.first_face + f];
            for (uint32_t& v : out.v) v += shift;
            result.faces[w.face_at++] = out;
        }
        const vertex* in = prefix.vertices.data() + e.first_vertex;
        vertex* out = result.vertices.data() + w.vertex_at;
        const vec3f* in_normals = normals ? prefix.normals.data() + e.first_vertex : nullptr;
        vec3f* out_normals = normals ? result.normals.data() + w.vertex_at : nullptr;
        if (w.verbatim) {
            std::copy(in, in + e.vertex_count, out);
            if (normals) std::copy(in_normals, in_normals + e.vertex_count, out_normals);
        } else {
            size_t type = e.type < w.color_offset.size() ? e.type : 0;
            vec3f offset = w.color_offset.empty() ? vec3f{} : w.color_offset[type];
            prune_element(e, float(element_scale(c.plan, rank, e.type)), w.alpha, offset, in, out, in_normals,
                          out_normals);
        }
        w.vertex_at += e.vertex_count;
    }
    result.chunks = std::move(layout.chunks);
    return result;
}

chunked_result prune_chunked(const file_info& info, const element_prefix& prefix, const chunk_view& view,
                             const prune_params& params, const chunk_params& chunking) {
    return build_chunks(form_chunks(info, prefix, view, params, chunking), prefix);
}

}  // namespace sprune
