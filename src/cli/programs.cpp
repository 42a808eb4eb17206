// Which program runs a command (programs.h): the hand-over by exec.
#include "programs.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>

#include "sprune/common.h"

#ifndef SPRUNE_LIBEXEC_FROM_BIN
#define SPRUNE_LIBEXEC_FROM_BIN "../libexec/sprune"
#endif

namespace sprune::cli {

namespace {

program self_program = program::core;
char** arguments = nullptr;

const char* file_name(program p) {
    switch (p) {
        case program::core:
            return "sprune";
        case program::calibrate:
            return "sprune-calibrate";
        case program::full:
            return "sprune-full";
    }
    return "sprune";
}

}  // namespace

void set_program(program self, char** argv) {
    self_program = self;
    arguments = argv;
}

void run_in(program needed, const char* command) {
    if (static_cast<int>(needed) <= static_cast<int>(self_program)) return;
    namespace fs = std::filesystem;
    const std::string name = file_name(needed);
    std::error_code ec;
    const fs::path self = fs::read_symlink("/proc/self/exe", ec);
    if (ec)
        throw error(std::string("sprune ") + command + ": cannot find " + name +
                    ": /proc/self/exe: " + ec.message());
    const fs::path beside = self.parent_path() / name;
    const fs::path installed =
        (self.parent_path() / SPRUNE_LIBEXEC_FROM_BIN / name).lexically_normal();
    for (const fs::path& candidate : {beside, installed}) {
        if (::access(candidate.c_str(), X_OK) != 0) continue;
        ::execv(candidate.c_str(), arguments);
        throw error(std::string("sprune ") + command + ": cannot run " + candidate.string() + ": " +
                    std::strerror(errno));
    }
    throw error(std::string("sprune ") + command + " needs " + name + ", which is neither beside " +
                self.string() + " nor at " + installed.string() +
                " (an incomplete build or installation)");
}

}  // namespace sprune::cli
