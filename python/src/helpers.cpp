// SPDX-License-Identifier: MIT
#include "helpers.hpp"

#include <mutex>

#include "stab/core/log.hpp"

namespace stab::python {
namespace {

std::mutex g_log_mutex;
std::vector<std::string> g_log_queue;

}  // namespace

void install_log_sink() {
    set_log_sink([](LogLevel level, std::string_view message) {
        if (level != LogLevel::warning && level != LogLevel::error)
            return;
        std::lock_guard lock(g_log_mutex);
        if (g_log_queue.size() < 100)
            g_log_queue.emplace_back(message);
    });
}

void flush_warnings() {
    std::vector<std::string> messages;
    {
        std::lock_guard lock(g_log_mutex);
        messages.swap(g_log_queue);
    }
    for (const auto& m : messages)
        if (PyErr_WarnEx(PyExc_UserWarning, m.c_str(), 1) != 0)
            throw py::error_already_set();
}

py::array as_array(const py::handle& obj) {
    if (py::isinstance<py::array>(obj))
        return py::reinterpret_borrow<py::array>(obj);
    return py::module_::import("numpy").attr("asarray")(obj).cast<py::array>();
}

std::string shape_text(const py::array& a) {
    std::string s = "(";
    for (py::ssize_t i = 0; i < a.ndim(); ++i)
        s += (i ? ", " : "") + std::to_string(a.shape(i));
    return s + (a.ndim() == 1 ? ",)" : ")");
}

std::string dtype_text(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

std::vector<double> vec3_rows(const py::handle& obj, const char* name, std::optional<py::ssize_t> rows) {
    const auto a = as_array(obj);
    if (a.dtype().kind() != 'f' || a.itemsize() != 8)
        throw Exception(std::string(name) + ": dtype " + dtype_text(a) + ", expected float64");
    if (a.ndim() != 2 || a.shape(1) != 3 || (rows ? a.shape(0) != *rows : a.shape(0) == 0))
        throw Exception(std::string(name) + ": shape " + shape_text(a) + ", expected (" +
                        (rows ? std::to_string(*rows) : std::string("n > 0")) + ", 3)");
    const auto c = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
    if (!c)
        throw py::error_already_set();
    std::vector<double> out(c.data(), c.data() + c.size());
    for (std::size_t i = 0; i < out.size(); ++i)
        if (!std::isfinite(out[i]))
            throw Exception(std::string(name) + ": row " + std::to_string(i / 3) + " is not finite (" +
                            std::to_string(out[i]) + ")");
    return out;
}

std::vector<std::array<std::int32_t, 4>> tet_rows(const py::handle& obj, std::size_t nodes) {
    const auto a = as_array(obj);
    if (a.dtype().kind() != 'i' || (a.itemsize() != 4 && a.itemsize() != 8))
        throw Exception("tets: dtype " + dtype_text(a) + ", expected int32 or int64");
    if (a.ndim() != 2 || a.shape(1) != 4 || a.shape(0) == 0)
        throw Exception("tets: shape " + shape_text(a) + ", expected (m > 0, 4)");
    const auto c = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
    if (!c)
        throw py::error_already_set();
    std::vector<std::array<std::int32_t, 4>> out(static_cast<std::size_t>(a.shape(0)));
    for (std::size_t e = 0; e < out.size(); ++e)
        for (std::size_t k = 0; k < 4; ++k) {
            const auto v = c.data()[4 * e + k];
            if (v < 0 || static_cast<std::uint64_t>(v) >= nodes)
                throw Exception("tets: row " + std::to_string(e) + " refers to node " + std::to_string(v) +
                                ", but points has " + std::to_string(nodes) + " rows");
            out[e][k] = static_cast<std::int32_t>(v);
        }
    return out;
}

std::vector<std::uint8_t> node_mask(const py::handle& obj, std::size_t nodes) {
    const auto a = as_array(obj);
    const char kind = a.dtype().kind();
    if (!(kind == 'b' || (kind == 'u' && a.itemsize() == 1)))
        throw Exception("fixed: dtype " + dtype_text(a) + ", expected a bool (or uint8) mask of the nodes");
    if (a.ndim() != 1 || static_cast<std::size_t>(a.shape(0)) != nodes)
        throw Exception("fixed: shape " + shape_text(a) + ", expected (" + std::to_string(nodes) + ",)");
    const auto c = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(a);
    if (!c)
        throw py::error_already_set();
    std::vector<std::uint8_t> out(c.data(), c.data() + c.size());
    for (std::size_t i = 0; i < out.size(); ++i)
        if (out[i] > 1)
            throw Exception("fixed: entry " + std::to_string(i) + " is " + std::to_string(out[i]) +
                            ", expected 0 or 1");
    return out;
}

runtime::Vec3d vec3(const py::handle& obj, const std::string& name) { return fixed_values<3>(obj, name); }

std::string_view integrator_text(Integrator i) {
    switch (i) {
        case Integrator::symplectic_euler:
            return "symplectic-euler";
        case Integrator::stormer_verlet:
            return "stormer-verlet";
        case Integrator::fourth_order:
            return "fourth-order";
        case Integrator::backward_euler:
            return "backward-euler";
    }
    return "unknown";
}

std::string_view filtered_treatment_text(runtime::FilteredTreatmentKind k) {
    switch (k) {
        case runtime::FilteredTreatmentKind::baked:
            return "baked";
        case runtime::FilteredTreatmentKind::rigid_projection:
            return "rigid-projection";
        case runtime::FilteredTreatmentKind::none:
            return "none";
        case runtime::FilteredTreatmentKind::implicit:
            return "implicit";
    }
    return "unknown";
}

std::string_view implicit_scheme_text(runtime::ImplicitScheme k) {
    switch (k) {
        case runtime::ImplicitScheme::automatic:
            return "automatic";
        case runtime::ImplicitScheme::midpoint:
            return "midpoint";
        case runtime::ImplicitScheme::trapezoidal:
            return "trapezoidal";
        case runtime::ImplicitScheme::backward:
            return "backward";
        case runtime::ImplicitScheme::damped:
            return "damped";
    }
    return "unknown";
}

std::string_view implicit_solver_text(runtime::ImplicitSolver k) {
    switch (k) {
        case runtime::ImplicitSolver::automatic:
            return "automatic";
        case runtime::ImplicitSolver::cholmod:
            return "cholmod";
        case runtime::ImplicitSolver::cg:
            return "cg";
    }
    return "unknown";
}

std::string path_text(const py::handle& obj) {
    return py::str(py::module_::import("os").attr("fspath")(obj)).cast<std::string>();
}
}  // namespace stab::python
