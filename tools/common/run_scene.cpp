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
    r.implicit.cg_tolerance = s.implicit_cg_tolerance;
    r.implicit.cg_max_iterations = s.implicit_cg_iterations;
    r.projection.max_iterations = s.projection_iterations;
    r.threads = s.threads;
    runtime::Path path;
    path.velocity = s.fixed_velocity;
    auto add = [&](runtime::FixedSet f) {
        f.path = path;
        r.fixed.push_back(std::move(f));
    };
    // The model's mask holds what stab-prep baked (scene sets and the mesh's own `fixed` array).
    auto set = [](runtime::Selection sel) {
        runtime::FixedSet f;
        f.selection = sel;
        return f;
    };
    add(set(runtime::Selection::model_mask));
    if (s.fixed_box) {
        const auto& b = *s.fixed_box;
        auto f = set(runtime::Selection::box);
        f.a = {b[0], b[1], b[2]};
        f.b = {b[3], b[4], b[5]};
        add(f);
    }
    if (s.fixed_plane) {
        const auto& p = *s.fixed_plane;
        auto f = set(runtime::Selection::half_space);
        f.a = {p[0], p[1], p[2]};
        f.b = {p[3], p[4], p[5]};
        add(f);
    }
    if (!s.fixed_nodes.empty()) {
        auto f = set(runtime::Selection::nodes);
        f.nodes = s.fixed_nodes;
        add(f);
    }
    for (const auto& l : s.loads) r.loads.push_back({l.node, l.force});
    for (const auto& c : s.cuts) {
        runtime::ScheduledCut sc;
        sc.time = c.time;
        sc.plane.normal = {c.plane[0], c.plane[1], c.plane[2]};
        sc.plane.offset = c.plane[3];
        sc.plane.bounded = c.bounded;
        sc.plane.box_min = {c.box[0], c.box[1], c.box[2]};
        sc.plane.box_max = {c.box[3], c.box[4], c.box[5]};
        r.cuts.push_back(sc);
    }
    for (const auto& b : s.blade)
        r.blade.push_back({b.time, {b.segment[0], b.segment[1], b.segment[2]}, {b.segment[3], b.segment[4], b.segment[5]}});
    r.cut.snap = s.cut_snap;
    return r;
}

}  // namespace stab::tools
