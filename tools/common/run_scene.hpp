#pragma once
/// From a tool's scene to the runtime's: the fixed sets, loads and solver settings.

#include "scene.hpp"
#include "stab/runtime/scene.hpp"

namespace stab::tools {

/// The runtime scene for `scene`. `dt_override` (s, 0: the model's) and `force_dt` pass
/// through; the model's baked fixed mask is always honoured.
runtime::Scene runtime_scene(const Scene& scene);

}  // namespace stab::tools
