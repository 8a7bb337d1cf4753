// SPDX-License-Identifier: MIT
#pragma once
/// The offline half every tool shares: read a scene's mesh, validate it, apply the scene's
/// fixed nodes, and bake it with the scene's settings.

#include "scene.hpp"
#include "stab/bake/bake.hpp"
#include "stab/cache/model.hpp"
#include "stab/core/types.hpp"

namespace stab::tools {

struct Prepared {
    TetMesh mesh;  ///< validated (and reoriented if asked), `fixed` from the scene
    cache::Model model;
    bake::Summary summary;
    ElementMeasures measures;
};

/// The bake settings a scene asks for (threads, progress left to the caller).
bake::Settings bake_settings(const Scene& scene);

/// Read scene.mesh, scale it by scene.mesh_scale, validate it and bake it. Warnings go to
/// stab::log, among them a body that its own weight would crush (weight_strain > 1). Throws
/// stab::Exception.
Prepared prepare(const Scene& scene, const ProgressSink& progress = {});

/// The strain the body's own weight puts on it, ρ|g|L/E with L its extent along g: the scale of
/// the static sag of a body hanging from its top (0 without gravity). Far above 1 the body is
/// crushed, its elements invert, and a corotational linear model, which describes small strains
/// and large rotations, diverges there whatever the step (docs/stability.md, "Inverted
/// elements"); a mesh in mm or cm read as metres is the usual cause.
double weight_strain(const TetMesh& mesh, const Material& material, const Vec3d& gravity);

}  // namespace stab::tools
