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

/// Read, validate and bake scene.mesh. Warnings go to stab::log. Throws stab::Exception.
Prepared prepare(const Scene& scene, const ProgressSink& progress = {});

}  // namespace stab::tools
