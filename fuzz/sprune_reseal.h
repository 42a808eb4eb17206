// Resealing a .sprune file for the fuzzer (fuzz_sprune.cpp) and for the tests
// that replay its corpus: a file whose header checksum field (bytes 224-231)
// is zero gets its chunk, table and header checksums recomputed as
// write_sprune computes them, so that a mutated count, type or record reaches
// the checks behind the checksums. Field offsets are docs/format.md's.
#pragma once

#include <xxhash.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

namespace sprune::fuzz {

namespace reseal_detail {
constexpr size_t header_bytes = 4096;
inline uint64_t load_u64(const std::vector<uint8_t>& bytes, size_t at) {
    uint64_t value;
    std::memcpy(&value, bytes.data() + at, sizeof value);
    return value;
}
inline void store_u64(std::vector<uint8_t>& bytes, size_t at, uint64_t value) {
    std::memcpy(bytes.data() + at, &value, sizeof value);
}
}  // namespace reseal_detail

// True when file asks to be resealed: a whole header whose checksum is zero.
inline bool wants_reseal(const std::vector<uint8_t>& file) {
    return file.size() >= reseal_detail::header_bytes && reseal_detail::load_u64(file, 224) == 0;
}

// Recomputes what the header's own fields let it: chunk checksums only where
// the chunk count, checksum table and body offset fit the file (else they
// stay as they are), the tables checksum where the body offset does, and
// always the header checksum.
inline void reseal(std::vector<uint8_t>& file) {
    using namespace reseal_detail;
    const uint64_t size = file.size();
    const uint64_t chunk_bytes = load_u64(file, 80);
    const uint64_t checksums_offset = load_u64(file, 112), checksums_bytes = load_u64(file, 120);
    const uint64_t chunk_count = load_u64(file, 192), body_offset = load_u64(file, 200);
    const bool tables_fit = body_offset >= header_bytes && body_offset <= size;
    if (tables_fit && chunk_bytes > 0 && checksums_offset <= body_offset &&
        checksums_bytes <= body_offset - checksums_offset && chunk_count <= checksums_bytes / 8) {
        const uint64_t chunks_in_file = (size - body_offset) / chunk_bytes + 1;  // no overflow below
        for (uint64_t k = 0; k < chunk_count && k < chunks_in_file; ++k) {
            const uint64_t begin = body_offset + k * chunk_bytes;
            if (begin >= size) break;
            const uint64_t length = std::min(size - begin, chunk_bytes);  // begin + chunk_bytes may wrap
            store_u64(file, checksums_offset + 8 * k, XXH3_64bits(file.data() + begin, length));
        }
    }
    if (tables_fit)
        store_u64(file, 216, XXH3_64bits(file.data() + header_bytes, body_offset - header_bytes));
    store_u64(file, 224, 0);
    store_u64(file, 224, XXH3_64bits(file.data(), header_bytes));
}

inline void reseal_if_asked(std::vector<uint8_t>& file) {
    if (wants_reseal(file)) reseal(file);
}

}  // namespace sprune::fuzz
