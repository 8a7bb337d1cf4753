#include "run_scene.hpp"

namespace stab::tools {

runtime::Scene runtime_scene(const Scene& s) {
    runtime::Scene r;
    r.integrator = s.integrator;
    r.dt = s.dt;
    r.damping = s.damping;
    r.gravity = s.gravity;
    r.initial_velocity = s.initial_velocity;
    r.corotational = s.corotational;
    r.projection.tolerance = s.projection_tolerance;
    r.implicit.scheme = s.implicit_scheme;
    r.implicit.solver = s.implicit_solver;
    r.projection.max_iterations = s.projection_iterations;
    r.threads = s.threads;
    runtime::Path path;
    path.velocity = s.fixed_velocity;
    auto add = [&](runtime::FixedSet f) {
        f.path = path;
        r.fixed.push_back(std::move(f));
    };
    // The model's mask holds what stab-prep baked (scene sets and the mesh's own `fixed` array).
    add({.selection = runtime::Selection::model_mask});
    if (s.fixed_box) {
        const auto& b = *s.fixed_box;
        add({.selection = runtime::Selection::box, .a = {b[0], b[1], b[2]}, .b = {b[3], b[4], b[5]}});
    }
    if (s.fixed_plane) {
        const auto& p = *s.fixed_plane;
        add({.selection = runtime::Selection::half_space, .a = {p[0], p[1], p[2]}, .b = {p[3], p[4], p[5]}});
    }
    if (!s.fixed_nodes.empty()) add({.selection = runtime::Selection::nodes, .nodes = s.fixed_nodes});
    for (const auto& l : s.loads) r.loads.push_back({l.node, l.force});
    return r;
}

}  // namespace stab::tools
