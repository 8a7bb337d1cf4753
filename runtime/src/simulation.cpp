// SPDX-License-Identifier: MIT
// The facade: Simulation's public API over Simulation::Impl (impl.hpp), whose parts live in
// setup.cpp, force_loop.cpp, integrators.cpp, prescribed_motion.cpp, health.cpp and
// cut_schedule.cpp.

#include "stab/runtime/simulation.hpp"

#include <algorithm>
#include <cmath>
#include <new>
#include <string>

#include "stab/cache/cache.hpp"
#include "stab/core/log.hpp"
#include "stab/core/stability.hpp"

#include "impl.hpp"

namespace stab::runtime {

std::string_view step_status_name(StepStatus s) noexcept {
    switch (s) {
        case StepStatus::ok:
            return "ok";
        case StepStatus::projection_not_converged:
            return "projection_not_converged";
        case StepStatus::projection_failed:
            return "projection_failed";
        case StepStatus::non_finite:
            return "non_finite";
        case StepStatus::energy_blow_up:
            return "energy_blow_up";
        case StepStatus::cut_failed:
            return "cut_failed";
    }
    return "unknown";
}

double stability_radius(Integrator integrator, double damping, double dt) noexcept {
    return stab::stability_radius(integrator, damping, dt);
}

using detail::check_scene;
using detail::check_step;
using detail::finite3;
using detail::path_offset;

Result<double> Simulation::set_dt(double dt) noexcept {
    Impl& s = *m_impl;
    if (!(dt > 0) || !std::isfinite(dt))
        return Error{ErrorCode::invalid_scene, "set_dt: dt must be positive"};
    const double radius = runtime::stability_radius(s.scene.integrator, s.scene.damping, dt);
    if (auto e = check_step(s.model, s.scene, dt); !e.empty() && !s.scene.force_dt)
        return Error{ErrorCode::unstable_step, "set_dt: " + e};
    s.dt = dt;
    s.radius = radius;
    s.backward.inv_diag.clear();  // backward Euler's preconditioner depends on Δt
    s.forces_valid = false;
    s.fourth.start_velocity = true;
    return dt;
}

// ---------------------------------------------------------------------------------------------
// Public API

Simulation::Simulation(std::unique_ptr<Impl> impl) noexcept : m_impl(std::move(impl)) {}
Simulation::Simulation(Simulation&&) noexcept = default;
Simulation& Simulation::operator=(Simulation&&) noexcept = default;
Simulation::~Simulation() = default;

Result<Simulation> Simulation::create(Model model, const Scene& scene) noexcept {
    try {
        if (auto p = stab::check_model(model))
            return Error{ErrorCode::invalid_model, "model: " + describe(*p)};
        if (auto e = check_scene(scene, model.node_count()); !e.empty())
            return Error{ErrorCode::invalid_scene, "scene: " + e};
        auto impl = std::make_unique<Impl>();
        impl->scene = scene;
        impl->dt = scene.dt > 0 ? scene.dt : model.info.dt;
        if (!(impl->dt > 0) || !std::isfinite(impl->dt))
            return Error{ErrorCode::invalid_scene, "scene: dt is 0 and the model records no baked dt"};
        impl->radius = runtime::stability_radius(scene.integrator, scene.damping, impl->dt);
        if (auto e = check_step(model, scene, impl->dt); !e.empty()) {
            if (!scene.force_dt)
                return Error{ErrorCode::unstable_step, e + "; re-bake for this Δt or set force_dt"};
            stab::log(LogLevel::warning, "stab::runtime: " + e + " (forced)");
        }
        impl->model = std::move(model);
        if (auto e = impl->setup(); !e.empty())
            return Error{impl->setup_error, e};
        if (impl->model.info.selection == FilterSelection::certified && !impl->model.fixed.empty()) {
            // The certificate removed the baked fixed nodes from the spectrum: fixing fewer breaks it.
            for (std::size_t i = 0; i < impl->model.fixed.size(); ++i)
                if (impl->model.fixed[i] && !impl->fixed[i]) {
                    const std::string msg = "node " + std::to_string(i) +
                                            " is fixed in the bake, whose certified selection relies on it, "
                                            "but free in the scene";
                    if (!scene.force_dt)
                        return Error{ErrorCode::unstable_step, "scene: " + msg + "; re-bake or set force_dt"};
                    stab::log(LogLevel::warning, "stab::runtime: " + msg + " (forced)");
                    break;
                }
        }
        impl->reset_rotations();
        return Simulation(std::move(impl));
    } catch (const std::bad_alloc&) {
        return Error{ErrorCode::out_of_memory, "out of memory while setting up the simulation"};
    } catch (...) {
        return Error{ErrorCode::invalid_model, "unexpected failure while setting up the simulation"};
    }
}

Result<Simulation> Simulation::load(const std::filesystem::path& path, const Scene& scene) noexcept {
    Result<Model> r = cache::read(path);
    if (!r.ok()) {
        // The runtime's API names one code for every refusal of the file's contents; the
        // loader's own code (which check failed) stays in its message.
        const ErrorCode loaded = r.error().code;
        const ErrorCode code =
            loaded == ErrorCode::io || loaded == ErrorCode::out_of_memory ? loaded : ErrorCode::corrupt_cache;
        try {
            return Error{
                code, r.error().message.empty() ? std::string(error_code_name(loaded)) : r.error().message};
        } catch (...) {
            return Error{ErrorCode::out_of_memory, {}};
        }
    }
    return create(std::move(r).value(), scene);
}

StepStatus Simulation::step() noexcept {
    if (is_failure(m_impl->failure))
        return m_impl->failure;
    if (const StepStatus c = m_impl->scheduled_cuts(); is_failure(c))
        return c;
    return m_impl->do_step();
}

StepStatus Simulation::advance(std::int64_t count) noexcept {
    StepStatus s = StepStatus::ok;
    for (std::int64_t i = 0; i < count; ++i) {
        const StepStatus r = step();
        if (is_failure(r))
            return r;
        if (r != StepStatus::ok)
            s = r;
    }
    return s;
}

const StepStats& Simulation::last_step() const noexcept { return m_impl->last; }
const RunStats& Simulation::totals() const noexcept { return m_impl->totals; }
const Phases& Simulation::phases() const noexcept { return m_impl->phases; }
std::span<const double> Simulation::positions() const noexcept { return m_impl->x; }
std::span<const double> Simulation::velocities() const noexcept { return m_impl->v; }
std::span<const std::uint8_t> Simulation::fixed_mask() const noexcept { return m_impl->fixed; }

bool Simulation::set_positions(std::span<const double> x) noexcept {
    Impl& s = *m_impl;
    if (x.size() != s.x.size())
        return false;
    for (double d : x)
        if (!std::isfinite(d))
            return false;
    std::copy(x.begin(), x.end(), s.x.begin());
    s.rebase_motion();  // fixed nodes continue their path from here
    s.reset_rotations();
    s.treatment->state_changed();
    if (s.selective.mass)
        s.selective.mass->state_changed();
    s.forces_valid = false;
    s.fourth.start_velocity = true;
    s.reset_health();
    s.failure = StepStatus::ok;
    return true;
}

bool Simulation::set_velocities(std::span<const double> v) noexcept {
    Impl& s = *m_impl;
    if (v.size() != s.v.size())
        return false;
    for (double d : v)
        if (!std::isfinite(d))
            return false;
    std::copy(v.begin(), v.end(), s.v.begin());
    s.treatment->state_changed();
    if (s.selective.mass)
        s.selective.mass->state_changed();
    s.fourth.start_velocity = true;
    s.reset_health();
    s.failure = StepStatus::ok;
    return true;
}

bool Simulation::move_fixed_nodes(std::span<const std::int32_t> nodes,
                                  std::span<const double> targets) noexcept {
    Impl& s = *m_impl;
    if (targets.size() != 3 * nodes.size())
        return false;
    for (std::size_t k = 0; k < nodes.size(); ++k) {
        if (nodes[k] < 0 || static_cast<std::size_t>(nodes[k]) >= s.n ||
            !s.fixed[static_cast<std::size_t>(nodes[k])])
            return false;
        for (int a = 0; a < 3; ++a)
            if (!std::isfinite(targets[3 * k + a]))
                return false;
    }
    try {
        for (std::size_t k = 0; k < nodes.size(); ++k) {
            const auto i = static_cast<std::size_t>(nodes[k]);
            std::int32_t j = s.motion.index_of[i];
            if (j < 0) {
                j = static_cast<std::int32_t>(s.motion.nodes.size());
                s.motion.index_of[i] = j;
                s.motion.nodes.push_back(nodes[k]);
                s.motion.path.push_back(-1);
                s.motion.base.insert(s.motion.base.end(), 3, 0.0);
                s.motion.target.insert(s.motion.target.end(), 3, 0.0);
            }
            s.motion.path[static_cast<std::size_t>(j)] = -1;
            for (int a = 0; a < 3; ++a)
                s.motion.base[3 * static_cast<std::size_t>(j) + a] = targets[3 * k + a];
        }
    } catch (...) {
        return false;
    }
    s.phases.prescribed_motion = !s.motion.nodes.empty();
    return true;
}

bool Simulation::internal_forces(std::span<double> out) noexcept {
    Impl& s = *m_impl;
    if (out.size() != s.x.size())
        return false;
    detail::RotationState saved;  // an observer: the next step must not see this force pass
    try {
        s.save_rotations(saved);
    } catch (...) {
        return false;
    }
    s.internal(out.data(), 8);
    s.restore_rotations(saved);
    return true;
}

bool Simulation::element_violation(std::span<double> out) const noexcept {
    const Impl& s = *m_impl;
    if (out.size() != s.model.tet_count())
        return false;
    std::fill(out.begin(), out.end(), 0.0);
    const detail::FastProjection* p = s.treatment->projection();
    if (!p)
        return true;
    std::vector<double> c;
    try {
        c.resize(p->constraint_count());
    } catch (...) {
        return false;
    }
    p->violations(s.x, c);
    for (std::size_t i = 0; i < s.element_constraints.size(); ++i) {
        double w = 0;
        for (std::int32_t k : s.element_constraints[i])
            w = std::max(w, c[static_cast<std::size_t>(k)]);
        out[static_cast<std::size_t>(s.model.filtered[i])] = w;
    }
    return true;
}

Simulation::Energy Simulation::energy() noexcept {
    Impl& s = *m_impl;
    Energy e;
    std::vector<double> scratch;
    detail::RotationState saved;  // an observer: the next step must not see this force pass
    try {
        scratch.resize(3 * s.n);
        s.save_rotations(saved);
    } catch (...) {
        return e;
    }
    e.elastic = s.internal(scratch.data(), s.scene.rotation_iterations);
    e.added_kinetic = s.treatment->added_kinetic_energy(s.v, s.dt, false) +
                      (s.selective.mass ? s.selective.mass->added_kinetic_energy(s.v) : 0.0);
    s.restore_rotations(saved);
    for (std::size_t i = 0; i < s.n; ++i) {
        if (s.inv_mass[i] == 0)
            continue;
        for (int a = 0; a < 3; ++a) {
            e.kinetic += 0.5 * s.mass[i] * s.v[3 * i + a] * s.v[3 * i + a];
            e.potential -= s.mass[i] * s.gravity[static_cast<std::size_t>(a)] * s.x[3 * i + a];
        }
    }
    for (const NodalLoad& l : s.loads)
        for (int a = 0; a < 3; ++a)
            e.potential -= l.force[a] * s.x[3 * static_cast<std::size_t>(l.node) + a];
    return e;
}

double Simulation::dt() const noexcept { return m_impl->dt; }
double Simulation::time() const noexcept { return m_impl->time; }
double Simulation::stability_radius() const noexcept { return m_impl->radius; }
std::size_t Simulation::node_count() const noexcept { return m_impl->n; }
std::size_t Simulation::tet_count() const noexcept { return m_impl->model.tet_count(); }
std::size_t Simulation::constraint_count() const noexcept {
    const auto& m = m_impl->model;
    return m.edge_rest.size() + m.height_rest.size() + m.volume_rest.size() + m.modal_element.size();
}
const Model& Simulation::model() const noexcept { return m_impl->model; }
const Scene& Simulation::scene() const noexcept { return m_impl->scene; }

}  // namespace stab::runtime
