// sprune: a progress bar for long renders and builds.
//
// Drawn on a terminal only: progress_stream() gives standard error when it is
// one and the caller wants progress, else nullptr, and a bar made on nullptr
// never draws. Work shorter than the delay (default 1 s) draws nothing, so
// short runs stay quiet even on a terminal. Once drawing, the bar is redrawn
// at most every interval (0.1 s) in place ("\r", then ANSI erase to the end
// of the line), and finish() ends it with a last line at its final state
// (also drawn when the work outlasted the delay without an update in time).
//
// Thread-safe: add() and set_fraction() may be called from any thread (a TBB
// row loop, Embree's build threads). Each is one relaxed atomic add or max,
// plus a clock read and a compare-and-swap on a time stamp that picks one
// caller per interval to draw. Nothing here throws: Embree calls
// set_fraction() from its C frames.
#pragma once

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <string>

namespace sprune {

// stderr when wanted and standard error is a terminal (isatty(2)), else nullptr.
FILE* progress_stream(bool wanted);

class progress_bar {
public:
    // Counts up to total (units of the caller's choosing, e.g. image rows);
    // total 0 is treated as 1. out == nullptr: nothing is ever drawn.
    progress_bar(FILE* out, std::string label, uint64_t total, double delay_seconds = 1.0,
                 double interval_seconds = 0.1);
    ~progress_bar();  // finish()
    progress_bar(const progress_bar&) = delete;
    progress_bar& operator=(const progress_bar&) = delete;

    void add(uint64_t count) noexcept;           // count more units done
    void set_fraction(double fraction) noexcept;  // done = fraction * total, never moving back
    // Ends the bar: if it was drawn or the delay has passed, a last line at
    // the state reached and a newline; otherwise nothing. Idempotent.
    void finish() noexcept;
    bool drawn() const { return drawn_.load(std::memory_order_relaxed); }

private:
    void maybe_draw(uint64_t done) noexcept;
    void draw(uint64_t done, bool last) noexcept;
    FILE* out_;
    std::string label_;
    uint64_t total_;
    int64_t start_ns_, interval_ns_, delay_end_ns_;
    std::atomic<uint64_t> done_{0};
    std::atomic<int64_t> next_draw_ns_;  // the earliest time of the next draw
    std::atomic<bool> drawing_{false}, drawn_{false}, finished_{false};
};

}  // namespace sprune
