// The command line is three programs, so that a command loads only the
// libraries it uses: `sprune` has the core's commands (generate, prepare,
// info, prune, demo: no Embree, no OpenImageIO), sprune-calibrate adds the
// renderer's Embree and TBB for calibrate and prepare (which calibrates
// unless told --no-calibrate, and then stays in `sprune`), and sprune-full
// has every command (the renderer, the lab, OpenImageIO). The
// two helpers are installed in libexec/sprune and sit beside `sprune` in the
// build folder. A program given a command it lacks replaces itself with the
// program that has it (exec: the same process, arguments, standard streams
// and exit status), so that `sprune render --help` is the renderer's help.
#pragma once

namespace sprune::cli {

enum class program { core = 0, calibrate = 1, full = 2 };

// Called first by main: which program this is, and its arguments.
void set_program(program self, char** argv);

// Returns at once where this program has what `needed` has. Otherwise runs
// the whole command line again in the program `needed` (found beside this
// one, or in libexec/sprune beside its bin folder) and never returns; throws
// sprune::error, one line naming `command`, where that program is missing or
// cannot be run.
void run_in(program needed, const char* command);

}  // namespace sprune::cli
