// libFuzzer target: the JSON scene reader, sequences included (read_scene_json
// is read_sequence_json's first frame), and the scene at the first and last
// frame of the sequence. Objects' files must exist: the seeds name
// "plant.sprune", which the target places beside the scene (empty: the
// reader needs a file; a header it cannot read is left to the renderer).
#include "fuzz_input.h"
#include "sprune/render/sequence.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static const std::string object = sprune::fuzz::write_input(nullptr, 0, "plant.sprune");
    const std::string path = sprune::fuzz::write_input(data, size, "scene.json");
    try {
        const sprune::render_sequence sequence = sprune::read_sequence_json(path);
        sprune::sequence_frame(sequence, sequence.frames.first);
        sprune::sequence_frame(sequence, sequence.frames.last);
    } catch (const sprune::error&) {
    }
    return 0;
}
