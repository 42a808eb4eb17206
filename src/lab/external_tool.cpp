// External programs: PATH lookup, spawning with a log, gnuplot runs.
#include "external_tool.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "sprune/common.h"
#include "sprune/render/image.h"
#include "sprune/text_file.h"

extern char** environ;

namespace sprune::lab_detail {

namespace fs = std::filesystem;

std::string find_in_path(const std::string& name) {
    const char* path = std::getenv("PATH");
    std::stringstream dirs(path ? path : "");
    std::string dir;
    while (std::getline(dirs, dir, ':')) {
        if (dir.empty()) continue;
        std::string candidate = dir + "/" + name;
        std::error_code ec;
        if (::access(candidate.c_str(), X_OK) == 0 && fs::is_regular_file(candidate, ec)) return candidate;
    }
    return {};
}

std::string gnuplot_quote(const std::string& s) {
    std::string out = "'";
    for (char c : s) out += c == '\'' ? std::string("''") : std::string(1, c);
    return out + "'";
}

std::string gnuplot_png_terminal(int width, int height) {
    std::string size = std::to_string(width) + "," + std::to_string(height);
    return "if (strstrt(GPVAL_TERMINALS, 'pngcairo') > 0) {\n"
           "    set terminal pngcairo size " + size + " font 'DejaVu Sans,11'\n"
           "} else {\n"
           "    set terminal png size " + size + "\n"
           "}\n"
           "set output png\n";
}

int run_program(const std::vector<std::string>& args, const std::string& log) {
    if (args.empty()) throw error("run_program: no program given");
    std::vector<std::string> copy = args;
    std::vector<char*> argv;
    for (std::string& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);

    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    // The child is covered before an interrupt can be handled (one that came
    // while it started would otherwise leave it running), and starts with the
    // mask from before, so that the handler's signal reaches it.
    posix_spawnattr_t attributes;
    posix_spawnattr_init(&attributes);
    pid_t pid = 0;
    int rc = 0;
    interrupt_child stop_with_us;
    {
        interrupts_held held;
        posix_spawnattr_setsigmask(&attributes, &held.previous_mask());
        posix_spawnattr_setflags(&attributes, POSIX_SPAWN_SETSIGMASK);
        rc = posix_spawn(&pid, args[0].c_str(), &actions, &attributes, argv.data(), environ);
        if (rc == 0) stop_with_us.cover(pid);
    }
    posix_spawnattr_destroy(&attributes);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) throw error(args[0] + ": cannot run: " + std::strerror(rc));
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0)
        if (errno != EINTR) throw error(args[0] + ": cannot wait: " + std::strerror(errno));
    if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 1;
}

std::string first_line(const std::string& path) {
    std::ifstream in(path);
    std::string line;
    std::getline(in, line);
    return line;
}

void run_gnuplot(const std::string& script, const std::string& png, const std::string& vars,
                 const std::string& missing_note) {
    std::string gnuplot = find_in_path("gnuplot");
    if (gnuplot.empty())
        throw error("gnuplot not found in PATH: it draws " + png + " (Debian: apt-get install gnuplot)" +
                    missing_note);
    fs::path out = png;
    fs::path log = out.parent_path() / (name_within_limit(out.stem().string(), 12) + ".gnuplot.log");
    output_file file(png, out.extension().string());
    const std::string& tmp = file.temp_path();
    std::string all_vars = (vars.empty() ? "" : vars + "; ") + "png = " + gnuplot_quote(tmp);
    int status = run_program({gnuplot, "-e", all_vars, script}, log.string());
    std::error_code ec;
    if (status != 0 || !file.written()) {
        std::string first = first_line(log.string());
        if (first.empty() && status == 0) first = "it wrote no picture";
        throw error("gnuplot failed on " + script + (first.empty() ? "" : ": " + first) + " (see " + log.string() +
                    ")");
    }
    // gnuplot's PNG terminals ignore write errors (a full disk): a picture
    // cut short must not replace the old one.
    std::ifstream written(tmp, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(written)), std::istreambuf_iterator<char>());
    if (!written.good() && !written.eof()) throw error(png + ": cannot read back gnuplot's picture");
    if (!is_complete_png(bytes))
        throw error(png + ": gnuplot wrote an incomplete picture (is the disk full?); the old file is kept");
    fs::remove(log, ec);
    file.commit();
}

}  // namespace sprune::lab_detail
