// Running the sprune program from tests: exit code, standard output and error.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace sprune::testing {

struct run_result {
    int code = -1;
    std::string out, err;
};

inline std::string slurp(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
}

// Text cut at every sep; an empty last part is dropped ("a,b," gives two parts).
inline std::vector<std::string> split(const std::string& text, char sep) {
    std::vector<std::string> parts;
    std::stringstream in(text);
    std::string part;
    while (std::getline(in, part, sep)) parts.push_back(part);
    return parts;
}

// A folder of its own for each test, removed when the test ends.
struct temp_dir {
    std::filesystem::path path;
    explicit temp_dir(const std::string& name) {
        path = std::filesystem::temp_directory_path() /
               ("sprune-test-" + std::to_string(getpid()) + "-" + name);
        std::filesystem::remove_all(path);
        std::filesystem::create_directories(path);
    }
    ~temp_dir() { std::filesystem::remove_all(path); }
    std::string operator/(const std::string& file) const { return (path / file).string(); }
};

// Runs `PREFIX PROGRAM ARGS` (arguments already shell-quoted where needed).
inline run_result run_program(const std::string& prefix, const std::string& program, const std::string& args,
                              const temp_dir& dir) {
    std::string out = dir / ".stdout", err = dir / ".stderr";
    std::string cmd = prefix + program + " " + args + " >" + out + " 2>" + err + " </dev/null";
    int status = std::system(cmd.c_str());
    run_result r;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    r.out = slurp(out);
    r.err = slurp(err);
    return r;
}

// Runs `PREFIX sprune ARGS` (arguments already shell-quoted where needed).
inline run_result run_sprune_command(const std::string& prefix, const std::string& args, const temp_dir& dir) {
    return run_program(prefix, SPRUNE_CLI_PATH, args, dir);
}

// Runs `sprune ARGS` (arguments already shell-quoted where needed).
inline run_result run_sprune(const std::string& args, const temp_dir& dir) { return run_sprune_command("", args, dir); }

// The error contract of bad input: exit 1, one line on standard error that
// starts "sprune: error: " and holds needle.
inline void expect_one_line_error(const run_result& r, const std::string& needle) {
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_EQ(r.err.rfind("sprune: error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

// True when an executable called name is in PATH.
inline bool have_program(const std::string& name) {
    return std::system(("command -v " + name + " >/dev/null 2>&1").c_str()) == 0;
}

// Runs `sprune ARGS` with PATH set to path alone: how a test hides an
// external tool (gnuplot, ffmpeg) or puts a stand-in for one first.
inline run_result run_sprune_with_path(const std::string& args, const temp_dir& dir, const std::string& path) {
    const char* old = std::getenv("PATH");
    std::string saved = old ? old : "";
    ::setenv("PATH", path.c_str(), 1);
    run_result r = run_sprune(args, dir);
    ::setenv("PATH", saved.c_str(), 1);
    return r;
}

}  // namespace sprune::testing
