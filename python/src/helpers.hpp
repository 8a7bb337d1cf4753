// SPDX-License-Identifier: MIT
#pragma once
// What every part of the Python module shares: log messages as Python warnings, the checks of
// input arrays (a wrong shape, dtype or value is a stab.Error naming the argument and never
// reaches the library), numpy views, and keyword settings by name.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "stab/core/error.hpp"
#include "stab/core/types.hpp"
#include "stab/runtime/scene.hpp"

namespace stab::python {

namespace py = pybind11;

/// Log messages become Python warnings. The libraries log from worker threads too, so the sink
/// only queues; flush_warnings() empties the queue into `warnings.warn` with the GIL held,
/// after each call into the libraries.
void install_log_sink();
void flush_warnings();

py::array as_array(const py::handle& obj);
std::string shape_text(const py::array& a);
std::string dtype_text(const py::array& a);

/// A C-contiguous float64 array of shape (rows, 3) with finite values; rows > 0 unless given.
std::vector<double> vec3_rows(const py::handle& obj, const char* name, std::optional<py::ssize_t> rows = {});

/// Tets: int32 or int64, shape (m, 4), every index in [0, nodes).
std::vector<std::array<std::int32_t, 4>> tet_rows(const py::handle& obj, std::size_t nodes);

/// A node mask: bool or uint8 of shape (nodes,), values 0 or 1.
std::vector<std::uint8_t> node_mask(const py::handle& obj, std::size_t nodes);

template <std::size_t N>
std::array<double, N> fixed_values(const py::handle& obj, const std::string& name) {
    const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(as_array(obj));
    if (!a || a.ndim() != 1 || a.shape(0) != static_cast<py::ssize_t>(N)) {
        PyErr_Clear();
        throw Exception(name + ": expected " + std::to_string(N) + " numbers");
    }
    std::array<double, N> out{};
    for (std::size_t i = 0; i < N; ++i) {
        out[i] = a.data()[i];
        if (!std::isfinite(out[i]))
            throw Exception(name + ": entry " + std::to_string(i) + " is not finite");
    }
    return out;
}

runtime::Vec3d vec3(const py::handle& obj, const std::string& name);

/// Read-only numpy view of `data` (no copy), kept alive by `owner`.
template <class T>
py::array view(const T* data, std::vector<py::ssize_t> shape, const py::handle& owner) {
    py::array a(py::dtype::of<T>(), std::move(shape), data, owner);
    py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
    return a;
}

template <class T>
py::array view_rows(const std::vector<T>& v, py::ssize_t columns, const py::handle& owner) {
    const auto rows = static_cast<py::ssize_t>(v.size()) / columns;
    if (columns == 1)
        return view(v.data(), {rows}, owner);
    return view(v.data(), {rows, columns}, owner);
}

template <class E>
std::string enum_names(E count_like, std::string_view (*name)(E), int count) {
    (void)count_like;
    std::string s;
    for (int i = 0; i < count; ++i)
        s += (i ? ", " : "") + std::string(name(static_cast<E>(i)));
    return s;
}

/// An enumeration by its scene-file name ("class-constraints"; "class_constraints" too).
template <class E>
E parse_enum(const std::string& what, std::string text, std::string_view (*name)(E), int count) {
    std::replace(text.begin(), text.end(), '_', '-');
    for (int i = 0; i < count; ++i) {
        std::string n(name(static_cast<E>(i)));
        std::replace(n.begin(), n.end(), '_', '-');
        if (n == text)
            return static_cast<E>(i);
    }
    throw Exception(what + ": '" + text + "' is not one of " + enum_names(E{}, name, count));
}

std::string_view integrator_text(Integrator i);
std::string_view filtered_treatment_text(runtime::FilteredTreatmentKind k);
std::string_view implicit_scheme_text(runtime::ImplicitScheme k);
std::string_view implicit_solver_text(runtime::ImplicitSolver k);

template <class T>
const char* type_text() {
    if constexpr (std::is_same_v<T, bool>)
        return "True or False";
    else if constexpr (std::is_same_v<T, std::string>)
        return "a string";
    else if constexpr (std::is_integral_v<T>)
        return "an integer";
    else if constexpr (std::is_floating_point_v<T>)
        return "a number";
    else
        return "a list of node indices";
}

/// kwargs[key] as T, or a stab.Error naming the setting.
template <class T>
T setting(const py::kwargs& kw, const std::string& what, const char* key) {
    try {
        return kw[key].cast<T>();
    } catch (const py::cast_error&) {
        throw Exception(what + ": " + key + " = " + py::repr(kw[key]).cast<std::string>() + ", expected " +
                        type_text<T>());
    }
}

/// os.fspath(obj) as a string: a str or a pathlib.Path.
std::string path_text(const py::handle& obj);

}  // namespace stab::python
