// SPDX-License-Identifier: MIT
#pragma once
// The module's mesh and model types (docs/python.md): a mesh as read from a file, and a baked
// model with what its bake found. The simulation bindings take a Model, so it is shared.

#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "helpers.hpp"
#include "stab/bake/bake.hpp"
#include "stab/core/model.hpp"
#include "stab/core/types.hpp"

namespace stab::python {

struct Mesh {
    py::array points, tets, fixed;
    std::string source;
};

struct Model {
    stab::Model model;
    std::optional<bake::Summary> summary;
    ElementMeasures measures;
    std::vector<double> dt_crit;

    explicit Model(stab::Model m) : model(std::move(m)) {
        // c/√ω²e as in the classified mesh's `dt_crit` (docs/mesh-formats.md)
        const double c = model.info.stability_radius;
        dt_crit.resize(model.omega2.size());
        for (std::size_t e = 0; e < dt_crit.size(); ++e)
            dt_crit[e] = model.omega2[e] > 0 ? c / std::sqrt(model.omega2[e])
                                             : std::numeric_limits<double>::infinity();
    }
};

/// Mesh, Model, read_mesh, load_model, bake, bake_scene and the names of the codes.
void define_model(py::module_& m);

}  // namespace stab::python
