// SPDX-License-Identifier: MIT
// Cut scheduling and the cut API (docs/cutting.md; the cut itself is in cut.cpp): a cut
// changes the model, the element blocks and the masses in place, then the treatment is rebuilt
// and the step's caches (forces, the fourth-order start, the health reference) are reset.

#include "impl.hpp"

#include <algorithm>
#include <string>

#include "stab/core/log.hpp"

namespace stab::runtime {

using detail::Clock;
using detail::finite3;
using detail::seconds_since;

Result<CutReport> Simulation::Impl::cut(const detail::CutSurface& surface) noexcept {
    if (selective.mass)
        return Error{ErrorCode::invalid_scene,
                     "cut: a simulation with selective mass scaling cannot be cut (its "
                     "added mass is attached to the uncut elements)"};
    try {
        if (!cutting.state)
            cutting.state = std::make_unique<detail::CutState>(model, blocks);
        // The clamp limit the model was filtered against, certified at this Δt.
        double limit = (model.info.safety * radius / dt) * (model.info.safety * radius / dt);
        if (model.info.omega2_limit > 0)
            limit = std::min(limit, model.info.omega2_limit);
        CutReport r;
        detail::SimulationState state{model,
                                      x,
                                      v,
                                      f,
                                      mass,
                                      inv_mass,
                                      fixed,
                                      motion.index_of,
                                      motion.nodes,
                                      motion.path,
                                      motion.base,
                                      motion.target,
                                      motion.velocity,
                                      blocks,
                                      filtered};
        const double* inv_mass_before = inv_mass.data();
        bool rebuild = detail::apply_cut(*cutting.state, state, surface, scene.cut, limit, r);
        n = model.node_count();
        const auto t0 = Clock::now();
        // The treatment keeps views of the masses: rebuild it when they moved, too, and the
        // implicit one, which factorises M + Δt²ΔK with the masses the cut changed.
        if (rebuild || inv_mass.data() != inv_mass_before || phases.implicit) {
            if (auto e = build_treatment(); !e.empty()) {
                failure = StepStatus::cut_failed;
                return Error{ErrorCode::solver, "cut: " + e};
            }
            r.treatment_rebuilt = true;
        }
        partition_blocks();
        phases.matrix_free_forces = blocks.block_count > 0;
        phases.filtered_forces = filtered.count > 0;
        phases.prescribed_motion = !motion.nodes.empty();
        r.constraints = model.edge_rest.size() + model.height_rest.size() + model.volume_rest.size();
        r.seconds_treatment = seconds_since(t0);
        forces_valid = false;
        fourth.start_velocity = true;
        reset_health();  // masses and elastic energy changed: restart the health reference
        cutting.reports.push_back(r);
        return r;
    } catch (const std::bad_alloc&) {
        failure = StepStatus::cut_failed;
        return Error{ErrorCode::out_of_memory, "out of memory while cutting"};
    } catch (const std::exception& e) {
        failure = StepStatus::cut_failed;
        return Error{ErrorCode::invalid_model, std::string("cut: ") + e.what()};
    }
}

namespace {
detail::CutSurface plane_surface(const CutPlane& p) {
    detail::CutSurface s;
    s.kind = p.bounded ? detail::CutSurface::Kind::bounded_plane : detail::CutSurface::Kind::plane;
    s.normal = p.normal;
    s.offset = p.offset;
    s.box_min = p.box_min;
    s.box_max = p.box_max;
    return s;
}
// False for a degenerate triangle (zero or non-finite area).
bool triangle_surface(const CutTriangle& t, detail::CutSurface& s) {
    s.kind = detail::CutSurface::Kind::triangle;
    s.triangle = {t.a, t.b, t.c};
    const Vec3d u{t.b[0] - t.a[0], t.b[1] - t.a[1], t.b[2] - t.a[2]},
        w{t.c[0] - t.a[0], t.c[1] - t.a[1], t.c[2] - t.a[2]};
    s.normal = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    const double area2 = s.normal[0] * s.normal[0] + s.normal[1] * s.normal[1] + s.normal[2] * s.normal[2];
    const double scale = u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    return std::isfinite(area2) && area2 > 1e-24 * scale * scale;
}
}  // namespace

// Cuts due before the middle of the coming step.
StepStatus Simulation::Impl::scheduled_cuts() noexcept {
    const double due = time + 0.5 * dt;
    auto fail = [&](const Error& e) {
        stab::log(LogLevel::error,
                  "stab::runtime: scheduled cut at t = " + std::to_string(time) + " s failed: " + e.message);
        failure = StepStatus::cut_failed;
        return failure;
    };
    for (; cutting.next_plane < scene.cuts.size() && scene.cuts[cutting.next_plane].time <= due;
         ++cutting.next_plane)
        if (auto r = cut(plane_surface(scene.cuts[cutting.next_plane].plane)); !r.ok())
            return fail(r.error());
    for (; cutting.next_blade < scene.blade.size() && scene.blade[cutting.next_blade].time <= due;
         ++cutting.next_blade) {
        const BladeSample& p = scene.blade[cutting.next_blade - 1];
        const BladeSample& q = scene.blade[cutting.next_blade];
        for (const CutTriangle& t : {CutTriangle{p.a, p.b, q.b}, CutTriangle{p.a, q.b, q.a}}) {
            detail::CutSurface s;
            if (!triangle_surface(t, s))
                continue;  // the blade did not sweep there
            if (auto r = cut(s); !r.ok())
                return fail(r.error());
        }
    }
    return StepStatus::ok;
}

Result<CutReport> Simulation::cut(const CutPlane& plane) noexcept {
    if (is_failure(m_impl->failure))
        return Error{ErrorCode::invalid_scene, "the simulation has failed; no cut"};
    if (!finite3(plane.normal) || !std::isfinite(plane.offset) || plane.normal == Vec3d{0, 0, 0})
        return Error{ErrorCode::invalid_scene,
                     "cut: the plane needs a finite, non-zero normal and a finite offset"};
    return m_impl->cut(plane_surface(plane));
}

Result<CutReport> Simulation::cut(const CutTriangle& triangle) noexcept {
    if (is_failure(m_impl->failure))
        return Error{ErrorCode::invalid_scene, "the simulation has failed; no cut"};
    detail::CutSurface s;
    if (!finite3(triangle.a) || !finite3(triangle.b) || !finite3(triangle.c) ||
        !triangle_surface(triangle, s))
        return Error{ErrorCode::invalid_scene, "cut: the blade triangle is degenerate or not finite"};
    return m_impl->cut(s);
}

std::span<const CutReport> Simulation::cut_reports() const noexcept { return m_impl->cutting.reports; }

StepStatus Simulation::make_due_cuts() noexcept {
    if (is_failure(m_impl->failure))
        return m_impl->failure;
    return m_impl->scheduled_cuts();
}

}  // namespace stab::runtime
