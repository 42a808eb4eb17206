// libFuzzer target: the .sprune reader (sprune_reader's header checks, lazy
// chunk checksums and record checks, read_sprune), then pruning the file at
// a few distances (prune_file: the plan from the header's types, exact area).
//
// Checksums stop a fuzzer at the header. An input whose header checksum field
// (bytes 224-231) is zero is therefore "resealed" first: its chunk, table and
// header checksums are recomputed as the writer would, so that mutations of
// the counts, types and records reach the checks behind the checksums. Inputs
// with any other value there are read as they are (the damage paths).
#include <xxhash.h>

#include <cstring>
#include <vector>

#include "fuzz_input.h"
#include "sprune/file.h"
#include "sprune/pipeline.h"

namespace {

constexpr size_t header_bytes = 4096;

uint64_t load_u64(const std::vector<uint8_t>& bytes, size_t at) {
    uint64_t value;
    std::memcpy(&value, bytes.data() + at, sizeof value);
    return value;
}
void store_u64(std::vector<uint8_t>& bytes, size_t at, uint64_t value) {
    std::memcpy(bytes.data() + at, &value, sizeof value);
}

// Field offsets from docs/format.md.
void reseal(std::vector<uint8_t>& file) {
    const uint64_t size = file.size();
    const uint64_t chunk_bytes = load_u64(file, 80);
    const uint64_t checksums_offset = load_u64(file, 112), checksums_bytes = load_u64(file, 120);
    const uint64_t chunk_count = load_u64(file, 192), body_offset = load_u64(file, 200);
    const bool tables_fit = body_offset >= header_bytes && body_offset <= size;
    if (tables_fit && chunk_bytes > 0 && checksums_offset <= body_offset &&
        checksums_bytes <= body_offset - checksums_offset && chunk_count <= checksums_bytes / 8) {
        for (uint64_t k = 0; k < chunk_count && k < (size - body_offset) / chunk_bytes + 1; ++k) {
            const uint64_t begin = body_offset + k * chunk_bytes;
            if (begin >= size) break;
            const uint64_t end = std::min(size, begin + chunk_bytes);
            store_u64(file, checksums_offset + 8 * k, XXH3_64bits(file.data() + begin, end - begin));
        }
    }
    if (tables_fit)
        store_u64(file, 216, XXH3_64bits(file.data() + header_bytes, body_offset - header_bytes));
    store_u64(file, 224, 0);
    store_u64(file, 224, XXH3_64bits(file.data(), header_bytes));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    std::vector<uint8_t> file(data, data + size);
    if (size >= header_bytes && load_u64(file, 224) == 0) reseal(file);
    const std::string path = sprune::fuzz::write_input(file.data(), file.size(), "input.sprune");
    try {
        sprune::sprune_reader reader(path);
        const uint64_t n = reader.info().element_count;
        reader.prefix(1);
        reader.prefix(n / 2);
        for (double z : {1.0, 4.0, 64.0}) {
            sprune::view_spec view;
            view.z = z;
            sprune::prune_params params;
            params.exact_area = z > 2;
            sprune::prune_file(reader, view, params);
        }
        reader.verify_all();
        sprune::read_sprune(path);
    } catch (const sprune::error&) {
    }
    return 0;
}
