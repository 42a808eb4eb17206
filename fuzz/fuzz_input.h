// The fuzz targets' shared helper: sprune's readers take paths, so each input
// is written to a file in a private folder (in /dev/shm where there is one:
// no disk I/O), removed when the fuzzer exits.
#pragma once

#include <fcntl.h>
#include <stdlib.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

namespace sprune::fuzz {

inline const std::string& input_folder() {
    static const std::string folder = [] {
        std::string pattern =
            std::string(::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp") + "/sprune-fuzz-XXXXXX";
        if (!::mkdtemp(pattern.data())) {
            std::perror("sprune fuzz: mkdtemp");
            std::abort();
        }
        static std::string removed;
        removed = pattern;
        std::atexit([] {
            std::error_code ignored;
            std::filesystem::remove_all(removed, ignored);
        });
        return pattern;
    }();
    return folder;
}

// Writes size bytes to input_folder()/name, replacing the last input, and
// returns the path. Aborts (a fuzzer setup failure, not a finding) if it cannot.
inline std::string write_input(const uint8_t* data, size_t size, const std::string& name) {
    const std::string path = input_folder() + "/" + name;
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    if (fd < 0) {
        std::perror("sprune fuzz: open");
        std::abort();
    }
    for (size_t done = 0; done < size;) {
        const ssize_t n = ::write(fd, data + done, size - done);
        if (n <= 0) {
            std::perror("sprune fuzz: write");
            std::abort();
        }
        done += static_cast<size_t>(n);
    }
    ::close(fd);
    return path;
}

}  // namespace sprune::fuzz
