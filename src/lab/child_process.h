// Internal: running one job in a forked child process, to measure its peak
// resident set alone (figure7.cpp, baseline.cpp).
//
// getrusage's ru_maxrss is a per-process high-water mark, so one process that
// ran two renders would report the larger for both; a child of its own gives
// each job its own. The child starts with the parent's resident pages (a floor
// shared by every job). The parent must not have rendered before forking:
// TBB's worker threads do not survive fork, and a child that inherits a
// started thread pool can hang.
#pragma once

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <new>
#include <optional>
#include <string>
#include <type_traits>

#include "sprune/common.h"
#include "sprune/text_file.h"

namespace sprune::lab_detail {

// Writes all size bytes to fd (retrying short writes and EINTR); false on failure.
inline bool write_all(int fd, const void* data, size_t size) {
    const char* p = static_cast<const char*>(data);
    while (size > 0) {
        ssize_t n = ::write(fd, p, size);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) return false;
        p += n, size -= size_t(n);
    }
    return true;
}

// Reads up to size bytes from fd until end of file; returns how many were read.
inline size_t read_all(int fd, void* data, size_t size) {
    char* p = static_cast<char*>(data);
    size_t got = 0;
    while (got < size) {
        ssize_t n = ::read(fd, p + got, size - got);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        got += size_t(n);
    }
    return got;
}

inline std::string system_message(const std::string& what) { return what + ": " + std::strerror(errno); }

// Runs work() (returning a Measure) in a forked child and returns what it
// returned, sent back as plain bytes through a pipe; *peak_rss_bytes (when
// not null) gets the child's peak resident set, from wait4. The child never
// returns into the caller: it reports and _exits (no atexit handlers, no
// destructors of the parent's objects). Throws error, with what naming the
// job, when the child throws (its message), is killed (the signal), or ends
// without reporting, and when pipe, fork or wait fail.
template <class Measure, class Work>
Measure in_child(const std::string& what, Work&& work, uint64_t* peak_rss_bytes) {
    static_assert(std::is_trivially_copyable_v<Measure>, "a child's measure is sent as bytes");
    struct report_type {
        Measure measure;
        int ok = 0;
        char message[512] = {};
    };
    int fds[2];
    if (::pipe(fds) != 0) throw error(system_message(what + ": cannot make a pipe"));
    std::fflush(nullptr);  // or the child's exit would not, but its copy of the buffers might be written twice
    // Covered before an interrupt can be handled (see interrupt_child); the
    // child restores the mask from before.
    interrupt_child stop_with_us;
    std::optional<interrupts_held> held(std::in_place);
    pid_t pid = ::fork();
    if (pid == 0) {
        held->in_child();
    } else {
        if (pid > 0) stop_with_us.cover(pid);
        held.reset();
    }
    if (pid < 0) {
        int saved = errno;
        ::close(fds[0]), ::close(fds[1]);
        errno = saved;
        throw error(system_message(what + ": cannot fork"));
    }
    if (pid == 0) {
        ::close(fds[0]);
        report_type report;
        try {
            report.measure = work();
            report.ok = 1;
        } catch (const std::bad_alloc&) {
            std::snprintf(report.message, sizeof report.message, "out of memory");
        } catch (const std::exception& e) {
            std::snprintf(report.message, sizeof report.message, "%s", e.what());
        } catch (...) {
            std::snprintf(report.message, sizeof report.message, "unknown failure");
        }
        bool sent = write_all(fds[1], &report, sizeof report);
        ::_exit(report.ok && sent ? 0 : 1);
    }
    ::close(fds[1]);
    report_type report;
    size_t got = read_all(fds[0], &report, sizeof report);
    ::close(fds[0]);
    int status = 0;
    struct rusage usage{};
    while (::wait4(pid, &status, 0, &usage) < 0)
        if (errno != EINTR) throw error(system_message(what + ": cannot wait for the child process"));
    if (WIFSIGNALED(status))
        throw error(what + ": the child process was killed by signal " + std::to_string(WTERMSIG(status)) + " (" +
                    strsignal(WTERMSIG(status)) + ")");
    if (got != sizeof report)
        throw error(what + ": the child process ended (status " + std::to_string(WEXITSTATUS(status)) +
                    ") without sending its result");
    report.message[sizeof report.message - 1] = 0;
    if (!report.ok) throw error(what + ": " + report.message);
    if (peak_rss_bytes) *peak_rss_bytes = uint64_t(usage.ru_maxrss) * 1024;  // ru_maxrss is in KiB on Linux
    return report.measure;
}

}  // namespace sprune::lab_detail
