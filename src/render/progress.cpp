// The progress bar: atomics for the count, one drawer per interval.
#include "sprune/render/progress.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <utility>

namespace sprune {

namespace {

int64_t now_ns() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

// "7 s", "3 min 05 s", "2 h 07 min": whole seconds, then coarser.
void format_duration(char* out, size_t size, double seconds) {
    long s = std::lround(std::max(0.0, seconds));
    if (s < 60)
        std::snprintf(out, size, "%ld s", s);
    else if (s < 3600)
        std::snprintf(out, size, "%ld min %02ld s", s / 60, s % 60);
    else
        std::snprintf(out, size, "%ld h %02ld min", s / 3600, (s % 3600) / 60);
}

}  // namespace

FILE* progress_stream(bool wanted) { return wanted && ::isatty(STDERR_FILENO) ? stderr : nullptr; }

progress_bar::progress_bar(FILE* out, std::string label, uint64_t total, double delay_seconds,
                           double interval_seconds)
    : out_(out),
      label_(std::move(label)),
      total_(std::max<uint64_t>(1, total)),
      start_ns_(now_ns()),
      interval_ns_(int64_t(interval_seconds * 1e9)),
      delay_end_ns_(start_ns_ + int64_t(delay_seconds * 1e9)),
      next_draw_ns_(delay_end_ns_) {}

progress_bar::~progress_bar() { finish(); }

void progress_bar::add(uint64_t count) noexcept {
    if (!out_) return;
    maybe_draw(done_.fetch_add(count, std::memory_order_relaxed) + count);
}

void progress_bar::set_fraction(double fraction) noexcept {
    if (!out_ || !(fraction >= 0)) return;
    uint64_t value = uint64_t(std::min(1.0, fraction) * double(total_));
    uint64_t done = done_.load(std::memory_order_relaxed);
    while (value > done && !done_.compare_exchange_weak(done, value, std::memory_order_relaxed)) {
    }
    maybe_draw(std::max(done, value));
}

void progress_bar::maybe_draw(uint64_t done) noexcept {
    int64_t next = next_draw_ns_.load(std::memory_order_relaxed);
    int64_t now = now_ns();
    // The end is drawn by finish(), once.
    if (now < next || done >= total_ || finished_.load(std::memory_order_relaxed)) return;
    // One caller wins the interval; a drawer still busy (a slow terminal) is not joined.
    if (!next_draw_ns_.compare_exchange_strong(next, now + interval_ns_, std::memory_order_relaxed)) return;
    if (drawing_.exchange(true, std::memory_order_acquire)) return;
    if (!finished_.load(std::memory_order_relaxed)) draw(done, false);
    drawing_.store(false, std::memory_order_release);
}

void progress_bar::finish() noexcept {
    if (!out_ || finished_.exchange(true)) return;
    // Wait out a drawer in flight, so that the last line is the last one written.
    while (drawing_.exchange(true, std::memory_order_acquire)) {
    }
    // Work that outlasted the delay gets its last line even if no update
    // came in time to draw (one long step: a single object loaded).
    if (drawn_.load(std::memory_order_relaxed) || now_ns() >= delay_end_ns_) {
        draw(done_.load(std::memory_order_relaxed), true);
        std::fputc('\n', out_);
        std::fflush(out_);
    }
    drawing_.store(false, std::memory_order_release);
}

void progress_bar::draw(uint64_t done, bool last) noexcept {
    constexpr int width = 30;
    double fraction = std::min(1.0, double(done) / double(total_));
    double elapsed = double(now_ns() - start_ns_) * 1e-9;
    char bar[width + 1];
    int filled = int(fraction * width);
    for (int i = 0; i < width; ++i) bar[i] = i < filled ? '#' : '-';
    bar[width] = 0;
    char spent[32], left[48];
    format_duration(spent, sizeof spent, elapsed);
    if (last)
        std::snprintf(left, sizeof left, "%s", done >= total_ ? "done" : "stopped");
    else if (fraction > 0)
        format_duration(left, sizeof left, elapsed * (1 - fraction) / fraction);
    else
        std::snprintf(left, sizeof left, "?");
    std::fprintf(out_, "\r%s [%s] %3d%%  %s elapsed, %s%s\033[K", label_.c_str(), bar, int(fraction * 100),
                 spent, left, last ? "" : " left");
    std::fflush(out_);
    drawn_.store(true, std::memory_order_relaxed);
}

}  // namespace sprune
