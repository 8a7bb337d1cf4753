// SPDX-License-Identifier: MIT
// Health (Impl::assess, Impl::record): after each step, finiteness of the state and, every
// check_interval steps, the energy against its bound, factor · (E0 + work) + floor, where E0 is
// the energy at the first step after a reset and `work` what the loads and the moving supports
// could have put in since (|power| summed, so that the bound never undercuts a physical run).

#include "impl.hpp"

#include <algorithm>
#include <string>

#include "stab/core/log.hpp"

namespace stab::runtime {

StepStatus Simulation::Impl::assess(StepStats& st, const detail::ProjectionReport& rep, double elastic_n) {
    double ke = 0, nan_probe = 0;
    Vec3d momentum{0, 0, 0};
    for (std::size_t i = 0; i < n; ++i) {
        const double m = inv_mass[i] > 0 ? mass[i] : 0.0;
        const double v0 = v[3 * i], v1 = v[3 * i + 1], v2 = v[3 * i + 2];
        ke += m * (v0 * v0 + v1 * v1 + v2 * v2);
        momentum[0] += m * v0;
        momentum[1] += m * v1;
        momentum[2] += m * v2;
        nan_probe += 0.0 * (x[3 * i] + x[3 * i + 1] + x[3 * i + 2]);
    }
    ke *= 0.5;
    const double ke_added = treatment->added_kinetic_energy(v, dt, true) +
                            (selective.mass ? selective.mass->added_kinetic_energy(v) : 0.0);
    double power = std::abs(gravity[0] * momentum[0] + gravity[1] * momentum[1] + gravity[2] * momentum[2]);
    for (const NodalLoad& l : loads) {
        const auto i = 3 * static_cast<std::size_t>(l.node);
        power += std::abs(l.force[0] * v[i] + l.force[1] * v[i + 1] + l.force[2] * v[i + 2]);
    }
    // Supports: their force times their velocity, this step's and the last one's (with
    // symplectic Euler the force a support's move causes shows only at the next force pass).
    motion.velocity.resize(3 * motion.nodes.size(), 0.0);
    for (std::size_t k = 0; k < motion.nodes.size(); ++k) {
        const auto i = 3 * static_cast<std::size_t>(motion.nodes[k]);
        double* vp = &motion.velocity[3 * k];
        power += std::abs(f[i] * v[i] + f[i + 1] * v[i + 1] + f[i + 2] * v[i + 2]) +
                 std::abs(f[i] * vp[0] + f[i + 1] * vp[1] + f[i + 2] * vp[2]);
        for (int a = 0; a < 3; ++a)
            vp[a] = v[i + static_cast<std::size_t>(a)];
    }
    health.work += dt * power;
    if (!health.reference) {
        health.energy0 = ke + ke_added + elastic_n;
        health.reference = true;
    }
    st.kinetic_energy = ke;
    st.added_kinetic_energy = ke_added;
    st.elastic_energy = elastic_n;
    st.energy_bound = scene.health.energy_factor * (health.energy0 + health.work) + scene.health.energy_floor;
    st.projection_iterations = rep.iterations;
    st.projection_factorizations = rep.factorizations;
    st.projection_converged = rep.converged;
    st.max_violation = rep.max_violation;

    StepStatus status = StepStatus::ok;
    if (!std::isfinite(ke + ke_added + nan_probe + elastic_n))
        status = StepStatus::non_finite;
    else if (rep.failed)
        status = StepStatus::projection_failed;
    else if ((totals.steps + 1) % scene.health.check_interval == 0 &&
             ke + ke_added + elastic_n > st.energy_bound)
        status = StepStatus::energy_blow_up;
    else if (!rep.converged)
        status = StepStatus::projection_not_converged;

    return status;
}

void Simulation::Impl::record(const StepStats& st, const detail::ProjectionReport& rep) {
    last = st;
    ++totals.steps;
    totals.projection_iterations += rep.iterations;
    totals.projection_factorizations += rep.factorizations;
    if (!rep.converged)
        ++totals.projection_not_converged;
    totals.max_violation = std::max(totals.max_violation, rep.max_violation);
    totals.times.forces += st.times.forces;
    totals.times.integrate += st.times.integrate;
    totals.times.treatment += st.times.treatment;
    totals.times.health += st.times.health;
    totals.times.total += st.times.total;
    if (is_failure(st.status)) {
        failure = st.status;
        stab::log(LogLevel::warning, "stab::runtime: step " + std::to_string(totals.steps) +
                                         " at t = " + std::to_string(time) +
                                         " s: " + std::string(step_status_name(st.status)));
    }
}

void Simulation::Impl::reset_health() {
    health.reference = false;
    health.work = 0;
}

}  // namespace stab::runtime
