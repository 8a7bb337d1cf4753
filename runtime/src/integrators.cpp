// SPDX-License-Identifier: MIT
// The integrators: one step of symplectic Euler (kick, drift), Störmer–Verlet (half kick,
// drift, force pass, half kick), the fourth-order scheme (Störmer–Verlet with the
// modified-equation correction, docs/accuracy.md) and linearly implicit backward Euler, with
// selective mass scaling's kick and the filtered treatment's hooks (treatment.hpp) in between.
// Impl::do_step is the one place that orders them.

#include "impl.hpp"

#include <algorithm>
#include <cmath>

#include "stab/element/element.hpp"

#include "element_store.hpp"
#include "pcg.hpp"

namespace stab::runtime {

using detail::Clock;
using detail::finite3;
using detail::seconds_since;

// The modified-equation correction of central differences: the exact step of ü = −Au + b
// satisfies δ²u = Δt² ü + (Δt⁴/12) u⁽⁴⁾ + O(Δt⁶) with u⁽⁴⁾ = −A ü, so kicking with
// â = ü − (Δt²/12) A ü makes the scheme fourth order (docs/accuracy.md). With the implicit
// treatment the kick's mass is M̃ = M + σΔt²ΔK_rot, so ü is M̃⁻¹r and the correction force
// −(Δt²/12) K M̃⁻¹ r: then the step reads M̃ δ²u = Δt²(r − (Δt²/12) K M̃⁻¹ r), symmetric in
// M̃^(-1/2) K M̃^(-1/2) and stable while λmax(M̃⁻¹K) Δt² ≤ 12.
void Simulation::Impl::fourth_order_correction(detail::StepState& state, detail::ProjectionReport& rep) {
    fourth.corr.resize(3 * n);
    fourth.work.resize(3 * n);
    for (std::size_t i = 0; i < n; ++i) {
        const double w = inv_mass[i];
        for (int a = 0; a < 3; ++a)
            fourth.work[3 * i + a] = w == 0 ? 0.0 : w * f[3 * i + a] + gravity[a];
    }
    if (!treatment->solve_added_mass(state, fourth.work, rep)) {
        rep.converged = false;
        std::fill(fourth.corr.begin(), fourth.corr.end(), 0.0);
        return;
    }
    stiffness_product(fourth.work.data(), fourth.corr.data());
    const double c = -dt * dt / 12.0;
    for (std::size_t i = 0; i < n; ++i) {
        const double w = inv_mass[i];
        for (int a = 0; a < 3; ++a)
            fourth.corr[3 * i + a] *= c * w;
    }
}

// The scheme's positions satisfy M̃ δ²x = Δt²(…) from x₀ and x₁, so x₁ must be right to O(Δt⁵):
// x₁ = x₀ + Δt v₀ + ½Δt² â₀ + (Δt³/6) ȧ₀ with ȧ₀ = −M⁻¹K v₀ (the ½Δt²â₀ term already holds the
// Δt⁴ one). Without the Δt³ term the start alone makes the run second order. The stored velocity
// after a step is the scheme's (vₙ₋½ + ½Δt âₙ), which the next step continues exactly.
void Simulation::Impl::start_correction() {
    fourth.work.resize(3 * n);
    stiffness_product(v.data(), fourth.work.data());
    const double c = -dt * dt / 6.0;
    for (std::size_t i = 0; i < n; ++i) {
        const double w = inv_mass[i];
        if (w == 0)
            continue;
        for (int a = 0; a < 3; ++a)
            v[3 * i + a] += c * w * fourth.work[3 * i + a];
    }
}

void Simulation::Impl::damp() {
    const double d = std::exp(-0.5 * dt * scene.damping);
    for (std::size_t i = 0; i < n; ++i)
        if (inv_mass[i] != 0)
            for (int a = 0; a < 3; ++a)
                v[3 * i + a] *= d;
}

// v ← v + h (M⁻¹f + g − α v) on free nodes; the fourth-order integrator adds its correction and
// leaves damping to damp().
void Simulation::Impl::kick(double h) {
    const bool fourth_order = scene.integrator == Integrator::fourth_order;
    if (fourth_order) {
        for (std::size_t i = 0; i < n; ++i) {
            const double w = inv_mass[i];
            if (w == 0)
                continue;
            for (int a = 0; a < 3; ++a)
                v[3 * i + a] += h * (w * f[3 * i + a] + gravity[a] + fourth.corr[3 * i + a]);
        }
        return;
    }
    const double keep = 1.0 - h * scene.damping;
    const double g0 = h * gravity[0], g1 = h * gravity[1], g2 = h * gravity[2];
    // (Selective mass scaling adds its correction after this loop: selective_kick.)
    for (std::size_t i = 0; i < n; ++i) {
        const double w = inv_mass[i];
        if (w == 0)
            continue;
        const double hw = h * w;
        v[3 * i] = keep * v[3 * i] + hw * f[3 * i] + g0;
        v[3 * i + 1] = keep * v[3 * i + 1] + hw * f[3 * i + 1] + g1;
        v[3 * i + 2] = keep * v[3 * i + 2] + hw * f[3 * i + 2] + g2;
    }
}

// kick() added h (M⁻¹f + g); on the nodes that selective mass scaling couples, the kick is
// h a with (M + Λ) a = f + M g instead. Störmer–Verlet's two half kicks around one force pass
// share one solve.
void Simulation::Impl::selective_kick(double h, detail::ProjectionReport& rep) {
    if (!selective.mass)
        return;
    if (selective.pass != force_passes) {
        int iterations = 0;
        if (!selective.mass->solve(f, gravity, iterations))
            rep.converged = false;
        rep.iterations += iterations;
        selective.pass = force_passes;
    }
    // Only the coupled nodes: everywhere else the lumped kick is already the right one.
    const auto nodes = selective.mass->nodes();
    const auto acc = selective.mass->acceleration();
    for (std::size_t k = 0; k < nodes.size(); ++k) {
        const auto i = static_cast<std::size_t>(nodes[k]);
        const double w = inv_mass[i];
        for (int a = 0; a < 3; ++a)
            v[3 * i + a] += h * (acc[3 * k + a] - (w * f[3 * i + a] + gravity[a]));
    }
}

// Backward Euler's Jacobi preconditioner: (1 + αΔt) mᵢ + Δt² kᵢ per free node, with kᵢ a third
// of the trace of node i's diagonal 3×3 block of K. The trace does not change under rotation
// (tr R B Rᵀ = tr B), so the rest-frame value serves every step; it is remade after a cut or
// a change of Δt.
void Simulation::Impl::backward_euler_diagonal() {
    std::vector<double> k(n, 0.0);
    std::vector<std::int64_t> slot(model.tet_count(), -1);
    for (std::size_t i = 0; i < model.filtered.size(); ++i)
        slot[static_cast<std::size_t>(model.filtered[i])] = static_cast<std::int64_t>(i);
    const Material& mat = model.info.material;
    for (std::size_t e = 0; e < model.tet_count(); ++e) {
        element::Mat12 ke;
        if (slot[e] >= 0) {
            for (int r = 0; r < 12; ++r)
                for (int c = 0; c < 12; ++c)
                    ke(r, c) = filtered.stiffness[144 * static_cast<std::size_t>(slot[e]) +
                                                  static_cast<std::size_t>(12 * r + c)];
        } else {
            ke = element::stiffness(detail::rest_corners(model, e), mat);
        }
        for (int j = 0; j < 4; ++j)
            k[static_cast<std::size_t>(model.tets[4 * e + static_cast<std::size_t>(j)])] +=
                (ke(3 * j, 3 * j) + ke(3 * j + 1, 3 * j + 1) + ke(3 * j + 2, 3 * j + 2)) / 3.0;
    }
    const double s1 = 1.0 + dt * scene.damping, h2 = dt * dt;
    backward.inv_diag.assign(3 * n, 0.0);
    for (std::size_t i = 0; i < n; ++i)
        if (inv_mass[i] != 0)
            for (int a = 0; a < 3; ++a)
                backward.inv_diag[3 * i + a] = 1.0 / (s1 * mass[i] + h2 * k[i]);
    backward.dv.assign(3 * n, 0.0);
    backward.diag_cuts = cutting.reports.size();
}

// One Newton step of implicit Euler, M(v⁺ − v) = Δt (f(x⁺) − αMv⁺ + Mg), x⁺ = x + Δt v⁺, with
// f(x⁺) ≈ f(x) − Δt K_rot v⁺ on the tangent of the force pass just made (its rotations held):
//     (M(1 + αΔt) + Δt²K_rot) Δv = Δt (f − Δt K_rot v − αMv + Mg),   v⁺ = v + Δv.
// Moving supports already carry their prescribed velocity in v; Δv is 0 on every fixed node.
void Simulation::Impl::backward_euler_kick(detail::ProjectionReport& rep) {
    if (backward.diag_cuts != cutting.reports.size() || backward.inv_diag.size() != 3 * n)
        backward_euler_diagonal();
    const double h = dt, s1 = 1.0 + h * scene.damping, h2 = h * h;
    backward.rhs.resize(3 * n);
    backward.product.resize(3 * n);
    stiffness_product(v.data(), backward.product.data());
    for (std::size_t i = 0; i < n; ++i)
        for (int a = 0; a < 3; ++a) {
            const std::size_t j = 3 * i + static_cast<std::size_t>(a);
            if (inv_mass[i] == 0) {
                backward.rhs[j] = 0;
                backward.dv[j] = 0;
                continue;
            }
            backward.rhs[j] =
                h * (f[j] - h * backward.product[j] - scene.damping * mass[i] * v[j] + mass[i] * gravity[a]);
        }
    const auto apply = [&](const double* p, double* q) {
        stiffness_product(p, q);
        for (std::size_t i = 0; i < n; ++i)
            for (std::size_t a = 0; a < 3; ++a)
                q[3 * i + a] = s1 * mass[i] * p[3 * i + a] + h2 * q[3 * i + a];
    };
    const detail::PcgResult r =
        detail::pcg(apply, backward.inv_diag, backward.rhs, backward.dv, scene.backward_euler.cg_tolerance,
                    scene.backward_euler.cg_max_iterations, backward.work);
    rep.iterations += r.iterations;
    if (!r.converged)
        rep.converged = false;
    for (std::size_t j = 0; j < 3 * n; ++j)
        v[j] += backward.dv[j];
}

StepStatus Simulation::Impl::do_step() {
    const auto t0 = Clock::now();
    StepStats st;
    detail::ProjectionReport rep;
    detail::StepState state{x, v, mass, inv_mass, &filtered, dt};
    const bool fourth_order = scene.integrator == Integrator::fourth_order;
    const bool verlet = scene.integrator == Integrator::stormer_verlet || fourth_order;
    const bool implicit_euler = scene.integrator == Integrator::backward_euler;

    auto tp = Clock::now();
    treatment->before_kick(state);
    st.times.treatment += seconds_since(tp);

    tp = Clock::now();
    if (!verlet || !forces_valid) {
        forces();
        if (fourth_order)
            fourth_order_correction(state, rep);
    }
    st.times.forces += seconds_since(tp);
    const double elastic_n = elastic;

    tp = Clock::now();
    if (fourth_order) {
        damp();
        if (fourth.start_velocity)
            start_correction();
        fourth.start_velocity = false;
    }
    if (implicit_euler) {
        if (!motion.nodes.empty())
            prescribe(time + dt);
        backward_euler_kick(rep);
    } else {
        kick(verlet ? 0.5 * dt : dt);
        selective_kick(verlet ? 0.5 * dt : dt, rep);
        if (!motion.nodes.empty())
            prescribe(time + dt);
    }
    st.times.integrate += seconds_since(tp);

    tp = Clock::now();
    treatment->after_kick(state, rep);
    st.times.treatment += seconds_since(tp);

    tp = Clock::now();
    for (std::size_t j = 0; j < 3 * n; ++j)
        x[j] += dt * v[j];
    if (!motion.nodes.empty())
        finish_prescribed();
    st.times.integrate += seconds_since(tp);

    tp = Clock::now();
    treatment->after_drift(state, rep);
    st.times.treatment += seconds_since(tp);

    if (verlet) {
        tp = Clock::now();
        forces();
        if (fourth_order)
            fourth_order_correction(state, rep);
        st.times.forces += seconds_since(tp);
        tp = Clock::now();
        kick(0.5 * dt);
        selective_kick(0.5 * dt, rep);
        if (fourth_order)
            damp();
        st.times.integrate += seconds_since(tp);
    } else {
        forces_valid = false;
    }
    time += dt;

    tp = Clock::now();
    const StepStatus status = assess(st, rep, elastic_n);
    st.times.health = seconds_since(tp);
    st.status = status;
    st.times.total = seconds_since(t0);
    record(st, rep);
    return status;
}

}  // namespace stab::runtime
