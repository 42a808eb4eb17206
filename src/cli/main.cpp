// sprune: the command line. Every failure is one line on standard error and
// a non-zero exit: 1 for bad input, 2 for bad usage (a flag CLI11 refuses),
// 70 for a bug.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <new>

#include "commands.h"
#include "sprune/common.h"
#include "sprune/text_file.h"

int main(int argc, char** argv) {
    // Ctrl-C or a kill leaves no temporary file behind.
    sprune::remove_temporaries_on_signals();
    CLI::App app{"sprune: stochastic pruning of objects made of many small elements"};
    app.require_subcommand(1);
    app.set_version_flag("--version", "sprune 0.1.0");
    sprune::cli::add_generate(app);
    sprune::cli::add_prepare(app);
    sprune::cli::add_calibrate(app);
    sprune::cli::add_info(app);
    sprune::cli::add_prune(app);
    sprune::cli::add_demo(app);
    sprune::cli::add_figure2(app);
    sprune::cli::add_render(app);
    sprune::cli::add_compare(app);
    sprune::cli::add_recede(app);
    sprune::cli::add_baseline(app);
    sprune::cli::add_video(app);
    sprune::cli::add_flicker(app);
    sprune::cli::add_plot(app);
    sprune::cli::add_movie(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::Success& e) {  // --help, --version
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        // CLI11 would add "Run with --help ..." on a second line.
        std::fprintf(stderr, "sprune: error: %s (see --help)\n",
                     sprune::cli::one_line(e.what()).c_str());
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
