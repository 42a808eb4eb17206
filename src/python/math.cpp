// The pruning math (include/sprune/prune.h) and the colour transfer, as
// numpy ufunc-like functions: scalars give scalars, arrays give arrays.
#include <pybind11/stl.h>

#include "python.h"
#include "sprune/prune.h"

namespace sprune::python {

namespace {

// The library's own range checks and messages, for the parameters the math takes.
void check_h(double h) {
    prune_params p;
    p.h = h;
    validate(p);
}

transition_region checked_transition(double u, double t) {
    prune_params p;
    p.transition = t;
    validate(p);
    if (!(u > 0 && u <= 1)) throw error("u must be in (0, 1] (got " + short_number(u) + ")");
    return make_transition(u, t);
}

}  // namespace

void bind_math(py::module_& m) {
    const double default_h = prune_params{}.h, default_t = prune_params{}.transition;
    m.def("u_of_z", py::vectorize([](double z, double h) {
              check_h(h);
              return unpruned_fraction(z, h);
          }),
          py::arg("z"), py::arg("h") = default_h,
          "u(z), equation 1: the fraction of elements unpruned at scaled distance z; 1 for "
          "z <= 1, else z^(-log_h 2).");
    m.def(
        "transition",
        [](double u, double t) {
            transition_region r = checked_transition(u, t);
            py::dict d;
            d["u"] = r.u;
            d["t"] = r.t;
            d["s_min"] = r.s_min;
            d["s_max"] = r.s_max;
            return d;
        },
        py::arg("u"), py::arg("t") = default_t,
        "The transition region for u and a requested half-size t (FORMULAS.md 5): a dict of "
        "u, t (as adjusted at the ends), s_min, s_max.");
    m.def("area_scale", py::vectorize([](double x, double u, double t) {
              return area_scale(checked_transition(u, t), x);
          }),
          py::arg("x"), py::arg("u"), py::arg("t") = default_t,
          "s(x): the area scale of the element at position x in [0, 1] of the order, for u and "
          "t. Integrates to 1 over [0, 1].");
    m.def(
        "kept_count",
        [](double u, uint64_t n, double t) { return kept_count(checked_transition(u, t), n); },
        py::arg("u"), py::arg("n"), py::arg("t") = default_t,
        "Elements read for u out of n: ceil((u + t) n), at most n.");
    m.def("contrast_alpha", py::vectorize(contrast_alpha), py::arg("u"), py::arg("z"),
          py::arg("k1"), py::arg("kmax") = prune_params{}.kmax,
          "alpha, equation 17: sqrt(min(u k1 z^2, kmax) / min(k1 z^2, kmax)).");
    m.def("z_from_distance", py::vectorize(z_from_distance), py::arg("distance"),
          py::arg("fov") = view_spec{}.fov_deg, py::arg("height") = view_spec{}.height_px,
          py::arg("element_size") = 1.0,
          "z for a camera at distance (world units), vertical field of view fov (degrees) and "
          "image height (pixels), for elements element_size across.");
    m.def("linear_to_srgb8", py::vectorize(linear_to_srgb8), py::arg("linear"),
          "Linear [0, 1] to 8-bit sRGB codes (clamped), as PLY files get them.");
    // Taken as wide integers and checked: as uint8_t, numpy would wrap 300 to 44.
    m.def("srgb8_to_linear", py::vectorize([](int64_t code) {
              if (code < 0 || code > 255)
                  throw error("srgb8_to_linear: code " + std::to_string(code) + " is outside [0, 255]");
              return srgb8_to_linear(static_cast<uint8_t>(code));
          }),
          py::arg("code"), "8-bit sRGB codes (integers in [0, 255]) to linear [0, 1].");
}

}  // namespace sprune::python
