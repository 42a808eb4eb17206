// libFuzzer target: the .sprune reader (sprune_reader's header checks, lazy
// chunk checksums and record checks, read_sprune), then pruning the file at
// a few distances (prune_file: the plan from the header's types, exact area).
//
// Checksums stop a fuzzer at the header, so an input whose header checksum
// field is zero is resealed first (sprune_reseal.h); inputs with any other
// value there are read as they are (the damage paths).
#include "fuzz_input.h"
#include "sprune_reseal.h"
#include "sprune/file.h"
#include "sprune/pipeline.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    std::vector<uint8_t> file(data, data + size);
    sprune::fuzz::reseal_if_asked(file);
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
