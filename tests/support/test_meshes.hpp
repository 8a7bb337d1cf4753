// SPDX-License-Identifier: MIT
#pragma once
// Meshes several test programs build the same way.

#include <cstddef>
#include <random>

#include "stab/bake/generate.hpp"
#include "stab/bake/validate.hpp"

namespace stab::test {

/// The wedge stack with its outer ring (nodes 10..21, the outer tets that hold the stack)
/// fixed in the mesh's own mask.
inline TetMesh held_wedge_stack() {
    TetMesh mesh = bake::wedge_stack();
    mesh.fixed.assign(mesh.points.size(), 0);
    for (int i = 10; i <= 21; ++i)
        mesh.fixed[static_cast<std::size_t>(i)] = 1;
    return mesh;
}

/// A 3 × 3 × 3 Kuhn cube with every coordinate moved by up to ±0.1 (seeded), reoriented and
/// validated.
inline TetMesh jittered_cube() {
    TetMesh mesh = bake::cube_mesh(3);
    std::mt19937 rng(4);
    std::uniform_real_distribution<double> u(-0.3, 0.3);
    for (auto& p : mesh.points)
        for (auto& c : p)
            c += u(rng) / 3;
    bake::ValidateOptions o;
    o.reorient = true;
    bake::validate(mesh, o);
    return mesh;
}

}  // namespace stab::test
