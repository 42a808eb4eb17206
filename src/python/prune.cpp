// File.prune and sprune.Pruned: `sprune prune` from Python, every flag a
// keyword argument with the command line's name and default.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <array>
#include <optional>

#include "python.h"
#include "sprune/pipeline.h"

namespace sprune::python {

namespace {

struct pruned_result {
    py::object file;  // the sprune.File whose mapping faces and elements point into
    pruned_object pruned;
};

// view_spec takes 0 for "not given", so a given 0 (or worse) is refused here
// with make_plan's words, as the command line refuses it when parsing.
double given(const std::optional<double>& value, const char* name, bool (*ok)(double),
             const char* rule) {
    if (!value) return 0;
    if (!ok(*value)) throw error(std::string(name) + " must be " + rule + " (got " +
                                 short_number(*value) + ")");
    return *value;
}

bool positive_finite(double x) { return x > 0 && std::isfinite(x); }

py::dict plan_dict(const prune_plan& p) {
    py::dict d;
    d["u"] = p.region.u;
    d["kept"] = p.kept;
    d["total"] = p.total;
    d["alpha"] = p.alpha;
    d["k"] = p.k;
    d["k1"] = p.k1;
    d["z"] = p.z;
    d["t"] = p.region.t;
    d["s_max"] = p.region.s_max;
    d["s_min"] = p.region.s_min;
    d["area_factor"] = p.type_factor.empty() ? 1.0 : p.type_factor[0];
    py::list shading;
    for (vec3f r : p.type_shading) {
        py::list channels;  // a list, as the JSON's
        for (float c : {r.x, r.y, r.z}) channels.append(double(c));
        shading.append(channels);
    }
    d["shading"] = shading;
    return d;
}

pruned_result& result_of(py::object& self) { return self.cast<pruned_result&>(); }

}  // namespace

void bind_prune(py::module_& m, py::class_<open_file>& file) {
    py::class_<pruned_result> pruned(m, "Pruned", R"(The elements that survive at a distance, scaled and recoloured (File.prune).

positions, colors, normals and vertices are read-only views of the result's own
arrays (computed once); faces and elements are views into the file's mapping (the
kept elements are a prefix, so their faces need no change); face_element and
scale are computed copies.)");
    pruned
        .def_property_readonly(
            "positions",
            [](py::object self) { return positions_view(result_of(self).pruned.vertices, self); },
            "Scaled vertex positions, (V, 3) float32.")
        .def_property_readonly(
            "colors",
            [](py::object self) { return colors_view(result_of(self).pruned.vertices, self); },
            "Contrast-corrected vertex colours, linear RGB, (V, 3) float32.")
        .def_property_readonly(
            "normals",
            [](py::object self) { return normals_view(result_of(self).pruned.normals, self); },
            "Vertex normals after scaling, (V, 3) float32; None if the file has none.")
        .def_property_readonly(
            "vertices",
            [](py::object self) { return vertices_view(result_of(self).pruned.vertices, self); },
            "The new vertices (structured: position, color).")
        .def_property_readonly(
            "faces",
            [](py::object self) { return faces_view(result_of(self).pruned.prefix.faces, self); },
            "Faces of the kept elements, (F, 4) uint32, a view into the file's mapping.")
        .def_property_readonly(
            "elements",
            [](py::object self) {
                return records_view(result_of(self).pruned.prefix.elements, self);
            },
            "The kept elements' records as stored (structured), a view into the mapping.")
        .def_property_readonly(
            "face_element",
            [](py::object self) { return face_elements(result_of(self).pruned.prefix.elements); },
            "The element index of every face, (F,) uint32 (computed: a copy).")
        .def_property_readonly(
            "scale",
            [](py::object self) {
                const pruned_object& p = result_of(self).pruned;
                py::array_t<double> result{py::ssize_t(p.prefix.elements.size())};
                double* out = result.mutable_data();
                const prune_plan shape = faded_shape(p.plan, p.fade);
                for (size_t i = 0; i < p.prefix.elements.size(); ++i)
                    out[i] = element_scale(shape, i, p.prefix.elements[i].type);
                result.attr("setflags")(py::arg("write") = false);
                return result;
            },
            "The area scale applied to each kept element, (kept,) float64 (computed).")
        .def_property_readonly(
            "opacity",
            [](py::object self) -> py::object {
                const std::vector<float>& opacity = result_of(self).pruned.opacity;
                if (opacity.empty()) return py::none();
                py::array_t<float> result{py::ssize_t(opacity.size())};
                std::copy(opacity.begin(), opacity.end(), result.mutable_data());
                result.attr("setflags")(py::arg("write") = false);
                return result;
            },
            "Under fade='opacity', each kept element's opacity s(x_i) / s_max, (kept,) float32 "
            "(computed); None under the area fade, or at u = 1.")
        .def_property_readonly("u", [](pruned_result& r) { return r.pruned.plan.region.u; },
                               "Fraction of elements unpruned, u.")
        .def_property_readonly("z", [](pruned_result& r) { return r.pruned.plan.z; },
                               "Scaled distance z.")
        .def_property_readonly("kept", [](pruned_result& r) { return r.pruned.plan.kept; },
                               "Elements kept (read and scaled): ceil((u + t) n), at most n.")
        .def_property_readonly("total", [](pruned_result& r) { return r.pruned.plan.total; },
                               "Elements in the file, n.")
        .def_property_readonly("alpha", [](pruned_result& r) { return r.pruned.plan.alpha; },
                               "Contrast factor alpha (equation 17); 1 with contrast off.")
        .def_property_readonly("k", [](pruned_result& r) { return r.pruned.plan.k; },
                               "Elements per pixel, k = k1 z^2.")
        .def_property_readonly("k1", [](pruned_result& r) { return r.pruned.plan.k1; },
                               "Elements per pixel at z = 1 (given or estimated).")
        .def_property_readonly("t", [](pruned_result& r) { return r.pruned.plan.region.t; },
                               "Half-size of the transition region actually used.")
        .def_property_readonly(
            "plan", [](pruned_result& r) { return plan_dict(r.pruned.plan); },
            "The plan as a dict, the keys of `sprune prune --json`: u, kept, total, alpha, k, "
            "k1, z, t, s_max, s_min, area_factor, shading (per type, the baked shading ratio [r, g, b]; "
            "empty where none).")
        .def_property_readonly("file", [](pruned_result& r) { return r.file; })
        .def("__len__", [](pruned_result& r) { return r.pruned.plan.kept; })
        .def(
            "write_ply",
            [](pruned_result& r, const std::filesystem::path& path) {
                const sprune_reader& reader = *r.file.cast<open_file&>().reader;
                refuse_overwrite(reader.path(), path.string());
                const pruned_object& p = r.pruned;
                py::gil_scoped_release unlocked;
                write_ply(path.string(), to_mesh(p, reader.info().types));
            },
            py::arg("path"),
            "Writes the result as `sprune prune -o path` does: binary PLY, sRGB 8-bit colours "
            "(strands: the strand element, float colours and widths), atomically. Refuses to "
            "write over the .sprune file.");

