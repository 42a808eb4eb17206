// Atomic text files.
#include "sprune/text_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "sprune/common.h"

namespace sprune {

// A temporary beside the destination with a name no one can guess or plant
// (mkstemp: random, O_EXCL, so a symlink or another writer's file there is
// never followed or shared), fsync, rename over the destination, fsync the
// folder. On any failure the temporary is removed and the destination is as
// it was.
void write_text_file(const std::string& path, const std::string& text) {
    auto system_message = [] { return std::string(std::strerror(errno ? errno : EIO)); };
    std::string temp = path + ".tmp.XXXXXX";
    int fd = ::mkstemp(temp.data());
    if (fd < 0) throw error(path + ": cannot create a temporary file: " + system_message());
    auto give_up = [&](const std::string& what) {
        std::string message = path + ": " + what + ": " + system_message();
        if (fd >= 0) ::close(fd);
        ::unlink(temp.c_str());
        throw error(message);
    };
    if (::fchmod(fd, 0644) != 0) give_up("cannot set permissions");
    size_t done = 0;
    while (done < text.size()) {
        ssize_t wrote = ::write(fd, text.data() + done, text.size() - done);
        if (wrote < 0 && errno == EINTR) continue;
        if (wrote <= 0) give_up("cannot write");
        done += static_cast<size_t>(wrote);
    }
    if (::fsync(fd) != 0) give_up("cannot sync");
    int closed = ::close(fd);
    fd = -1;
    if (closed != 0) give_up("cannot close");
    if (::rename(temp.c_str(), path.c_str()) != 0) give_up("cannot rename into place");
    // Make the rename itself durable; failing to sync the folder loses nothing
    // already written, so it is not an error.
    std::string folder = std::filesystem::path(path).parent_path().string();
    int folder_fd = ::open(folder.empty() ? "." : folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (folder_fd >= 0) {
        ::fsync(folder_fd);
        ::close(folder_fd);
    }
}

void create_output_folder(const std::string& dir) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec || !std::filesystem::is_directory(dir))
        throw error(dir + ": cannot create folder" + (ec ? ": " + ec.message() : std::string(": not a folder")));
}

}  // namespace sprune
