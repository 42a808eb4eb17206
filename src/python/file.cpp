// sprune.open and sprune.File: a .sprune file's header and its sections as
// numpy views into the read-only memory map.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "python.h"

namespace sprune::python {

namespace {

// A numpy structured dtype from (name, format, offset) fields and an item size.
py::dtype structured(std::initializer_list<std::tuple<const char*, const char*, int>> fields,
                     int itemsize) {
    py::list names, formats, offsets;
    for (auto [name, format, offset] : fields) {
        names.append(name);
        formats.append(format);
        offsets.append(offset);
    }
    py::dict spec;
    spec["names"] = names;
    spec["formats"] = formats;
    spec["offsets"] = offsets;
    spec["itemsize"] = itemsize;
    return py::dtype::from_args(spec);
}

// Made once and never freed: a static py::object would be released after
// the interpreter has finalised.
const py::dtype& record_dtype() {
    static const py::dtype& dtype = *new py::dtype(structured(
        {{"pivot", "(3,)<f4", 0}, {"axis", "(3,)<f4", 12}, {"area", "<f4", 24},
         {"first_vertex", "<u4", 28}, {"first_face", "<u4", 32}, {"vertex_count", "<u4", 36},
         {"face_count", "<u4", 40}, {"type", "<u2", 44}, {"kind", "<u2", 46}},
        sizeof(element_record)));
    return dtype;
}

const py::dtype& vertex_dtype() {
    static const py::dtype& dtype = *new py::dtype(
        structured({{"position", "(3,)<f4", 0}, {"color", "(3,)<f4", 12}}, sizeof(vertex)));
    return dtype;
}

py::array structured_view(const py::dtype& dtype, const void* first, size_t rows,
                          size_t row_bytes, py::handle base) {
    alignas(16) static const unsigned char empty[64] = {};
    py::array result(dtype, {py::ssize_t(rows)}, {py::ssize_t(row_bytes)}, first ? first : empty,
                     base);
    result.attr("setflags")(py::arg("write") = false);
    return result;
}

sprune_reader& reader_of(py::object& self) { return *self.cast<open_file&>().reader; }

// The whole file's sections (every chunk verified the first time).
element_prefix all_of(py::object& self) {
    sprune_reader& reader = reader_of(self);
    py::gil_scoped_release unlocked;
    return reader.prefix(reader.info().element_count);
}

// The same array properties on sprune.File (all elements) and sprune.Prefix.
template <class Class, class Spans>
void def_geometry(Class& cls, Spans spans_of) {
    cls.def_property_readonly(
           "elements",
           [=](py::object self) { return records_view(spans_of(self).elements, self); },
           "The element records (numpy structured array, 48 bytes each: pivot, axis, area, "
           "first_vertex, first_face, vertex_count, face_count, type, kind: 0 polygon, 1 linear strand, 2 B-spline strand). A view.")
        .def_property_readonly(
            "faces", [=](py::object self) { return faces_view(spans_of(self).faces, self); },
            "Faces, (F, 4) uint32 indices into the vertices; a triangle repeats its third "
            "index. A view.")
        .def_property_readonly(
            "vertices",
            [=](py::object self) { return vertices_view(spans_of(self).vertices, self); },
            "Vertices (numpy structured array: position, color; 24 bytes each). A view.")
        .def_property_readonly(
            "positions",
            [=](py::object self) { return positions_view(spans_of(self).vertices, self); },
            "Vertex positions, (V, 3) float32, a strided view of the vertices.")
        .def_property_readonly(
            "colors",
            [=](py::object self) { return colors_view(spans_of(self).vertices, self); },
            "Vertex colours, linear RGB, (V, 3) float32, a strided view of the vertices.")
        .def_property_readonly(
            "normals",
            [=](py::object self) { return normals_view(spans_of(self).normals, self); },
            "Vertex normals, (V, 3) float32, a view; None if the file has none.")
        .def_property_readonly(
            "face_element",
            [=](py::object self) { return face_elements(spans_of(self).elements); },
            "The element index of every face, (F,) uint32. Computed from the records: a copy.");
}

py::dict type_dict(const element_type& t) {
    py::dict d;
    d["name"] = t.name;
    d["scale_mode"] = to_string(t.mode);
    d["mean_color"] = py::make_tuple(t.mean_color.x, t.mean_color.y, t.mean_color.z);
    d["mean_area"] = t.mean_area;
    d["total_area"] = t.total_area;
    d["count"] = t.count;
    return d;
}

}  // namespace

py::array records_view(std::span<const element_record> records, py::handle base) {
    return structured_view(record_dtype(), records.data(), records.size(), sizeof(element_record),
                           base);
}

py::array faces_view(std::span<const face> faces, py::handle base) {
    return view(faces.empty() ? nullptr : faces.data()->v, faces.size(), 4, sizeof(face), base);
}

py::array vertices_view(std::span<const vertex> vertices, py::handle base) {
    return structured_view(vertex_dtype(), vertices.data(), vertices.size(), sizeof(vertex), base);
}

py::array positions_view(std::span<const vertex> vertices, py::handle base) {
    return view(vertices.empty() ? nullptr : &vertices.data()->position.x, vertices.size(), 3,
                sizeof(vertex), base);
}

py::array colors_view(std::span<const vertex> vertices, py::handle base) {
    return view(vertices.empty() ? nullptr : &vertices.data()->color.x, vertices.size(), 3,
                sizeof(vertex), base);
}

py::object normals_view(std::span<const vec3f> normals, py::handle base) {
    if (normals.empty()) return py::none();
    return view(&normals.data()->x, normals.size(), 3, sizeof(vec3f), base);
}

py::array face_elements(std::span<const element_record> records) {
    size_t faces = 0;
    for (const element_record& e : records) faces += e.face_count;
    py::array_t<uint32_t> result{py::ssize_t(faces)};
    uint32_t* out = result.mutable_data();
    for (size_t i = 0; i < records.size(); ++i)
        out = std::fill_n(out, records[i].face_count, uint32_t(i));
    result.attr("setflags")(py::arg("write") = false);
    return result;
}

py::class_<open_file> bind_file(py::module_& m) {
    py::class_<open_file> file(m, "File", R"(An open .sprune file, memory-mapped read-only.

Made by sprune.open(path) or sprune.prepare(...). Opening checks the magic, the
version, the header checksum and the section layout; each body chunk's checksum
is verified the first time an array exposes it. The arrays are read-only numpy
views into the mapping (no copy) that keep the file open while they live.)");
    file.def_property_readonly("path", [](open_file& f) { return f.reader->path(); })
        .def_property_readonly("version", [](open_file& f) { return f.reader->info().version; })
        .def_property_readonly("element_count",
                               [](open_file& f) { return f.reader->info().element_count; })
        .def_property_readonly("face_count",
                               [](open_file& f) { return f.reader->info().face_count; })
        .def_property_readonly("vertex_count",
                               [](open_file& f) { return f.reader->info().vertex_count; })
        .def_property_readonly("has_normals",
                               [](open_file& f) { return f.reader->info().has_normals; })
        .def_property_readonly(
            "bounds",
            [](open_file& f) {
                const bounds3f& b = f.reader->info().bounds;
                py::array_t<float> result({2, 3});
                auto r = result.mutable_unchecked<2>();
                for (int axis = 0; axis < 3; ++axis) {
                    r(0, axis) = component(b.lo, axis);
                    r(1, axis) = component(b.hi, axis);
                }
                return result;
            },
            "Bounds of all vertices, (2, 3) float32: [lo, hi] (a copy of the header's).")
        .def_property_readonly(
            "order", [](open_file& f) { return std::string(to_string(f.reader->info().order)); },
            "The pruning order the file was written with: 'random' or 'stratified'.")
        .def_property_readonly("seed", [](open_file& f) { return f.reader->info().seed; })
        .def_property_readonly("chunk_bytes",
                               [](open_file& f) { return f.reader->info().chunk_bytes; })
        .def_property_readonly("file_bytes",
                               [](open_file& f) { return f.reader->info().file_bytes; })
        .def_property_readonly(
            "types",
            [](open_file& f) {
                py::list types;
                for (const element_type& t : f.reader->info().types) types.append(type_dict(t));
                return types;
            },
            "The element types: a list of dicts with name, scale_mode, mean_color (linear), "
            "mean_area, total_area, count.")
        .def_property_readonly(
            "raw",
            [](py::object self) {
                sprune_reader& reader = reader_of(self);
                return view(reader.data(), reader.size(), 0, 1, self);
            },
            "The whole mapping as a read-only uint8 view (no checksum verified).")
        .def("__len__", [](open_file& f) { return f.reader->info().element_count; })
        .def("__repr__",
             [](open_file& f) {
                 const file_info& i = f.reader->info();
                 return "<sprune.File '" + f.reader->path() + "': " +
                        std::to_string(i.element_count) + " elements, " +
                        std::to_string(i.face_count) + " faces, " + to_string(i.order) + ">";
             })
        .def(
            "verify",
            [](open_file& f) {
                py::gil_scoped_release unlocked;
                return f.reader->verify_all();
            },
            "Verifies every chunk's checksum; False (no exception) if one fails.")
        .def_property_readonly("chunks_verified",
                               [](open_file& f) { return f.reader->chunks_verified(); })
        .def_property_readonly("chunk_total", [](open_file& f) { return f.reader->chunk_total(); })
        .def(
            "prefix",
            [](py::object self, uint64_t count) {
                sprune_reader& reader = reader_of(self);
                element_prefix spans;
                {
                    py::gil_scoped_release unlocked;
                    spans = reader.prefix(count);
                }
                return file_prefix{self, spans};
            },
            py::arg("count"),
            R"(The first count elements (clamped to the element count) and the faces and
vertices they own, as sprune.Prefix: views that read only those bytes.)");
    def_geometry(file, all_of);

    py::class_<file_prefix> prefix(m, "Prefix",
                                   "The first elements of a sprune.File and their geometry, as "
                                   "views into the mapping (File.prefix(count)).");
    prefix.def_readonly("file", &file_prefix::file)
        .def("__len__", [](file_prefix& p) { return p.spans.elements.size(); });
    def_geometry(prefix, [](py::object& self) { return self.cast<file_prefix&>().spans; });

    m.def(
        "open",
        [](const std::filesystem::path& path) {
            open_file f;
            py::gil_scoped_release unlocked;
            f.reader = std::make_unique<sprune_reader>(path.string());
            return f;
        },
        py::arg("path"), "Opens a .sprune file read-only (memory-mapped); returns a sprune.File.");
    return file;
}

}  // namespace sprune::python
