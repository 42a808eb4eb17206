// sprune: the one random number generator, SplitMix64 (Steele, Lea and Flood,
// 2014). Fixed and portable: a seed gives the same orders, plants, landscapes
// and sample patterns with any compiler and standard library.
#pragma once

#include <cstdint>

namespace sprune {

inline constexpr uint64_t splitmix64_increment = 0x9e3779b97f4a7c15ull;

// SplitMix64's output function: a bijective mix of 64 bits.
inline uint64_t splitmix64_mix(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

// The generator: a counter stepped by the golden-ratio increment, mixed.
struct splitmix64 {
    uint64_t state = 0;
    uint64_t next() { return splitmix64_mix(state += splitmix64_increment); }
    float next_float() { return float(next() >> 40) * 0x1.0p-24f; }     // [0, 1), 24 bits
    double next_double() { return double(next() >> 11) * 0x1.0p-53; }  // [0, 1), 53 bits
};

}  // namespace sprune
