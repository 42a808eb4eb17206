// The subcommands of `sprune`: each file adds one to the app. Flags bind
// straight to the library's parameter structs, so a flag and its field share
// one name and one default.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <string>

#include "sprune/file.h"
#include "sprune/render/calibrate.h"
#include "sprune/render/image.h"
#include "sprune/text_file.h"
#include "sprune/prune.h"

namespace sprune::cli {

// Each add_NAME fills in the subcommand NAME, already added to the app with
// its description (main.cpp's table of commands).
void add_generate(CLI::App& command);
void add_generate_field(CLI::App& generate);  // `generate field`, under generate
void add_generate_fur(CLI::App& generate);    // `generate fur`, under generate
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
void add_assemble(CLI::App& command);
void add_farm(CLI::App& command);

// Measures the calibration table of the .sprune file at `measured`, which
// holds set (written with wp's order, seed and chunking), writes set with it
// into output and commits it to output_path (output may be the temporary
// `measured` is: it is rewritten whole); messages name the file `name`.
// Prints calibrate's line unless quiet. In calibrate.cpp: prepare, which
// calibrates by default, calls it after run_in(program::calibrate).
struct calibrated_file {
    double seconds = 0;              // measuring the table
    size_t levels = 0, directions = 0;
    uint64_t calibration_bytes = 0;  // its section
    uint64_t file_bytes = 0;         // the whole file written
};
calibrated_file calibrate_into(const std::string& measured, const std::string& name, const element_set& set,
                               write_params wp, output_file& output, const std::string& output_path,
                               const calibrate_params& params, bool quiet);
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

// The plan as JSON: u, kept, total, alpha, k, k1, z, t, s_max, s_min,
// area_factor, shading (per type, the baked shading ratio [r, g, b]; [] where none).
nlohmann::json plan_json(const prune_plan& plan);

// A flag's three numbers (x,y,z or r,g,b) as a vector, or fallback where it was not given (flags.cpp).
vec3f triple(const std::vector<float>& values, vec3f fallback);

}  // namespace sprune::cli
