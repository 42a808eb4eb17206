// prepare and prune, from the stages.
#include "sprune/pipeline.h"

#include "sprune/strands.h"

#include <chrono>
#include <cmath>
#include <filesystem>

namespace sprune {

namespace {
double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}
// Elements of zero area (every face degenerate) or of an area too large for
// a float draw nothing and would only take a place in the order: they are
// dropped, and their number returned. The drawn ones keep their order.
uint64_t drop_zero_area(element_set& set) {
    std::vector<uint32_t> order, dropped;
    for (uint32_t i = 0; i < set.elements.size(); ++i) {
        const float area = set.elements[i].area;
        (area > 0 && std::isfinite(area) ? order : dropped).push_back(i);
    }
    if (dropped.empty()) return 0;
    if (order.empty())
        throw error("every element has zero or overflowing area (" +
                    std::to_string(dropped.size()) + " elements): nothing to draw");
    const size_t kept = order.size();
    order.insert(order.end(), dropped.begin(), dropped.end());
    set = reorder(set, order);
    const element_record& last = set.elements[kept - 1];
    set.elements.resize(kept);
    set.vertices.resize(last.first_vertex + last.vertex_count);
    set.faces.resize(last.first_face + last.face_count);
    if (!set.normals.empty()) set.normals.resize(set.vertices.size());
    if (!set.widths.empty()) set.widths.resize(set.vertices.size());
    update_element_stats(set);
    return dropped.size();
}

// A mesh's lines as strands, each point's width the mesh's or params.width.
element_set find_strands(const mesh& input, const prepare_params& params) {
    if (input.face_count() > 0)
        throw error("the mesh has both faces (" + std::to_string(input.face_count()) + ") and lines (" +
                    std::to_string(input.line_count()) + "): prepare each into a file of its own");
    const bool widths = !input.widths.empty();
    if (widths && input.widths.size() != input.positions.size())
        throw error("mesh has " + std::to_string(input.widths.size()) + " widths for " +
                    std::to_string(input.positions.size()) + " vertices");
    if (!widths && !(params.width > 0 && std::isfinite(params.width)))
        throw error(params.width == 0 ? "the strands have no widths: give --width"
                                      : "--width must be finite and > 0 (got " + short_number(params.width) + ")");
    const bool colours = input.colors.size() == input.positions.size();
    strand_input strands;
    strands.kind = params.curve.value_or(input.bspline_lines ? element_kind::bspline : element_kind::linear);
    strands.width = params.width;
    strands.sizes = input.line_sizes;
    strands.positions.reserve(input.line_indices.size());
    for (uint32_t v : input.line_indices) {
        if (v >= input.positions.size()) throw error("line index " + std::to_string(v) + " is out of range");
        strands.positions.push_back(input.positions[v]);
        if (colours) strands.colors.push_back(input.colors[v]);
        if (widths) strands.widths.push_back(input.widths[v]);
    }
    return make_strands(strands, params.strand_type);
}

}  // namespace

namespace {
// Zero-area elements dropped, the rest in reverse pruning order; start: when finding them began.
element_set order_found(element_set found, const prepare_params& params, prepare_stats* stats,
                        std::chrono::steady_clock::time_point start) {
    const uint64_t skipped = drop_zero_area(found);
    double found_seconds = seconds_since(start);
    start = std::chrono::steady_clock::now();
    std::vector<vec3f> pivots(found.elements.size());
    for (size_t i = 0; i < pivots.size(); ++i) pivots[i] = found.elements[i].pivot;
    std::vector<uint32_t> order = pruning_order(pivots, params.order, params.seed);
    element_set ordered = reorder(found, order);
    if (stats) {
        stats->elements = ordered.elements.size();
        stats->zero_area_skipped = skipped;
        stats->elements_seconds = found_seconds;
        stats->order_seconds = seconds_since(start);
    }
    return ordered;
}
}  // namespace

element_set prepare_elements(const mesh& input, const prepare_params& params,
                             prepare_stats* stats) {
    auto start = std::chrono::steady_clock::now();
    element_set found = input.line_count() > 0 ? find_strands(input, params)
                                               : find_elements(input, {params.type, params.mode, params.weld});
    if (stats) {
        stats->faces_read = input.face_count();
        stats->lines_read = input.line_count();
    }
    return order_found(std::move(found), params, stats, start);
}

element_set prepare_strands(const strand_input& input, const prepare_params& params, prepare_stats* stats) {
    auto start = std::chrono::steady_clock::now();
    element_set found = make_strands(input, params.strand_type);
    if (stats) stats->lines_read = input.sizes.size();
    return order_found(std::move(found), params, stats, start);
}

element_set prepare_mesh_file(const std::string& input_path, const prepare_params& params,
                              prepare_stats* stats) {
    auto start = std::chrono::steady_clock::now();
    mesh input = read_mesh(input_path);
    if (stats) stats->import_seconds = seconds_since(start);
    try {
        return prepare_elements(input, params, stats);
    } catch (const error& e) {
        throw error(input_path + ": " + e.what());
    }
}

