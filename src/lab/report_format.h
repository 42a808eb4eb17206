// Internal: the small helpers the measured reports (figure7.cpp,
// baseline.cpp) format their tables with.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>

namespace sprune::lab_detail {

inline double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// test / ref, NaN unless ref > 0.
inline double ratio(double test, double ref) { return ref > 0 ? test / ref : NAN; }

// v by a printf spec ("%.3f"), "n/a" when it is not finite.
inline std::string fmt(const char* spec, double v) {
    if (!std::isfinite(v)) return "n/a";
    char buf[64];
    std::snprintf(buf, sizeof buf, spec, v);
    return buf;
}

}  // namespace sprune::lab_detail
