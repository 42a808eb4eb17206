// sprune: the command line. Every failure is one line on standard error and
// a non-zero exit: 1 for bad input, 2 for bad usage (a flag CLI11 refuses),
// 70 for a bug. This file is built into each of the three programs
// (programs.h), SPRUNE_CLI_PROGRAM saying which: 0 sprune, 1 sprune-calibrate,
// 2 sprune-full.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <new>
#include <stdexcept>
#include <string>

#include "commands.h"
#include "programs.h"
#include "sprune/common.h"
#include "sprune/text_file.h"

#if SPRUNE_CLI_PROGRAM >= 1
#define SPRUNE_IF_CALIBRATE(add) add
#else
#define SPRUNE_IF_CALIBRATE(add) nullptr
#endif
#if SPRUNE_CLI_PROGRAM >= 2
#define SPRUNE_IF_FULL(add) add
#else
#define SPRUNE_IF_FULL(add) nullptr
#endif

namespace sprune::cli {

namespace {

// Every command, in the order --help lists them, with the program that has
// it; add is null in the programs without it.
struct command_entry {
    const char* name;
    const char* description;
    program needs;
    void (*add)(CLI::App& command);
};

constexpr command_entry commands[] = {
    {"generate", "make a built-in model", program::core, add_generate},
    {"prepare",
     "find the elements of a mesh, store them in reverse pruning order and measure their calibration "
     "table (unless --no-calibrate)",
     program::core, add_prepare},
    {"calibrate",
     "measure a .sprune file's corrections once (coverage, shading, elements per pixel) and store "
     "them in it, so that renders need no unpruned pre-pass",
     program::calibrate, SPRUNE_IF_CALIBRATE(add_calibrate)},
    {"info", "describe a .sprune file (--verify: check every chunk)", program::core, add_info},
    {"prune", "keep the elements that survive at a distance, corrected", program::core, add_prune},
    {"demo", "generate, prepare and prune the built-in plant", program::core, add_demo},
    {"figure2", "the plant far away: unpruned, pruned, area- and contrast-corrected", program::full,
     SPRUNE_IF_FULL(add_figure2)},
    {"render", "ray trace a pruned .sprune file or a JSON scene", program::full,
     SPRUNE_IF_FULL(add_render)},
    {"assemble", "merge the tiles of sprune render --tile into frames", program::full,
     SPRUNE_IF_FULL(add_assemble)},
    {"farm", "render frames (or their tiles) as a Slurm job array, then assemble them", program::full,
     SPRUNE_IF_FULL(add_farm)},
    {"compare", "image metrics of a test render against a reference", program::full,
     SPRUNE_IF_FULL(add_compare)},
    {"recede", "Figure 7: time and memory, pruned / unpruned, as the plant recedes", program::full,
     SPRUNE_IF_FULL(add_recede)},
    {"baseline",
     "a JSON scene unpruned flattened, unpruned instanced and pruned: memory, time and noise",
     program::full, SPRUNE_IF_FULL(add_baseline)},
    {"video", "assemble a folder of frames into a movie with ffmpeg (if installed)", program::full,
     SPRUNE_IF_FULL(add_video)},
    {"flicker",
     "the frame-to-frame change a pruned sequence adds: frames of TESTDIR against REFDIR's, "
     "matched by sorted file name",
     program::full, SPRUNE_IF_FULL(add_flicker)},
    {"plot", "draw plots with gnuplot", program::full, SPRUNE_IF_FULL(add_plot)},
    {"movie", "movies that measure popping", program::full, SPRUNE_IF_FULL(add_movie)},
};

}  // namespace

#if SPRUNE_CLI_PROGRAM < 1
// prepare, unless told --no-calibrate, hands itself to sprune-calibrate
// (run_in) before it starts, so that this program's prepare never gets here.
calibrated_file calibrate_into(const std::string&, const std::string&, const element_set&, write_params,
                               output_file&, const std::string&, const calibrate_params&, bool) {
    throw std::logic_error("calibrate_into called in a program without the renderer");
}
#endif

}  // namespace sprune::cli

int main(int argc, char** argv) {
    // Ctrl-C or a kill leaves no temporary file behind.
    sprune::remove_temporaries_on_signals();
    sprune::cli::set_program(static_cast<sprune::cli::program>(SPRUNE_CLI_PROGRAM), argv);
    CLI::App app{"sprune: stochastic pruning of objects made of many small elements"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "sprune 0.1.0");
    for (const sprune::cli::command_entry& entry : sprune::cli::commands) {
        CLI::App* command = app.add_subcommand(entry.name, entry.description);
        if (entry.add) {
            entry.add(*command);
        } else {
            // Another program has it: all that follows its name, --help
            // included, is for that program to read.
            command->set_help_flag();
            command->prefix_command();
            command->callback([&entry] { sprune::cli::run_in(entry.needs, entry.name); });
        }
    }
    sprune::cli::refuse_negative_counts(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::Success& e) {  // --help, --version
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        // CLI11 would add "Run with --help ..." on a second line; for a
        // misspelt command it says only "A subcommand is required".
        std::string message = sprune::cli::unknown_command(app);
        if (message.empty()) message = sprune::cli::one_line(e.what());
        std::fprintf(stderr, "sprune: error: %s (see --help)\n", message.c_str());
        return 2;
    } catch (const sprune::error& e) {
        std::fprintf(stderr, "sprune: error: %s\n", e.what());
        return 1;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "sprune: error: out of memory\n");
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "sprune: internal error: %s\n", e.what());
        return 70;
    }
    // What was printed is an output too: standard output redirected to a
    // full disk (or /dev/full) must not end in a success.
    errno = 0;
    if (std::fflush(stdout) != 0 || std::ferror(stdout)) {
        std::fprintf(stderr, "sprune: error: standard output: write failed: %s\n",
                     std::strerror(errno ? errno : EIO));
        return 1;
    }
    return 0;
}
