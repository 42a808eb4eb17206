// The Python module `sprune`: open, prune and prepare .sprune files from
// Python, with numpy arrays that are views wherever the data lies in memory
// in that shape. Links the core library only (no renderer).
#include "python.h"

PYBIND11_MODULE(sprune, m) {
    namespace sp = sprune::python;
    m.doc() = R"(Stochastic pruning (Cook, Halstead, Planck, Ryu 2007) from Python.

    f = sprune.open("plant.sprune")        # memory-mapped, read-only
    f.positions, f.faces, f.elements       # numpy views into the file
    r = f.prune(z=8, h=3, transition=0.1)  # every flag of `sprune prune`
    r.positions, r.colors, r.faces, r.face_element, r.plan
    sprune.prepare(positions, faces, colors, path="x.sprune", order="random", seed=1)

Every failure raises sprune.Error (a ValueError) with the library's one-line
message, naming the file where there is one.)";
    sp::py::register_exception<sprune::error>(m, "Error", PyExc_ValueError);
    m.attr("__version__") = SPRUNE_VERSION;
    m.attr("format_version") = sprune::file_format_version;
    auto file = sp::bind_file(m);
    sp::bind_prune(m, file);
    sp::bind_prepare(m);
    sp::bind_math(m);
}
