// The subcommands of `sprune`: each file adds one to the app. Flags bind
// straight to the library's parameter structs, so a flag and its field share
// one name and one default.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <string>

#include "sprune/render/calibrate.h"
#include "sprune/render/image.h"
#include "sprune/prune.h"

namespace sprune::cli {

// Each add_NAME fills in the subcommand NAME, already added to the app with
// its description (main.cpp's table of commands).
void add_generate(CLI::App& command);
void add_generate_field(CLI::App& generate);  // `generate field`, under generate
void add_prepare(CLI::App& command);
void add_info(CLI::App& command);
void add_prune(CLI::App& command);
void add_demo(CLI::App& command);
void add_figure2(CLI::App& command);
void add_render(CLI::App& command);
void add_compare(CLI::App& command);
void add_recede(CLI::App& command);
void add_baseline(CLI::App& command);
void add_video(CLI::App& command);
void add_flicker(CLI::App& command);
void add_plot(CLI::App& command);
void add_movie(CLI::App& command);  // `movie recede`
void add_calibrate(CLI::App& command);

// Measures input's calibration table and writes input with it to output
// (calibrate.cpp; prepare --calibrate uses it too, after
// run_in(program::calibrate)).
void calibrate_into(const std::string& input, const std::string& output, const calibrate_params& params, bool quiet);
void add_calibrate_flags(CLI::App& command, calibrate_params& params);

// read_image with its error on one line (OpenImageIO's may span several),
// and "PATH: no such file" when it is missing (compare.cpp).
image read_image_one_line(const std::string& path);
// Gives every unsigned option of app and its subcommands a check that
// refuses a negative value, which CLI11 would wrap (flags.cpp).
void refuse_negative_counts(CLI::App& app);
// After a failed parse: "unknown command 'WORD' (sprune has generate, ...)"
// where the deepest command parsed needs a subcommand and WORD, given in its
// place, names none; else "" (flags.cpp).
std::string unknown_command(const CLI::App& app);
// A message with its line breaks turned into spaces, trailing ones dropped (flags.cpp).
std::string one_line(std::string message);

// The pruning flags of `prune` (and later `render`): h, transition, kmax, k1,
// no-area, no-contrast, exact-area; and the view: u, z, distance, fov, height.
void add_prune_flags(CLI::App& command, prune_params& params);
void add_view_flags(CLI::App& command, view_spec& view);

// "sprune: warning: FILE: u = U prunes every element (N in the file):
// nothing is drawn" on standard error where region leaves none of n drawn
// (flags.cpp).
void warn_if_pruned_whole(const std::string& file, const transition_region& region, uint64_t n);

// The plan as JSON: u, kept, total, alpha, k, k1, z, t, s_max, s_min.
nlohmann::json plan_json(const prune_plan& plan);

}  // namespace sprune::cli
