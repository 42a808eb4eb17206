// The Python module's shared pieces: numpy views of the library's arrays.
//
// Every array the module hands out is read-only. Views of a file's sections
// point into its memory map and keep the sprune.File alive through numpy's
// base object; views of a pruned result point into the result's own vectors
// and keep it alive the same way. Nothing is copied unless the numbers do
// not exist in memory in that shape (a face's element index, an element's
// scale), and then the function says so.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <memory>
#include <span>

#include "sprune/file.h"

namespace sprune::python {

namespace py = pybind11;

// An open .sprune file; the Python object sprune.File.
struct open_file {
    std::unique_ptr<sprune_reader> reader;
};

// The first count elements of an open file; the Python object sprune.Prefix.
struct file_prefix {
    py::object file;  // the sprune.File, kept alive while the prefix lives
    element_prefix spans;
};

// Read-only views with base as numpy's base object (which numpy keeps alive).
// rows x cols values of T (cols 0: a 1-D array), rows row_bytes apart.
template <class T>
py::array view(const T* first, size_t rows, size_t cols, size_t row_bytes, py::handle base) {
    // numpy allocates (and owns) memory for a null pointer: an empty span gets
    // a valid one instead, so that every view is a view.
    alignas(16) static const unsigned char empty[16] = {};
    if (!first) first = reinterpret_cast<const T*>(empty);
    std::vector<py::ssize_t> shape{py::ssize_t(rows)}, strides{py::ssize_t(row_bytes)};
    if (cols) shape.push_back(py::ssize_t(cols)), strides.push_back(sizeof(T));
    py::array result(py::dtype::of<T>(), shape, strides, first, base);
    result.attr("setflags")(py::arg("write") = false);
    return result;
}

py::array records_view(std::span<const element_record> records, py::handle base);
py::array faces_view(std::span<const face> faces, py::handle base);
py::array vertices_view(std::span<const vertex> vertices, py::handle base);
py::array positions_view(std::span<const vertex> vertices, py::handle base);
py::array colors_view(std::span<const vertex> vertices, py::handle base);
py::object normals_view(std::span<const vec3f> normals, py::handle base);  // None if empty
// Copies: the element index of every face (uint32), from the records.
py::array face_elements(std::span<const element_record> records);

// The parts of the module, one file each.
py::class_<open_file> bind_file(py::module_& m);
void bind_prune(py::module_& m, py::class_<open_file>& file);
void bind_prepare(py::module_& m);
void bind_math(py::module_& m);

}  // namespace sprune::python
