// SPDX-License-Identifier: MIT
// The energy bound the stability suite asserts, checked where it is exact: one linear mode run
// by the runtime. For a mode of frequency ω stepped at ωΔt = s·c (c = 2), started at its rest
// position with a velocity, the energy ½v² + ½ω²x² oscillates up to
//   symplectic Euler: 1/(1 − s) × the initial energy,
//   Störmer–Verlet:   1/(1 − s²) × the initial energy,
// the invariant quadratic of each scheme divided by its smallest value on the orbit
// (docs/stability.md, "The energy bound"). The peaks are reached: a test that passed a looser
// bound would not notice symplectic Euler's 1/(1 − s) taken for Verlet's 1/(1 − s²).
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "stab/bake/bake.hpp"
#include "stab/element/element.hpp"
#include "stab/runtime/simulation.hpp"
#include "unfiltered_model.hpp"

namespace {

using namespace stab;

const Material material{1e5, 0.3, 1000};

/// The derived bound of the energy peak over the initial energy, from rest positions.
double energy_peak_bound(Integrator integrator, double s) {
    return integrator == Integrator::symplectic_euler ? 1.0 / (1.0 - s) : 1.0 / (1.0 - s * s);
}

// One tet with three corners fixed: the free corner is a 3-DOF oscillator with mass m4 and
// stiffness K44 (the corner block of Ke); excited along K44's stiffest eigenvector it is one mode.
double measured_peak(Integrator integrator, double s) {
    const TetMesh mesh = test::one_tet();
    stab::Model model = test::unfiltered_model(mesh, material);

    element::Corners c;
    for (int j = 0; j < 4; ++j)
        c.col(j) = element::Vec3(mesh.points[j][0], mesh.points[j][1], mesh.points[j][2]);
    const Eigen::Matrix3d k44 = element::stiffness(c, material).block<3, 3>(9, 9);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(k44);
    const Eigen::Vector3d u = es.eigenvectors().col(2);
    const double omega = std::sqrt(es.eigenvalues()(2) / model.node_mass[3]);

    runtime::Scene scene;
    scene.integrator = integrator;
    scene.corotational = false;
    scene.force_dt = true;
    scene.dt = s * 2.0 / omega;
    runtime::FixedSet base;
    base.selection = runtime::Selection::nodes;
    base.nodes = {0, 1, 2};
    scene.fixed = {base};
    auto created = runtime::Simulation::create(std::move(model), scene);
    if (!created.ok())
        throw std::runtime_error(created.error().message);
    auto& sim = created.value();
    std::vector<double> v(12, 0.0);
    for (int a = 0; a < 3; ++a)
        v[9 + static_cast<std::size_t>(a)] = 0.1 * u(a);
    if (!sim.set_velocities(v))
        throw std::runtime_error("set_velocities");
    const auto e0 = sim.energy();
    const double initial = e0.kinetic + e0.elastic;
    double peak = initial;
    for (int k = 0; k < 20000; ++k) {
        if (sim.step() != runtime::StepStatus::ok)
            throw std::runtime_error("step failed");
        const auto e =
            sim.energy();  // x and v of the same step (StepStats pairs the step's start x with its end v)
        peak = std::max(peak, e.kinetic + e.elastic);
    }
    return peak / initial;
}

TEST(EnergyBound, OneModeReachesButNeverExceedsTheDerivedPeak) {
    for (const auto integrator : {Integrator::symplectic_euler, Integrator::stormer_verlet})
        for (const double s : {0.37, 0.9}) {  // rotation angles with no short period, so the peak is sampled
            SCOPED_TRACE(
                std::string(integrator == Integrator::symplectic_euler ? "symplectic Euler" : "Verlet") +
                ", s = " + std::to_string(s));
            const double bound = energy_peak_bound(integrator, s);
            const double peak = measured_peak(integrator, s);
            EXPECT_LE(peak, bound * (1 + 1e-9));
            EXPECT_GE(peak, bound * (1 - 1e-3));  // reached: the bound is the peak, not a margin
        }
    // At s = 0.9 symplectic Euler's peak (10) is almost twice Verlet's (5.26): the bound the
    // stability suite asserted before, 1/(1 − s²), was Verlet's.
    EXPECT_GT(measured_peak(Integrator::symplectic_euler, 0.9),
              1.5 * energy_peak_bound(Integrator::stormer_verlet, 0.9));
}

}  // namespace
