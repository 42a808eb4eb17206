// The render stats as JSON (render.h's stats_json).
#include <nlohmann/json.hpp>

#include "sprune/render/render.h"

namespace sprune {

using json = nlohmann::json;

std::string stats_json(const render_stats& s) {
    auto object = [&s](const object_render_stats& o) {
        json j = {{"file", o.file},           {"elements_total", o.elements_total},
                  {"elements_loaded", o.elements_loaded}, {"triangles", o.triangles},
                  {"u", o.u},                 {"alpha", o.alpha},
                  {"k", o.k},                 {"k1", o.k1},
                  {"z", o.z},                 {"kmax", o.kmax},
                  {"distance", o.distance},
                  {"blur", {{"coc_px", o.coc_px},
                            {"motion_px", o.motion_px},
                            {"footprint_px", o.footprint_px},
                            {"z_screen", o.z_screen},
                            {"u_screen", o.u_screen},
                            {"u_defocus", o.u_defocus},
                            {"u_motion", o.u_motion}}}};
        if (!o.mean_shaded.empty()) {
            json means = json::array();
            for (vec3f c : o.mean_shaded) means.push_back({c.x, c.y, c.z});
            j["mean_shaded"] = means;
            json pruned = json::array();
            for (vec3f c : o.mean_pruned) pruned.push_back({c.x, c.y, c.z});
            j["mean_pruned"] = pruned;
        }
        if (o.fade_coverage[0] > 0) j["fade_coverage"] = {o.fade_coverage[0], o.fade_coverage[1], o.fade_coverage[2]};
        if (o.prepass_coverage[0] > 0) {
            j["area_factor"] = o.area_factor;
            j["prepass_coverage"] = {o.prepass_coverage[0], o.prepass_coverage[1], o.prepass_coverage[2]};
            j["prepass_variance"] = {o.prepass_variance[0], o.prepass_variance[1]};
            if (o.area_first_guess[0] > 0) j["area_first_guess"] = {o.area_first_guess[0], o.area_first_guess[1]};
        }
        j["calibration"] = o.calibration;
        if (o.calibration == "table") {
            j["area_factor"] = o.area_factor;
            j["table_k"] = {o.table_k_unpruned, o.table_k_pruned};
            j["table_k_effective"] = {o.table_k_effective_unpruned, o.table_k_effective_pruned};
            j["table_alpha_k"] = o.table_alpha_k;
            if (o.table_detail_unpruned > 0) j["table_detail"] = {o.table_detail_unpruned, o.table_detail_pruned};
        }
        if (o.chunks > 0) {
            j["chunks"] = o.chunks;
            j["chunk_u"] = {o.chunk_u_min, o.chunk_u_max};
        }
        if (s.counted) {
            j["counted_k"] = o.counted_k;
            j["effective_k"] = o.effective_k;
            j["pooled_k"] = o.pooled_k;
            j["counted_pixels"] = o.counted_pixels;
        }
        if (o.segments > 0) j["segments"] = o.segments;  // strands only
        return j;
    };
    json j = {{"elements_total", s.elements_total},
              {"elements_loaded", s.elements_loaded},
              {"triangles", s.triangles},
              {"build_seconds", s.build_seconds},
              {"prepass_seconds", s.prepass_seconds},
              {"render_seconds", s.render_seconds},
              {"rays", s.rays},
              {"rays_per_second", s.rays_per_second},
              {"embree_bytes", s.embree_bytes},
              {"embree_bytes_current", s.embree_bytes_current},
              {"peak_rss_bytes", s.peak_rss_bytes},
              {"vertex_bytes", s.vertex_bytes},
              {"mapped_bytes", s.mapped_bytes},
              {"estimated_bytes", s.estimated_bytes},
              {"estimated_prepass_bytes", s.estimated_prepass_bytes},
              {"prepass_stride", s.prepass_stride},
              {"memory_budget", s.memory_budget},
              {"compact", s.compact},
              {"packed_faces_8bit", s.packed_faces_8bit},
              {"packed_faces_16bit", s.packed_faces_16bit},
              {"prototypes", s.prototypes},
              {"instances", s.instances},
              {"elements_stored", s.elements_stored},
              {"spp", s.spp},
              {"width", s.width},
              {"height", s.height},
              {"objects_loaded", s.objects.size() - s.objects_skipped},
              {"objects_skipped", s.objects_skipped}};
    if (!s.tile.empty()) j["tile"] = {s.tile.x, s.tile.y, s.tile.width, s.tile.height};
    // The first object's plan at the top level (the one-object case's keys).
    const object_render_stats first = s.objects.empty() ? object_render_stats{} : s.objects.front();
    for (const char* key : {"u", "alpha", "k", "k1", "z", "kmax"}) j[key] = object(first)[key];
    if (s.counted) {
        j["counted_k"] = first.counted_k;
        j["effective_k"] = first.effective_k;
        j["pooled_k"] = first.pooled_k;
        j["counted_pixels"] = first.counted_pixels;
    }
    if (s.segments > 0) j["segments"] = s.segments;  // strands only
    json list = json::array();
    for (const auto& o : s.objects) list.push_back(object(o));
    j["objects"] = list;
    return j.dump(2);
}

}  // namespace sprune