prepare_stats prepare_file(const std::string& input_path, const std::string& output_path,
                           const prepare_params& params) {
    refuse_overwrite(input_path, output_path);
    prepare_stats stats;
    element_set set = prepare_mesh_file(input_path, params, &stats);
    auto start = std::chrono::steady_clock::now();
    write_sprune(output_path, set, {params.order, params.seed});
    stats.write_seconds = seconds_since(start);
    return stats;
}

pruned_object prune_file(sprune_reader& file, const view_spec& view, const prune_params& params,
                         fade_mode fade) {
    const file_info& info = file.info();
    pruned_object out;
    out.plan = make_plan(info.types, info.element_count, info.bounds, view, params);
    out.fade = fade;
    out.prefix = file.prefix(out.plan.kept);
    if (params.exact_area) apply_exact_area(out.plan, info.types, out.prefix.elements);
    if (params.use_table && info.calibration) apply_calibration(out.plan, *info.calibration, params);
    if (fades_by_opacity(out.plan, fade)) {
        out.opacity.resize(out.prefix.elements.size());
        for (size_t i = 0; i < out.opacity.size(); ++i)
            out.opacity[i] = float(element_opacity(out.plan, i));
    }
    out.vertices.resize(out.prefix.vertices.size());
    out.normals.resize(out.prefix.normals.size());
    prune_vertices(faded_shape(out.plan, fade), out.prefix.elements, out.prefix.vertices,
                   out.prefix.normals, out.vertices, out.normals);
    out.widths.resize(out.prefix.widths.size());
    if (!out.widths.empty()) prune_widths(faded_shape(out.plan, fade), out.prefix.elements, out.prefix.widths, out.widths);
    return out;
}

void refuse_overwrite(const std::string& input, const std::string& output) {
    std::error_code ec;
    if (std::filesystem::exists(output, ec) && std::filesystem::equivalent(input, output, ec))
        throw error(output + ": the output is the input; refusing to overwrite it");
}

mesh to_mesh(std::span<const face> faces, std::span<const vertex> vertices,
             std::span<const vec3f> normals) {
    mesh m;
    m.positions.resize(vertices.size());
    m.colors.resize(vertices.size());
    for (size_t i = 0; i < vertices.size(); ++i) {
        m.positions[i] = vertices[i].position;
        m.colors[i] = vertices[i].color;
    }
    m.normals.assign(normals.begin(), normals.end());
    m.face_sizes.reserve(faces.size());
    m.face_indices.reserve(faces.size() * 4);
    for (const face& f : faces) {
        uint32_t corners = f.is_triangle() ? 3 : 4;
        m.face_sizes.push_back(corners);
        m.face_indices.insert(m.face_indices.end(), f.v, f.v + corners);
    }
    return m;
}

namespace {
// A pruned object of strands: each kept strand a line through its own
// vertices (scaled and recoloured), with its scaled widths.
mesh strands_mesh(const pruned_object& pruned) {
    mesh m;
    m.positions.resize(pruned.vertices.size());
    m.colors.resize(pruned.vertices.size());
    for (size_t i = 0; i < pruned.vertices.size(); ++i) {
        m.positions[i] = pruned.vertices[i].position;
        m.colors[i] = pruned.vertices[i].color;
    }
    m.widths = pruned.widths;
    if (m.widths.size() != m.positions.size()) throw error("strand widths do not match the vertices");
    const std::span<const element_record> elements = pruned.prefix.elements;
    const uint32_t first = elements.empty() ? 0 : elements.front().first_vertex;
    m.line_sizes.reserve(elements.size());
    m.line_indices.reserve(m.positions.size());
    m.bspline_lines = !elements.empty() && elements.front().kind == element_kind::bspline;
    for (const element_record& element : elements) {
        if (!element.strand()) throw error("an object of strands and polygons cannot be written as a mesh");
        if ((element.kind == element_kind::bspline) != m.bspline_lines)
            throw error("an object of polyline and B-spline strands cannot be written as one mesh");
        if (element.first_vertex - first + uint64_t(element.vertex_count) > m.positions.size())
            throw error("element vertices out of range");
        m.line_sizes.push_back(element.vertex_count);
        for (uint32_t k = 0; k < element.vertex_count; ++k) m.line_indices.push_back(element.first_vertex - first + k);
    }
    return m;
}
}  // namespace

mesh to_mesh(const pruned_object& pruned, std::span<const element_type> types) {
    if (!pruned.widths.empty()) return strands_mesh(pruned);
    mesh m = to_mesh(pruned.prefix.faces, pruned.vertices, pruned.normals);
    for (const element_type& type : types) m.group_names.push_back(type.name);
    m.face_groups.resize(m.face_count());
    for (const element_record& element : pruned.prefix.elements) {
        if (element.type >= types.size())
            throw error("element type " + std::to_string(element.type) + " out of range (" +
                        std::to_string(types.size()) + " types)");
        const size_t first = element.first_face - pruned.prefix.elements.front().first_face;
        if (first + element.face_count > m.face_groups.size())
            throw error("element faces out of range");
        std::fill_n(m.face_groups.begin() + ptrdiff_t(first), element.face_count,
                    uint32_t(element.type));
    }
    return m;
}

}  // namespace sprune
