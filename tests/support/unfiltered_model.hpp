// SPDX-License-Identifier: MIT
#pragma once
// Test models with nothing filtered, for tests that set their own step (Scene::force_dt) and
// compare the runtime with a closed form: the bake with the treatment none, its filtered list
// emptied.

#include <algorithm>
#include <cstdint>

#include "stab/bake/bake.hpp"

namespace stab::test {

/// `mesh` baked at `dt` in `material`, every element left unfiltered.
inline stab::Model unfiltered_model(const TetMesh& mesh, const Material& material, double dt = 1e-3) {
    bake::Settings s;
    s.material = material;
    s.dt = dt;
    s.threads = 1;
    s.treatment = Treatment::none;
    stab::Model m = bake::bake(mesh, s);
    m.filtered.clear();
    m.filtered_stiffness.clear();
    std::fill(m.filtered_modes.begin(), m.filtered_modes.end(), std::uint8_t{0});
    return m;
}

/// One tet, corner 3 off the plane of the other three.
inline TetMesh one_tet() {
    TetMesh m;
    m.points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.3, 0.2, 0.9}};
    m.tets = {{0, 1, 2, 3}};
    return m;
}

}  // namespace stab::test
