// Internal to the renderer: what render.cpp and memory.cpp share.
#pragma once

#include <array>
#include <cmath>
#include <map>
#include <string>

#include "sprune/file.h"
#include "sprune/render.h"

namespace sprune::render_detail {

// Affine object-to-world map, row-major 3x4.
struct affine {
    std::array<float, 12> m;
    vec3f apply(vec3f p) const {
        return {m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3], m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
                m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]};
    }
    bool identity() const {
        static constexpr std::array<float, 12> id{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
        return m == id;
    }
    // The length scale: cube root of the linear part's |determinant|.
    double scale() const {
        double det = double(m[0]) * (double(m[5]) * m[10] - double(m[6]) * m[9]) -
                     double(m[1]) * (double(m[4]) * m[10] - double(m[6]) * m[8]) +
                     double(m[2]) * (double(m[4]) * m[9] - double(m[5]) * m[8]);
        return std::cbrt(std::fabs(det));
    }
};

enum class pass_kind { image, prepass };

inline bool needs_calibration(const render_object& o) {
    return o.prune && (o.contrast == contrast_mode::shaded || (o.visible_area && o.params.area));
}

// An object's plan for a pass, from its file's header alone.
struct object_plan {
    prune_plan plan;   // what is loaded
    prune_plan asked;  // what the view asks for (z, k, k1), reported even when pruning is off
    prune_params params;
    double distance = 0;
    bool unpruned = false;
};

// An object's plan for a pass, from its file's header alone (render.cpp).
object_plan plan_object(const render_object& spec, const render_scene& scene, const file_info& info,
                        pass_kind pass);

// Headers read once per estimate (memory.cpp).
struct header_cache {
    std::map<std::string, file_info> infos;
    const file_info& get(const std::string& path) {
        auto it = infos.find(path);
        if (it == infos.end()) it = infos.emplace(path, sprune_reader(path).info()).first;
        return it->second;
    }
};

// The memory a pass needs, from the headers and plans (memory.cpp).
memory_estimate estimate_pass(const render_scene& scene, pass_kind pass, header_cache& headers);
// Throws error when e is over budget, saying which pass (memory.cpp).
void check_budget(const memory_estimate& e, uint64_t budget, bool prepass);

}  // namespace sprune::render_detail
