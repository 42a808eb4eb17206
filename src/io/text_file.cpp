// Atomic output files.
#include "sprune/text_file.h"

#include <dirent.h>
#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <iterator>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <optional>
#include <random>
#include <string_view>

#include "sprune/common.h"

namespace sprune {

namespace {

std::string system_error(const std::string& path, const char* what) {
    return path + ": " + what + ": " + std::strerror(errno ? errno : EIO);
}

// The most a temporary adds to the name it stands for: "." before it,
// ".tmp.", a pid of up to 10 digits, "." and 8 hex digits after it.
constexpr size_t temporary_overhead = 1 + 5 + 10 + 9;

std::string temporary_stem(const std::string& name, const std::string& suffix) {
    return name_within_limit(name, temporary_overhead + suffix.size());
}

// The temporary of destination name in process pid: the destination's
// name (its stem) hidden, ".tmp.<pid>.<8 hex digits>", the suffix.
std::string temporary_name(const std::string& name, long pid, unsigned random, const std::string& suffix) {
    char middle[40];
    std::snprintf(middle, sizeof middle, ".tmp.%ld.%08x", pid, random);
    std::string file = ".";  // piece by piece: GCC 12 warns (-Wrestrict, wrongly) about "." + name
    file += temporary_stem(name, suffix);
    file += middle;
    file += suffix;
    return file;
}

std::string temporary_prefix(const std::string& name, const std::string& suffix) {
    std::string prefix = ".";  // piece by piece, as above (-Wrestrict)
    prefix += temporary_stem(name, suffix);
    prefix += ".tmp.";
    return prefix;
}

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
    const std::string prefix = temporary_prefix(name, suffix);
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

// The paths interrupt_cleanup covers, in fixed slots a signal handler can
// read: a slot is claimed (1) while its path is copied in, live (2) once
// complete.
struct cleanup_slot {
    std::atomic<int> state{0};
    bool folder = false;
    char path[PATH_MAX] = {};
};
cleanup_slot cleanup_slots[64];

// Removes the files of folder (one level) and the folder: system calls alone,
// as a signal handler may make.
void remove_folder_in_handler(const char* folder) {
    const int fd = ::open(folder, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd >= 0) {
        alignas(8) char buffer[4096];
        for (;;) {
            const long n = ::syscall(SYS_getdents64, fd, buffer, sizeof buffer);
            if (n <= 0) break;
            for (long at = 0; at < n;) {
                struct entry {
                    uint64_t inode;
                    int64_t offset;
                    unsigned short length;
                    unsigned char type;
                    char name[1];
                };
                const auto* e = reinterpret_cast<const entry*>(buffer + at);
                const bool dots = e->name[0] == '.' && (e->name[1] == 0 || (e->name[1] == '.' && e->name[2] == 0));
                if (!dots) ::unlinkat(fd, e->name, 0);
                at += e->length;
            }
        }
        ::close(fd);
    }
    ::rmdir(folder);
}

// The children interrupt_child covers: a pid, or 0 for a free slot.
std::atomic<long> child_slots[64];

// interrupts_held alive in the process, and a signal that arrived on a
// thread not holding while one was: the last holder raises it.
std::atomic<int> holders{0};
std::atomic<int> deferred_signal{0};
// Set by the handler that cleans up: a holder starting after it waits for
// the end instead of making what the cleanup would miss.
std::atomic<int> dying{0};
static_assert(std::atomic<int>::is_always_lock_free && std::atomic<long>::is_always_lock_free);

// A signalled child is given this long to end before the temporaries go, so
// that one that makes its output anew as it dies cannot leave it behind.
constexpr int child_wait_ms = 2000;

void wait_for_signalled_children() {
    for (int waited = 0; waited < child_wait_ms; waited += 10) {
        bool running = false;
        for (std::atomic<long>& child : child_slots) {
            const long pid = child.load();
            if (pid <= 0) continue;
            // Looked at, not reaped (WNOWAIT): the thread that started it waits for it.
            siginfo_t info{};
            if (::waitid(P_PID, static_cast<id_t>(pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == 0)
                running = true;
        }
        if (!running) return;
        const timespec tick{0, 10 * 1000 * 1000};
        ::nanosleep(&tick, nullptr);
    }
}

extern "C" void remove_temporaries_and_die(int signal_number) {
    const int saved = errno;
    deferred_signal.store(signal_number);
    // A holder on another thread is between making and covering: it
    // raises the signal again when it ends. If it ended meanwhile and took
    // the signal, it raises it.
    if (holders.load() > 0 || deferred_signal.exchange(0) == 0) {
        errno = saved;
        return;
    }
    dying.store(1);
    bool signalled = false;
    for (std::atomic<long>& child : child_slots)
        if (const long pid = child.load(); pid > 0) signalled = ::kill(static_cast<pid_t>(pid), signal_number) == 0 || signalled;
    if (signalled) wait_for_signalled_children();
    for (cleanup_slot& slot : cleanup_slots) {
        if (slot.state.load() != 2) continue;
        if (slot.folder)
            remove_folder_in_handler(slot.path);
        else
            ::unlink(slot.path);
    }
    // The signal, pending until this returns (the handler masks all three),
    // ends the process as it would have.
    struct sigaction fallback{};
    fallback.sa_handler = SIG_DFL;
    sigemptyset(&fallback.sa_mask);
    ::sigaction(signal_number, &fallback, nullptr);
    errno = saved;
    ::raise(signal_number);
}

sigset_t interrupt_signals() {
    sigset_t interrupts;
    sigemptyset(&interrupts);
    for (int signal_number : {SIGINT, SIGTERM, SIGHUP}) sigaddset(&interrupts, signal_number);
    return interrupts;
}

}  // namespace

void interrupt_cleanup::cover(const std::string& path, bool folder) {
    release();
    if (path.size() >= PATH_MAX) return;  // not covered; too long a name to be made anyway
    for (int i = 0; i < int(std::size(cleanup_slots)); ++i) {
        int expected = 0;
        if (!cleanup_slots[i].state.compare_exchange_strong(expected, 1)) continue;
        std::memcpy(cleanup_slots[i].path, path.c_str(), path.size() + 1);
        cleanup_slots[i].folder = folder;
        cleanup_slots[i].state.store(2);
        slot_ = i;
        return;
    }
}

void interrupt_cleanup::release() {
    if (slot_ >= 0) cleanup_slots[slot_].state.store(0);
    slot_ = -1;
}

void interrupt_child::cover(long pid) {
    release();
    for (int i = 0; i < int(std::size(child_slots)) && pid > 0; ++i) {
        long expected = 0;
        if (child_slots[i].compare_exchange_strong(expected, pid)) {
            slot_ = i;
            return;
        }
    }
}

void interrupt_child::release() {
    if (slot_ >= 0) child_slots[slot_].store(0);
    slot_ = -1;
}

interrupts_held::interrupts_held() {
    // Counted before blocking: a handler in between, on this thread, defers.
    holders.fetch_add(1);
    const sigset_t interrupts = interrupt_signals();
    pthread_sigmask(SIG_BLOCK, &interrupts, &before_);
    if (dying.load())
        for (;;) ::pause();  // the handler is cleaning up and ends the process
}

interrupts_held::~interrupts_held() {
    if (!held_) return;
    const int deferred = holders.fetch_sub(1) == 1 ? deferred_signal.exchange(0) : 0;
    pthread_sigmask(SIG_SETMASK, &before_, nullptr);
    if (deferred != 0) ::raise(deferred);
}

void interrupts_held::in_child() {
    // The parent's children and temporaries are the parent's to clean up.
    for (std::atomic<long>& child : child_slots) child.store(0);
    for (cleanup_slot& slot : cleanup_slots) slot.state.store(0);
    holders.store(0);
    deferred_signal.store(0);
    dying.store(0);
    held_ = false;
    pthread_sigmask(SIG_SETMASK, &before_, nullptr);
}

void remove_temporaries_on_signals() {
    struct sigaction action{};
    action.sa_handler = remove_temporaries_and_die;
    action.sa_mask = interrupt_signals();
    // A deferred signal returns from the handler: the call it interrupted
    // goes on rather than failing with EINTR.
    action.sa_flags = SA_RESTART;
    for (int signal_number : {SIGINT, SIGTERM, SIGHUP}) ::sigaction(signal_number, &action, nullptr);
}

std::string name_within_limit(const std::string& name, size_t added) {
    constexpr size_t name_max = 255, hash_digits = 17;  // NAME_MAX; "~" and 16 hex digits
    const size_t room = name_max - std::min(name_max, added);
    if (name.size() <= room) return name;
    uint64_t hash = 14695981039346656037ull;  // FNV-1a
    for (unsigned char c : name) hash = (hash ^ c) * 1099511628211ull;
    size_t keep = room > hash_digits ? room - hash_digits : 0;
    while (keep > 0 && (static_cast<unsigned char>(name[keep]) & 0xc0) == 0x80) --keep;
    char digits[hash_digits + 1];
    std::snprintf(digits, sizeof digits, "~%016llx", static_cast<unsigned long long>(hash));
    return name.substr(0, keep) + digits;
}

long temporary_owner(std::string_view file, const std::string& name, const std::string& suffix) {
    return owner_of(file, temporary_prefix(name, suffix), suffix);
}

output_file::output_file(const std::string& destination, const std::string& suffix)
    : destination_(destination), suffix_(suffix) {
    const std::filesystem::path dest(destination);
    const std::filesystem::path folder = dest.parent_path();
    folder_ = folder.empty() ? "." : folder.string();
    name_ = dest.filename().string();
    std::random_device entropy;
    // No interrupt between creating the temporary and covering it: the
    // handler would leave it behind.
    std::optional<interrupts_held> held(std::in_place);
    for (int attempt = 0; attempt < 16; ++attempt) {
        const unsigned random = static_cast<unsigned>(entropy());
        temp_ = (std::filesystem::path(folder_) /
                 temporary_name(name_, static_cast<long>(::getpid()), random, suffix_))
                    .string();
        fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
        if (fd_ >= 0 || errno != EEXIST) break;
    }
    const int saved = errno;
    if (fd_ >= 0) cleanup_.cover(temp_, false);
    held.reset();
    errno = saved;
    if (fd_ < 0) throw error(system_error(destination_, "cannot create a temporary file"));
}

output_file::~output_file() {
    if (fd_ >= 0) ::close(fd_);
    if (!committed_) ::unlink(temp_.c_str());
    cleanup_.release();  // after the unlink: an interrupt before it removes the file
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
    cleanup_.release();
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

namespace {

const char* file_kind(mode_t mode) {
    if (S_ISFIFO(mode)) return "a FIFO";
    if (S_ISSOCK(mode)) return "a socket";
    if (S_ISCHR(mode)) return "a character device";
    if (S_ISBLK(mode)) return "a block device";
    if (S_ISDIR(mode)) return "a folder";
    return "not a file";
}

}  // namespace

int open_regular_file(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
    if (fd < 0) {
        const int saved = errno;
        struct stat st{};
        // A socket cannot be opened at all (ENXIO): say what it is.
        if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
            throw error(path + ": not a regular file (" + file_kind(st.st_mode) + ")");
        errno = saved;
        throw error(system_error(path, "cannot open"));
    }
    struct stat st{};
    if (::fstat(fd, &st) != 0) {
        const std::string message = system_error(path, "cannot stat");
        ::close(fd);
        throw error(message);
    }
    if (!S_ISREG(st.st_mode)) {
        ::close(fd);
        throw error(path + ": not a regular file (" + file_kind(st.st_mode) + ")");
    }
    const int flags = ::fcntl(fd, F_GETFL);
    if (flags >= 0) ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
    return fd;
}

std::string read_regular_file(const std::string& path) {
    const int fd = open_regular_file(path);
    std::string text;
    char buffer[1 << 16];
    for (;;) {
        const ssize_t n = ::read(fd, buffer, sizeof buffer);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) {
            const std::string message = system_error(path, "cannot read");
            ::close(fd);
            throw error(message);
        }
        if (n == 0) break;
        try {
            text.append(buffer, static_cast<size_t>(n));
        } catch (...) {
            ::close(fd);
            throw;
        }
    }
    ::close(fd);
    return text;
}

void check_regular_file(const std::string& path) { ::close(open_regular_file(path)); }

void create_output_folder(const std::string& dir) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec || !std::filesystem::is_directory(dir))
        throw error(dir + ": cannot create folder" + (ec ? ": " + ec.message() : std::string(": not a folder")));
}

}  // namespace sprune
