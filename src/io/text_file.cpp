// Atomic output files.
#include "sprune/text_file.h"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>
#include <string_view>

#include "sprune/common.h"

namespace sprune {

namespace {

std::string system_error(const std::string& path, const char* what) {
    return path + ": " + what + ": " + std::strerror(errno ? errno : EIO);
}

// The temporary of destination name in process pid: the destination's
// name hidden, ".tmp.<pid>.<8 hex digits>", the suffix.
std::string temporary_name(const std::string& name, long pid, unsigned random, const std::string& suffix) {
    char middle[40];
    std::snprintf(middle, sizeof middle, ".tmp.%ld.%08x", pid, random);
    std::string file = ".";  // piece by piece: GCC 12 warns (-Wrestrict, wrongly) about "." + name
    file += name;
    file += middle;
    file += suffix;
    return file;
}

std::string temporary_prefix(const std::string& name) { return "." + name + ".tmp."; }

// temporary_owner, with the destination's prefix made once.
long owner_of(std::string_view file, std::string_view prefix, std::string_view suffix) {
    if (!file.starts_with(prefix) || !file.ends_with(suffix) || file.size() < prefix.size() + suffix.size())
        return 0;
    file.remove_prefix(prefix.size());
    file.remove_suffix(suffix.size());
    long pid = 0;
    const auto [end, status] = std::from_chars(file.data(), file.data() + file.size(), pid);
    const std::string_view rest(end, static_cast<size_t>(file.data() + file.size() - end));
    // As the writer makes them: a pid that fits pid_t, 8 lower-case hex digits.
    if (status != std::errc{} || pid <= 0 || pid > INT32_MAX || rest.size() != 9 || rest[0] != '.' ||
        !std::all_of(rest.begin() + 1, rest.end(),
                     [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); }))
        return 0;
    return pid;
}

// Removes the temporaries of destination name (and suffix) in folder whose
// writer process no longer exists. Best effort: a failure to list or remove
// is not an error of the write, which has already succeeded.
void remove_stale_temporaries(const std::string& folder, const std::string& name, const std::string& suffix) {
    const std::string prefix = temporary_prefix(name);
    DIR* dir = ::opendir(folder.c_str());
    if (!dir) return;
    while (const dirent* entry = ::readdir(dir)) {
        const long pid = owner_of(entry->d_name, prefix, suffix);
        if (pid == 0 || pid == static_cast<long>(::getpid())) continue;
        if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // alive
        ::unlinkat(::dirfd(dir), entry->d_name, 0);
    }
    ::closedir(dir);
}

}  // namespace

long temporary_owner(std::string_view file, const std::string& name, const std::string& suffix) {
    return owner_of(file, temporary_prefix(name), suffix);
}

output_file::output_file(const std::string& destination, const std::string& suffix)
    : destination_(destination), suffix_(suffix) {
    const std::filesystem::path dest(destination);
    const std::filesystem::path folder = dest.parent_path();
    folder_ = folder.empty() ? "." : folder.string();
    name_ = dest.filename().string();
    std::random_device entropy;
    for (int attempt = 0; attempt < 16; ++attempt) {
        const unsigned random = static_cast<unsigned>(entropy());
        temp_ = (std::filesystem::path(folder_) /
                 temporary_name(name_, static_cast<long>(::getpid()), random, suffix_))
                    .string();
        fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
        if (fd_ >= 0 || errno != EEXIST) break;
    }
    if (fd_ < 0) throw error(system_error(destination_, "cannot create a temporary file"));
}

output_file::~output_file() {
    if (fd_ >= 0) ::close(fd_);
    if (!committed_) ::unlink(temp_.c_str());
}

void output_file::write_at(const void* data, size_t bytes, uint64_t offset) {
    const auto* p = static_cast<const uint8_t*>(data);
    while (bytes > 0) {
        const ssize_t n = ::pwrite(fd_, p, std::min<size_t>(bytes, 1 << 30), static_cast<off_t>(offset));
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            if (n == 0) errno = EIO;
            throw error(system_error(destination_, "write failed"));
        }
        p += n;
        bytes -= static_cast<size_t>(n);
        offset += static_cast<uint64_t>(n);
    }
}

bool output_file::written() const {
    struct stat st{};
    return ::lstat(temp_.c_str(), &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0;
}

void output_file::commit() {
    // A program that wrote the temporary by name may have replaced the file
    // this object created: sync our descriptor when the name still holds
    // our file, else the regular file there now (opened without following
    // a symlink or blocking on a FIFO; read access alone suffices).
    struct stat own{}, named{};
    if (::lstat(temp_.c_str(), &named) != 0) throw error(system_error(destination_, "the temporary file is gone"));
    if (fd_ >= 0 && ::fstat(fd_, &own) == 0 && own.st_dev == named.st_dev && own.st_ino == named.st_ino) {
        if (::fsync(fd_) != 0) throw error(system_error(destination_, "fsync failed"));
    } else {
        if (!S_ISREG(named.st_mode)) {
            errno = EINVAL;
            throw error(system_error(destination_, "the temporary file is not a regular file"));
        }
        const int fd = ::open(temp_.c_str(), O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
        if (fd < 0) throw error(system_error(destination_, "cannot open the temporary file"));
        const bool synced = ::fsync(fd) == 0;
        const int saved = errno;
        ::close(fd);
        errno = saved;
        if (!synced) throw error(system_error(destination_, "fsync failed"));
    }
    if (fd_ >= 0) {
        const int fd = fd_;
        fd_ = -1;
        if (::close(fd) != 0) throw error(system_error(destination_, "close failed"));
    }
    if (::rename(temp_.c_str(), destination_.c_str()) != 0)
        throw error(system_error(destination_, "cannot replace"));
    committed_ = true;
    try {
        remove_stale_temporaries(folder_, name_, suffix_);
    } catch (...) {  // out of memory: the write itself has succeeded
    }
    // Make the rename itself durable; failing to sync the folder loses
    // nothing already written, and the destination is already the new
    // file, so it is not an error.
    const int folder_fd = ::open(folder_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (folder_fd >= 0) {
        ::fsync(folder_fd);
        ::close(folder_fd);
    }
}

void write_text_file(const std::string& path, const std::string& text) {
    output_file file(path);
    file.write_at(text.data(), text.size(), 0);
    file.commit();
}

void create_output_folder(const std::string& dir) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec || !std::filesystem::is_directory(dir))
        throw error(dir + ": cannot create folder" + (ec ? ": " + ec.message() : std::string(": not a folder")));
}

}  // namespace sprune
