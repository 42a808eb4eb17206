// Flags shared by the subcommands that prune (and calibrate), and the one-line messages.
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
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
            // from_chars, not stod: stod refuses a subnormal (1e-310) as out
            // of range.
            const char* first = text.data() + (text.starts_with('+') ? 1 : 0);
            const char* last = text.data() + text.size();
            double value = 0;
            const auto [end, status] = std::from_chars(first, last, value);
            if (end != last || first == last || (status != std::errc{} && status != std::errc::result_out_of_range))
                return name + " must be a number (got '" + text + "')";
            // Out of range: strtod tells overflow (infinite) from underflow (0).
            if (status == std::errc::result_out_of_range) value = std::strtod(text.c_str(), nullptr);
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
                 "stays within 5% of the file without it (6 where none does)")
        ->capture_default_str();
    c.add_option("--resolution", p.resolution, "coverage samples per view: this squared, [16, 2048]")
        ->capture_default_str();
    c.add_option("--calibrate-threads", p.threads, "threads (0: all)")->capture_default_str();
}

void refuse_negative_counts(CLI::App& app) {
    // CLI11 converts with strtoull, which takes "-5" as 2^64 - 5.
    const CLI::Validator not_negative(
        [](std::string& text) -> std::string {
            const size_t first = text.find_first_not_of(" \t");
            return first != std::string::npos && text[first] == '-' ? "must not be negative (got " + text + ")"
                                                                    : std::string();
        },
        "");
    for (CLI::Option* option : app.get_options())
        if (option->get_type_name().rfind("UINT", 0) == 0) option->check(not_negative);
    for (CLI::App* command : app.get_subcommands([](CLI::App*) { return true; })) refuse_negative_counts(*command);
}

std::string unknown_command(const CLI::App& app) {
    const CLI::App* at = &app;
    std::string path = "sprune";
    while (!at->get_subcommands().empty()) {
        at = at->get_subcommands().front();
        path += " " + at->get_name();
    }
    if (at->get_require_subcommand_min() == 0) return "";
    for (const std::string& word : at->remaining()) {
        if (word.starts_with('-')) continue;
        std::string names;
        for (const CLI::App* command : at->get_subcommands([](const CLI::App*) { return true; }))
            names += (names.empty() ? "" : ", ") + command->get_name();
        return "unknown command '" + word + "' (" + path + " has " + names + ")";
    }
    return "";
}

void warn_if_pruned_whole(const std::string& file, const transition_region& region, uint64_t n) {
    if (prunes_every_element(region, n))
        std::fprintf(stderr, "sprune: warning: %s: u = %s prunes every element (%llu in the file): nothing is drawn\n",
                     file.c_str(), short_number(region.u).c_str(), static_cast<unsigned long long>(n));
}

std::string one_line(std::string what) {
    while (!what.empty() && (what.back() == '\n' || what.back() == ' ')) what.pop_back();
    for (char& ch : what)
        if (ch == '\n' || ch == '\r') ch = ' ';
    return what;
}

nlohmann::json plan_json(const prune_plan& p) {
    nlohmann::json shading = nlohmann::json::array();
    for (vec3f r : p.type_shading) shading.push_back({r.x, r.y, r.z});
    return {{"u", p.region.u},   {"kept", p.kept},       {"total", p.total},
            {"alpha", p.alpha},  {"k", p.k},             {"k1", p.k1},
            {"z", p.z},          {"t", p.region.t},      {"s_max", p.region.s_max},
            {"s_min", p.region.s_min},
            {"area_factor", p.type_factor.empty() ? 1.0 : p.type_factor[0]},
            {"shading", shading}};
}

vec3f triple(const std::vector<float>& v, vec3f fallback) {
    return v.size() == 3 ? vec3f{v[0], v[1], v[2]} : fallback;
}

}  // namespace sprune::cli