    file.def(
        "prune",
        [](py::object self, std::optional<double> u, std::optional<double> z,
           std::optional<double> distance, double fov, int height, double h,
           std::optional<double> transition, std::optional<double> t, double kmax,
           std::optional<double> k1, bool area, bool contrast, bool exact_area, bool table, bool bake,
           std::optional<std::array<float, 3>> sun_dir, std::optional<std::array<float, 3>> sun_color,
           std::optional<std::array<float, 3>> sky, const std::string& fade) {
            if (transition && t) throw error("give transition or t, not both");
            if ((sun_color || sky) && !sun_dir)
                throw error("sun_color and sky need sun_dir (with no particular sun, the baked ratio is the "
                            "sky's occlusion, whatever the colours)");
            view_spec view;
            view.u = given(u, "u", [](double x) { return x > 0 && x <= 1; }, "in (0, 1]");
            view.z = given(z, "z", positive_finite, "a finite number > 0");
            view.distance = given(distance, "distance", positive_finite, "a finite number > 0");
            view.fov_deg = fov;
            view.height_px = height;
            if (!u && !z && !distance) throw error("give one of u, z or distance");
            prune_params params;
            params.h = h;
            params.transition = transition ? *transition : t ? *t : params.transition;
            params.kmax = kmax;
            params.k1 = k1.value_or(0);
            params.area = area;
            params.contrast = contrast;
            params.exact_area = exact_area;
            params.use_table = table;
            params.light.bake = bake;
            auto vec = [](const std::array<float, 3>& a) { return vec3f{a[0], a[1], a[2]}; };
            if (sun_dir) {
                params.light.sun_dir = vec(*sun_dir);
                if (!(length(params.light.sun_dir) > 0)) throw error("sun_dir must not be zero");
            }
            if (sun_color) params.light.sun_color = vec(*sun_color);
            if (sky) params.light.sky = vec(*sky);
            const fade_mode fade_by = parse_fade_mode(fade);
            sprune_reader& reader = *self.cast<open_file&>().reader;
            pruned_result result{self, {}};
            {
                py::gil_scoped_release unlocked;
                result.pruned = prune_file(reader, view, params, fade_by);
            }
            return result;
        },
        py::kw_only(), py::arg("u") = py::none(), py::arg("z") = py::none(),
        py::arg("distance") = py::none(), py::arg("fov") = view_spec{}.fov_deg,
        py::arg("height") = view_spec{}.height_px, py::arg("h") = prune_params{}.h,
        py::arg("transition") = py::none(), py::arg("t") = py::none(),
        py::arg("kmax") = prune_params{}.kmax, py::arg("k1") = py::none(),
        py::arg("area") = true, py::arg("contrast") = true, py::arg("exact_area") = false,
        py::arg("table") = true, py::arg("bake") = true, py::arg("sun_dir") = py::none(),
        py::arg("sun_color") = py::none(), py::arg("sky") = py::none(),
        py::arg("fade") = to_string(fade_mode::area),
        R"(Prunes the file as `sprune prune` does; returns a sprune.Pruned.

Give exactly one of u (fraction kept, (0, 1]), z (scaled distance, > 0) or
distance (world units, with fov in degrees and height in pixels). The other
keywords are the command line's flags with its defaults: h (z where half the
elements are pruned, > 1), transition or its alias t (half-size of the
transition region, [0, 0.5], default 0.1), kmax (most elements a pixel sees),
k1 (elements per pixel at z = 1; None estimates it), area=False is --no-area,
contrast=False is --no-contrast, exact_area=True is --exact-area,
table=False is --no-table (the file's calibration table ignored),
bake=False is --no-bake (no shading ratio baked into the colours), and
sun_dir, sun_color, sky (three numbers each) are --sun-dir, --sun-color, --sky:
the light whose shading the table's ratio bakes (sun_color and sky need sun_dir).
fade is `sprune render --fade`: "area" (the elements of the transition region
shrink) or "opacity" (every kept element at the full scale, its opacity in
Pruned.opacity, for the caller's renderer to apply); `sprune prune` has no
such flag, its PLY no opacity. Reads only the kept prefix of the file. Raises sprune.Error on bad values.)");
}

}  // namespace sprune::python
