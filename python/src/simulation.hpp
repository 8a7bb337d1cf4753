// SPDX-License-Identifier: MIT
#pragma once
// The runtime's bindings (simulation.cpp): Simulation, its statistics and cut reports.

#include "helpers.hpp"

namespace stab::python {

/// PhaseTimes, StepStats, RunStats, Energy, CutReport and Simulation.
void define_runtime(py::module_& m);

}  // namespace stab::python
