// SPDX-License-Identifier: MIT
// The Python module `stab` (docs/python.md): the bake from numpy arrays and the runtime, with
// numpy views of the state.
//
// Why it goes through the tools' common code: a bake from Python is meant to agree with
// stab-prep byte for byte, and a scene file means what it means to stab-run, so the module
// takes its bake defaults and scene parsing from there instead of keeping a second copy.

#include "helpers.hpp"
#include "model.hpp"
#include "simulation.hpp"
#include "stab/config.hpp"
#include "stab/runtime/simulation.hpp"

// helpers.cpp: log sink, input checks, views; model.cpp: meshes, models, the bake;
// simulation.cpp: the runtime.
namespace stab::python {

void define_module(py::module_& m) {
    m.doc() = "stab: modal filtering for explicit FEM of tetrahedral meshes (docs/python.md)";
    m.attr("__version__") = STAB_VERSION;
    install_log_sink();
    py::register_exception<stab::Exception>(m, "Error", PyExc_ValueError);

    py::enum_<runtime::StepStatus>(m, "StepStatus", "Outcome of a step (docs/runtime.md)")
        .value("ok", runtime::StepStatus::ok)
        .value("projection_not_converged", runtime::StepStatus::projection_not_converged)
        .value("projection_failed", runtime::StepStatus::projection_failed)
        .value("non_finite", runtime::StepStatus::non_finite)
        .value("energy_blow_up", runtime::StepStatus::energy_blow_up)
        .value("cut_failed", runtime::StepStatus::cut_failed)
        .def_property_readonly(
            "failed", [](runtime::StepStatus s) { return runtime::is_failure(s); },
            "True for the statuses after which the state can no longer be trusted");

    define_model(m);
    define_runtime(m);
}

}  // namespace stab::python

PYBIND11_MODULE(stab, m) { stab::python::define_module(m); }
