// libFuzzer target: glTF 2.0 import (.gltf text or .glb binary, told apart by
// content; Debian's tinygltf parses, sprune's checks bound every accessor),
// then element finding and the pruning order on whatever mesh it accepts.
#include "fuzz_input.h"
#include "sprune/mesh.h"
#include "sprune/pipeline.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string path = sprune::fuzz::write_input(data, size, "input.glb");
    try {
        const sprune::mesh m = sprune::read_gltf(path);
        sprune::prepare_elements(m, {});
    } catch (const sprune::error&) {
    }
    return 0;
}
