// Atomic text files.
#include "sprune/text_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "sprune/common.h"

namespace sprune {

void write_text_file(const std::string& path, const std::string& text) {
    std::string tmp = path + ".tmp" + std::to_string(::getpid());
    int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) throw error(path + ": cannot write: " + std::strerror(errno));
    const char* data = text.data();
    size_t left = text.size();
    bool ok = true;
    while (ok && left > 0) {
        ssize_t n = ::write(fd, data, left);
        if (n < 0 && errno == EINTR) continue;
        ok = n > 0;
        if (ok) data += n, left -= size_t(n);
    }
    int saved = errno;
    ok = ok && ::fsync(fd) == 0;
    if (!ok) saved = errno;
    ok = (::close(fd) == 0) && ok;
    if (ok && std::rename(tmp.c_str(), path.c_str()) != 0) ok = false, saved = errno;
    if (!ok) {
        std::remove(tmp.c_str());
        throw error(path + ": cannot write: " + std::strerror(saved ? saved : EIO));
    }
}

void create_output_folder(const std::string& dir) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec || !std::filesystem::is_directory(dir))
        throw error(dir + ": cannot create folder" + (ec ? ": " + ec.message() : std::string(": not a folder")));
}

}  // namespace sprune
