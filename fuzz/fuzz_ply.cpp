// libFuzzer target: the PLY reader (ASCII and binary), then element finding
// and the pruning order on whatever mesh it accepts (prepare's path short of
// writing), and a write_ply / read_ply round trip that must reproduce it.
#include <cstdlib>
#include <cstring>

#include "fuzz_input.h"
#include "sprune/mesh.h"
#include "sprune/pipeline.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string path = sprune::fuzz::write_input(data, size, "input.ply");
    sprune::mesh m;
    try {
        m = sprune::read_ply(path);
    } catch (const sprune::error&) {
        return 0;  // refused with a message: the expected outcome for most inputs
    }
    const std::string copy = sprune::fuzz::input_folder() + "/copy.ply";
    sprune::write_ply(copy, m);
    const sprune::mesh again = sprune::read_ply(copy);  // must not throw: we wrote it
    if (again.positions.size() != m.positions.size() || again.face_indices != m.face_indices ||
        again.face_sizes != m.face_sizes || again.line_sizes != m.line_sizes || again.line_indices != m.line_indices ||
        again.bspline_lines != m.bspline_lines ||
        again.widths.size() != m.widths.size() ||
        (!m.widths.empty() && std::memcmp(again.widths.data(), m.widths.data(), m.widths.size() * sizeof(float)) != 0))
        std::abort();  // the writer and the reader disagree (widths bit for bit: both sides keep them unchecked)
    try {
        sprune::prepare_elements(m, {});
    } catch (const sprune::error&) {
    }
    return 0;
}
