// sprune.prepare: `sprune prepare` from numpy arrays instead of a mesh file.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <limits>
#include <optional>
#include <type_traits>

#include "python.h"
#include "sprune/pipeline.h"

namespace sprune::python {

namespace {

std::string shape_text(const py::array& a) {
    std::string text = "(";
    for (py::ssize_t d = 0; d < a.ndim(); ++d)
        text += (d ? ", " : "") + std::to_string(a.shape(d));
    return text + (a.ndim() == 1 ? ",)" : ")");
}

// rows x 3 numbers as vec3f (a copy: the library's mesh owns its arrays).
// expected_rows 0 accepts any count. uint8 values with srgb8 are decoded
// from sRGB, as 8-bit colours in mesh files are.
std::vector<vec3f> vec3_rows(py::handle input, const char* name, bool srgb8) {
    py::array any = py::array::ensure(input);
    if (!any) throw error(std::string(name) + " must be an array of shape (N, 3)");
    if (any.ndim() != 2 || any.shape(1) != 3)
        throw error(std::string(name) + " must have shape (N, 3) (got " + shape_text(any) + ")");
    const char kind = any.dtype().kind();
    if (kind != 'f' && kind != 'i' && kind != 'u')
        throw error(std::string(name) + " must be numbers (got dtype " +
                    py::str(any.dtype()).cast<std::string>() + ")");
    std::vector<vec3f> rows(size_t(any.shape(0)));
    if (srgb8 && (kind == 'i' || kind == 'u') && !(kind == 'u' && any.itemsize() == 1))
        throw error(std::string(name) + " must be floats (linear, in [0, 1]) or uint8 (sRGB codes); got dtype " +
                    py::str(any.dtype()).cast<std::string>());
    if (srgb8 && kind == 'u' && any.itemsize() == 1) {
        auto codes = py::array_t<uint8_t, py::array::c_style>::ensure(any);
        const uint8_t* c = codes.data();
        for (size_t i = 0; i < rows.size(); ++i)
            rows[i] = {srgb8_to_linear(c[3 * i]), srgb8_to_linear(c[3 * i + 1]),
                       srgb8_to_linear(c[3 * i + 2])};
        return rows;
    }
    auto values = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(any);
    std::copy_n(values.data(), 3 * rows.size(), &rows.data()->x);
    return rows;
}

// Float colours are linear, clamped to [0, 1] as the PLY reader does.
std::vector<vec3f> color_rows(const py::object& input, const char* name) {
    if (input.is_none()) return {};
    std::vector<vec3f> rows = vec3_rows(input, name, true);
    for (vec3f& c : rows) {
        if (!is_finite(c)) throw error(std::string(name) + " must be finite");
        c = {std::clamp(c.x, 0.f, 1.f), std::clamp(c.y, 0.f, 1.f), std::clamp(c.z, 0.f, 1.f)};
    }
    return rows;
}

template <class Integer>
uint32_t face_index(Integer index) {
    bool negative = false;
    if constexpr (std::is_signed_v<Integer>) negative = index < 0;
    if (negative || uint64_t(index) > uint64_t(std::numeric_limits<uint32_t>::max()))
        throw error("face index " + std::to_string(index) + " is out of range");
    return uint32_t(index);
}

// Every index of an (F, k) integer array as Integer (int64_t, or uint64_t
// for unsigned arrays, which int64_t would wrap).
template <class Integer>
void uniform_faces(const py::array& uniform, mesh& m) {
    auto indices = py::array_t<Integer, py::array::c_style | py::array::forcecast>::ensure(uniform);
    const size_t count = size_t(indices.shape(0)), corners = size_t(indices.shape(1));
    m.face_sizes.assign(count, uint32_t(corners));
    m.face_indices.resize(count * corners);
    std::transform(indices.data(), indices.data() + count * corners, m.face_indices.begin(),
                   face_index<Integer>);
}

// faces: an (F, k) integer array (every face k corners) or a sequence of
// sequences of integers (polygons of any size).
void read_faces(py::handle faces, mesh& m) {
    py::array uniform = py::array::ensure(faces);
    if (uniform && uniform.ndim() == 2 && uniform.dtype().kind() != 'O') {
        const char kind = uniform.dtype().kind();
        if (kind != 'i' && kind != 'u')
            throw error("faces must be integer indices (got dtype " +
                        py::str(uniform.dtype()).cast<std::string>() + ")");
        if (kind == 'u')
            uniform_faces<uint64_t>(uniform, m);
        else
            uniform_faces<int64_t>(uniform, m);
        return;
    }
    // A generator or other iterable becomes a 0-d object array: iterate it.
    const bool iterable = uniform && uniform.ndim() == 0 && uniform.dtype().kind() == 'O';
    if (uniform && uniform.ndim() != 1 && !iterable)
        throw error("faces must be an (F, k) integer array or a list of index lists (got shape " +
                    shape_text(uniform) + ")");
    try {
        for (py::handle polygon : py::iter(faces)) {
            size_t corners = 0;
            for (py::handle index : py::iter(polygon)) {
                m.face_indices.push_back(face_index(index.cast<int64_t>()));
                ++corners;
            }
            m.face_sizes.push_back(uint32_t(corners));
        }
    } catch (const py::error_already_set&) {
        throw error("faces must be an (F, k) integer array or a list of index lists");
    } catch (const py::cast_error&) {
        throw error("faces must be integer indices");
    }
}

}  // namespace

void bind_prepare(py::module_& m) {
    m.def(
        "prepare",
        [](py::object positions, py::object faces, py::object colors, py::object normals,
           py::object face_colors, const std::filesystem::path& path, const std::string& order,
           uint64_t seed, const std::string& type, const std::string& scale_mode, double weld) {
            mesh input;
            input.positions = vec3_rows(positions, "positions", false);
            read_faces(faces, input);
            input.colors = color_rows(colors, "colors");
            input.face_colors = color_rows(face_colors, "face_colors");
            if (!normals.is_none()) {
                input.normals = vec3_rows(normals, "normals", false);
                for (const vec3f& n : input.normals)
                    if (!is_finite(n)) throw error("normals must be finite");
            }
            prepare_params params;
            params.order = parse_order_method(order);
            params.seed = seed;
            params.type = type;
            params.mode = parse_scale_mode(scale_mode);
            params.weld = weld;
            if (type.empty()) throw error("type must be 1 to 31 characters");
            open_file file;
            {
                py::gil_scoped_release unlocked;
                element_set set = prepare_elements(input, params);
                write_sprune(path.string(), set, {params.order, params.seed});
                file.reader = std::make_unique<sprune_reader>(path.string());
            }
            return file;
        },
        py::arg("positions"), py::arg("faces"), py::arg("colors") = py::none(),
        py::arg("normals") = py::none(), py::arg("face_colors") = py::none(), py::kw_only(),
        py::arg("path"), py::arg("order") = std::string(to_string(prepare_params{}.order)),
        py::arg("seed") = prepare_params{}.seed, py::arg("type") = prepare_params{}.type,
        py::arg("scale_mode") = std::string(to_string(prepare_params{}.mode)),
        py::arg("weld") = prepare_params{}.weld,
        R"(Prepares a mesh given as arrays, as `sprune prepare` does a mesh file.

positions: (V, 3) numbers (stored as float32). faces: an (F, k) integer array
(k >= 3 corners each) or a list of index lists (polygons of any size).
colors: None or (V, 3) per-vertex colours, face_colors: None or (F, 3) per-face
colours (used when colors is None); floats are linear RGB clamped to [0, 1],
uint8 are sRGB codes, as in PLY files. normals: None or (V, 3).
The keywords are the command line's: order ('stratified' or 'random'), seed,
type (the elements' type name), scale_mode ('auto', 'width' or 'uniform'), weld
(merge vertices closer than this first). Finds the elements, orders them and
writes path atomically; returns the new file opened (a sprune.File). The file
has no calibration table (the module has no renderer to measure one): its
bytes are `sprune prepare --no-calibrate`'s, and `sprune calibrate PATH` adds
the table that `sprune prepare` measures by default.)");
}

}  // namespace sprune::python
