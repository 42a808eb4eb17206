// Flags shared by the subcommands that prune (and calibrate), and the one-line messages.
#include <cmath>
#include <stdexcept>

#include "commands.h"
#include "sprune/render/calibrate.h"

namespace sprune::cli {

void add_prune_flags(CLI::App& c, prune_params& p) {
    c.add_option("--h", p.h, "z at which half the elements are pruned (> 1)")->capture_default_str();
    c.add_option("--transition,-t", p.transition, "half-size of the transition region, [0, 0.5]")
        ->capture_default_str();
    c.add_option("--kmax", p.kmax, "most elements one pixel can see (samples per pixel)")
        ->capture_default_str();
    c.add_option("--k1", p.k1, "elements per pixel at z = 1 (default: estimated)");
    c.add_flag("--no-area{false}", p.area, "do not scale the kept elements' area");
    c.add_flag("--no-contrast{false}", p.contrast, "do not correct the kept elements' contrast");
    c.add_flag("--exact-area", p.exact_area, "renormalise so the kept area equals the original exactly");
}

namespace {
// A flag's value must satisfy ok(); 0 is "not given" in view_spec, so a given
// 0 is refused here, at parse time, with the same words make_plan uses.
CLI::Validator number_check(bool (*ok)(double), const std::string& name, const std::string& rule) {
    return CLI::Validator(
        [=](std::string& text) -> std::string {
            double value = 0;
            try {
                size_t used = 0;
                value = std::stod(text, &used);
                if (used != text.size()) throw std::invalid_argument(text);
            } catch (const std::exception&) {
                return name + " must be a number (got '" + text + "')";
            }
            return ok(value) ? std::string() : name + " must be " + rule + " (got " + text + ")";
        },
        rule);
}
}  // namespace

void add_view_flags(CLI::App& c, view_spec& v) {
    auto* u = c.add_option("--u", v.u, "force this fraction of elements kept, (0, 1]")
                  ->check(number_check([](double x) { return x > 0 && x <= 1; }, "u", "in (0, 1]"));
    auto* z = c.add_option("--z", v.z, "scaled distance (z = 1: an element is one pixel across)")
                  ->check(number_check([](double x) { return x > 0 && std::isfinite(x); }, "z",
                                       "a finite number > 0"));
    auto* d = c.add_option("--distance", v.distance, "camera distance in world units")
                  ->check(number_check([](double x) { return x > 0 && std::isfinite(x); }, "distance",
                                       "a finite number > 0"));
    u->excludes(z)->excludes(d);
    z->excludes(d);
    c.add_option("--fov", v.fov_deg, "vertical field of view in degrees (with --distance)")
        ->capture_default_str();
    c.add_option("--height", v.height_px, "image height in pixels (with --distance)")
        ->capture_default_str();
}

void add_calibrate_flags(CLI::App& c, calibrate_params& p) {
    c.add_option("--directions", p.directions,
                 "view and sun directions over the sphere, [4, 256]; 0: the most of 42, 26, 12 and 6 whose table "
                 "stays within 5% of the file")
        ->capture_default_str();
    c.add_option("--resolution", p.resolution, "coverage samples per view: this squared, [16, 2048]")
        ->capture_default_str();
    c.add_option("--calibrate-threads", p.threads, "threads (0: all)")->capture_default_str();
}

std::string one_line(std::string what) {
    while (!what.empty() && (what.back() == '\n' || what.back() == ' ')) what.pop_back();
    for (char& ch : what)
        if (ch == '\n' || ch == '\r') ch = ' ';
    return what;
}

nlohmann::json plan_json(const prune_plan& p) {
    return {{"u", p.region.u},   {"kept", p.kept},       {"total", p.total},
            {"alpha", p.alpha},  {"k", p.k},             {"k1", p.k1},
            {"z", p.z},          {"t", p.region.t},      {"s_max", p.region.s_max},
            {"s_min", p.region.s_min},
            {"area_factor", p.type_factor.empty() ? 1.0 : p.type_factor[0]}};
}

}  // namespace sprune::cli
