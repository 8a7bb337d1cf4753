// SPDX-License-Identifier: MIT
// The runtime's two rival schemes: linearly implicit backward Euler (Integrator::backward_euler)
// against its closed form, and selective mass scaling (Scene::selective_mass) against the
// invariants it must keep: total mass, linear momentum and free fall exact, translations free.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <random>
#include <vector>

#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/core/error.hpp"
#include "stab/element/element.hpp"
#include "stab/runtime/simulation.hpp"
#include "unfiltered_model.hpp"

namespace {

using namespace stab;
using runtime::Scene;
using runtime::Simulation;
using runtime::StepStatus;

const Material material{1e5, 0.3, 1000};

stab::Model unfiltered(const TetMesh& mesh, double dt = 1e-3) {
    return test::unfiltered_model(mesh, material, dt);
}

Simulation make(stab::Model model, const Scene& scene) {
    auto r = Simulation::create(std::move(model), scene);
    if (!r.ok())
        throw std::runtime_error("create failed: " + r.error().message);
    return std::move(r).value();
}

using test::one_tet;

// One tet with three corners fixed: the free corner is a 3-DOF linear oscillator with mass m4 and
// stiffness K44, the 3×3 corner block of Ke. Displaced along an eigenvector of K44 (eigenvalue
// k = m4 ω²), one step of backward Euler gives v⁺ = (v − hω²x)/(1 + h²ω²) along it, x⁺ = x + h v⁺.
TEST(BackwardEuler, OneStepOfTheOscillatorMatchesTheClosedForm) {
    const TetMesh mesh = one_tet();
    stab::Model model = unfiltered(mesh);
    element::Corners c;
    for (int j = 0; j < 4; ++j)
        c.col(j) = element::Vec3(mesh.points[j][0], mesh.points[j][1], mesh.points[j][2]);
    const element::Mat12 ke = element::stiffness(c, material);
    const Eigen::Matrix3d k44 = ke.block<3, 3>(9, 9);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(k44);
    const double m4 = model.node_mass[3];
    for (int mode = 0; mode < 3; ++mode) {
        const Eigen::Vector3d u = es.eigenvectors().col(mode);
        const double omega2 = es.eigenvalues()(mode) / m4;
        const double x0 = 1e-3, v0 = -0.02;  // displacement and velocity along u
        Scene scene;
        scene.integrator = Integrator::backward_euler;
        scene.corotational = false;
        scene.dt = 0.05 / std::sqrt(omega2);  // any step: backward Euler is stable at all of them
        for (double factor : {1.0, 40.0}) {
            scene.dt = factor * 0.05 / std::sqrt(omega2);
            scene.backward_euler.cg_tolerance = 1e-14;
            runtime::FixedSet base;
            base.selection = runtime::Selection::nodes;
            base.nodes = {0, 1, 2};
            scene.fixed = {base};
            Simulation sim = make(model, scene);
            std::vector<double> x(sim.positions().begin(), sim.positions().end()), v(12, 0.0);
            for (int a = 0; a < 3; ++a) {
                x[9 + a] += x0 * u(a);
                v[9 + a] = v0 * u(a);
            }
            ASSERT_TRUE(sim.set_positions(x));
            ASSERT_TRUE(sim.set_velocities(v));
            ASSERT_EQ(sim.step(), StepStatus::ok);
            const double h = scene.dt;
            const double v1 = (v0 - h * omega2 * x0) / (1 + h * h * omega2), x1 = x0 + h * v1;
            for (int a = 0; a < 3; ++a) {
                EXPECT_NEAR(sim.velocities()[9 + a], v1 * u(a), 1e-10 * std::abs(v0))
                    << "mode " << mode << ", factor " << factor;
                EXPECT_NEAR(sim.positions()[9 + a] - mesh.points[3][a], x1 * u(a), 1e-10 * x0)
                    << "mode " << mode;
            }
            EXPECT_GE(sim.last_step().projection_iterations, 1);
        }
    }
}

// Implicit Euler on a linear system never gains energy: ½vᵀMv + ½uᵀKu falls at every step, at
// any Δt. Corotated, the tangent lags the rotations, so the claim is weaker: bounded, and
// dissipative over the run (measured: docs/stab-bench.md).
TEST(BackwardEuler, IsStableAtAHundredTimesTheCriticalStepAndLosesEnergy) {
    stab::Model model = unfiltered(bake::cube_mesh(3));
    double omega2 = 0;
    for (double w : model.omega2)
        omega2 = std::max(omega2, w);
    for (bool corotational : {false, true}) {
        Scene scene;
        scene.integrator = Integrator::backward_euler;
        scene.corotational = corotational;
        scene.dt = 100 * 2 / std::sqrt(omega2);
        if (corotational)
            scene.initial_angular_velocity = {0, 0, 0.05 / scene.dt};  // 0.05 rad a step
        Simulation sim = make(model, scene);
        std::vector<double> v(sim.velocities().begin(), sim.velocities().end());
        std::mt19937 rng(7);
        std::normal_distribution<double> noise(0, 0.05);
        for (double& x : v)
            x += noise(rng);
        ASSERT_TRUE(sim.set_velocities(v));
        const auto e0 = sim.energy();
        const double start = e0.kinetic + e0.elastic;
        double previous = start, peak = start;
        for (int k = 0; k < 200; ++k) {
            ASSERT_EQ(sim.step(), StepStatus::ok)
                << "step " << k << (corotational ? ", corotational" : ", linear");
            const auto e = sim.energy();
            const double now = e.kinetic + e.elastic;
            if (!corotational) {
                EXPECT_LE(now, previous * (1 + 1e-9)) << "step " << k;
            }
            previous = now;
            peak = std::max(peak, now);
        }
        EXPECT_LT(previous, start) << (corotational ? "corotational" : "linear");  // dissipative over the run
        if (corotational) {
            EXPECT_LT(peak, 2 * start);
        }
    }
}

// A damped hanging cube settles where the explicit integrator settles: backward Euler's step is
// exact at equilibrium (f + Mg = 0 gives Δv = 0), corotated or not.
TEST(BackwardEuler, SettlesAtTheExplicitIntegratorsStaticState) {
    TetMesh mesh = bake::cube_mesh(3);
    stab::Model model = unfiltered(mesh);
    double omega2 = 0;
    for (double w : model.omega2)
        omega2 = std::max(omega2, w);
    for (bool corotational : {false, true}) {
        Scene scene;
        scene.corotational = corotational;
        scene.gravity = {0, 0, -9.81};
        scene.damping = 20;
        runtime::FixedSet top;
        top.a = {-1, -1, 0.999};
        top.b = {2, 2, 1.001};
        scene.fixed = {top};
        scene.dt = 0.9 * std::sqrt(4 - 2 * scene.damping * 0.9 * 2 / std::sqrt(omega2)) / std::sqrt(omega2);
        Simulation explicit_run = make(model, scene);
        const auto steps =
            static_cast<std::int64_t>(std::ceil(12.0 / scene.dt));  // settled to ~1e-9 of the sag
        ASSERT_EQ(explicit_run.advance(steps), StepStatus::ok);
        scene.integrator = Integrator::backward_euler;
        scene.dt *= 10;
        Simulation implicit_run = make(model, scene);
        ASSERT_EQ(implicit_run.advance(steps / 10 + 1), StepStatus::ok);
        double sag = 0, diff = 0;
        for (std::size_t j = 0; j < explicit_run.positions().size(); ++j) {
            sag = std::max(sag, std::abs(explicit_run.positions()[j] - model.rest_positions[j]));
            diff = std::max(diff, std::abs(explicit_run.positions()[j] - implicit_run.positions()[j]));
        }
        ASSERT_GT(sag, 1e-4);
        EXPECT_LT(diff, 1e-6 * sag) << (corotational ? "corotational" : "linear") << ": sag " << sag;
    }
}

TEST(BackwardEuler, RefusesTheImplicitTreatmentAndTheBakeSaysWhy) {
    bake::Settings s;
    s.material = material;
    s.dt = 1e-3;
    s.integrator = Integrator::backward_euler;
    try {
        bake::bake(bake::cube_mesh(2), s);
        FAIL() << "the bake accepted backward Euler";
    } catch (const Exception& e) {
        EXPECT_NE(std::string(e.what()).find("backward-euler"), std::string::npos) << e.what();
    }
}

// Selective mass scaling on every element of a free cube with random β: the added mass carries
// no translation, so free fall is exact (every node at g) and the momentum of a body moving
// under internal forces alone does not change.
runtime::SelectiveMassScaling every_element(const stab::Model& m, unsigned seed) {
    runtime::SelectiveMassScaling s;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> beta(0, 50);
    for (std::size_t e = 0; e < m.tet_count(); ++e) {
        s.elements.push_back(static_cast<std::int32_t>(e));
        s.beta.push_back(beta(rng));
    }
    return s;
}

TEST(SelectiveMassScaling, FreeFallIsExact) {
    stab::Model model = unfiltered(bake::cube_mesh(2));
    Scene scene;
    scene.dt = 1e-3;
    scene.force_dt = true;
    scene.gravity = {0, 0, -9.81};
    scene.selective_mass = every_element(model, 1);
    for (auto integ : {Integrator::symplectic_euler, Integrator::stormer_verlet}) {
        scene.integrator = integ;
        Simulation sim = make(model, scene);
        ASSERT_EQ(sim.advance(50), StepStatus::ok);
        const double t = sim.time();
        for (std::size_t i = 0; i < sim.node_count(); ++i) {
            EXPECT_NEAR(sim.velocities()[3 * i + 2], -9.81 * t, 1e-9 * 9.81 * t) << "node " << i;
            EXPECT_NEAR(sim.velocities()[3 * i], 0.0, 1e-9 * 9.81 * t);
        }
    }
}

TEST(SelectiveMassScaling, KeepsLinearMomentumAndReportsItsIterations) {
    stab::Model model = unfiltered(bake::cube_mesh(3));
    Scene scene;
    scene.dt = 1e-4;
    scene.force_dt = true;
    scene.selective_mass = every_element(model, 2);
    Simulation sim = make(model, scene);
    std::vector<double> v(3 * sim.node_count());
    std::mt19937 rng(3);
    std::normal_distribution<double> noise(0, 0.1);
    for (double& x : v)
        x = noise(rng);
    ASSERT_TRUE(sim.set_velocities(v));
    auto momentum = [&] {
        Eigen::Vector3d p = Eigen::Vector3d::Zero();
        for (std::size_t i = 0; i < sim.node_count(); ++i)
            for (int a = 0; a < 3; ++a)
                p(a) += model.node_mass[i] * sim.velocities()[3 * i + static_cast<std::size_t>(a)];
        return p;
    };
    double total = 0;
    for (double m : model.node_mass)
        total += m;
    const Eigen::Vector3d p0 = momentum();
    ASSERT_EQ(sim.advance(100), StepStatus::ok);
    // 1ᵀ(M + Λ) = 1ᵀM: the lumped momentum is the consistent one, and internal forces sum to 0.
    EXPECT_LT((momentum() - p0).norm(), 1e-10 * total * 0.1);
    EXPECT_GT(sim.totals().projection_iterations, 0);  // the PCG's iterations are reported
    EXPECT_EQ(sim.totals().projection_not_converged, 0);
}

TEST(SelectiveMassScaling, RefusesBadSettingsWithAMessage) {
    stab::Model model = unfiltered(bake::cube_mesh(2));
    Scene scene;
    scene.selective_mass.elements = {0, 0};
    scene.selective_mass.beta = {1, 1};
    auto r = Simulation::create(model, scene);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("listed twice"), std::string::npos) << r.error().message;
    scene.selective_mass.elements = {0};
    scene.selective_mass.beta = {-1};
    r = Simulation::create(model, scene);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("beta"), std::string::npos) << r.error().message;
    scene.selective_mass.beta = {1};
    scene.integrator = Integrator::fourth_order;
    r = Simulation::create(model, scene);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("selective mass scaling"), std::string::npos) << r.error().message;
}

}  // namespace

// Mass the bake added (the hybrid treatment) is inertia without weight: from rest, one step of
// symplectic Euler gives every node v = Δt g m_physical / m exactly (no elastic force yet), and
// a model whose mass is all physical falls at g.
TEST(AddedMass, GravityActsOnThePhysicalMassOnly) {
    stab::Model m = unfiltered(bake::cube_mesh(2, 0.1), 1e-5);
    const stab::Model plain = m;
    m.added_mass.resize(m.node_count());
    for (std::size_t i = 0; i < m.node_count(); ++i) {
        const double factor = 1 + 0.25 * static_cast<double>(i % 5);  // 1 to 2
        m.added_mass[i] = (factor - 1) * m.node_mass[i];
        m.node_mass[i] *= factor;
    }
    Scene scene;
    scene.gravity = {0.3, 0, -9.81};
    Simulation sim = make(m, scene), reference = make(plain, scene);
    ASSERT_FALSE(runtime::is_failure(sim.step()));
    ASSERT_FALSE(runtime::is_failure(reference.step()));
    const double dt = sim.dt();
    for (std::size_t i = 0; i < m.node_count(); ++i) {
        const double share = (m.node_mass[i] - m.added_mass[i]) / m.node_mass[i];
        for (int a = 0; a < 3; ++a) {
            const double g = scene.gravity[static_cast<std::size_t>(a)];
            EXPECT_NEAR(sim.velocities()[3 * i + a], dt * g * share, 1e-12) << "node " << i;
            EXPECT_NEAR(reference.velocities()[3 * i + a], dt * g, 1e-12) << "node " << i;
        }
    }
    // Its potential is the physical weight's: −Σ m_physical g·x.
    double potential = 0;
    for (std::size_t i = 0; i < m.node_count(); ++i)
        for (int a = 0; a < 3; ++a)
            potential -= (m.node_mass[i] - m.added_mass[i]) * scene.gravity[static_cast<std::size_t>(a)] *
                         sim.positions()[3 * i + a];
    EXPECT_NEAR(sim.energy().potential, potential, 1e-12 * std::abs(potential) + 1e-15);
}

// weigh_added_mass: gravity acts on the whole (raised) mass, so the first step from rest is
// v = Δt g at every free node, as for the model without added mass, and the potential is
// −Σ m′ g·x.
TEST(AddedMass, WeighedAddedMassFallsFreely) {
    stab::Model m = unfiltered(bake::cube_mesh(2, 0.1), 1e-5);
    m.added_mass.resize(m.node_count());
    for (std::size_t i = 0; i < m.node_count(); ++i) {
        const double factor = 1 + 0.25 * static_cast<double>(i % 5);
        m.added_mass[i] = (factor - 1) * m.node_mass[i];
        m.node_mass[i] *= factor;
    }
    Scene scene;
    scene.gravity = {0.3, 0, -9.81};
    scene.weigh_added_mass = true;
    Simulation sim = make(m, scene);
    ASSERT_FALSE(runtime::is_failure(sim.step()));
    const double dt = sim.dt();
    for (std::size_t i = 0; i < m.node_count(); ++i)
        for (int a = 0; a < 3; ++a)
            EXPECT_NEAR(sim.velocities()[3 * i + a], dt * scene.gravity[static_cast<std::size_t>(a)], 1e-12)
                << "node " << i;
    double potential = 0;
    for (std::size_t i = 0; i < m.node_count(); ++i)
        for (int a = 0; a < 3; ++a)
            potential -=
                m.node_mass[i] * scene.gravity[static_cast<std::size_t>(a)] * sim.positions()[3 * i + a];
    EXPECT_NEAR(sim.energy().potential, potential, 1e-12 * std::abs(potential) + 1e-15);
}

TEST(AddedMass, ACutIsRefusedWithAMessage) {
    stab::Model m = unfiltered(bake::cube_mesh(2, 0.1), 1e-5);
    m.added_mass.assign(m.node_count(), 0.0);
    m.added_mass[0] = 0.5 * m.node_mass[0];
    m.node_mass[0] *= 1.5;
    Scene scene;
    scene.cuts.push_back({0.0, runtime::CutPlane{.normal = {0, 0, 1}, .offset = 0.05}});
    auto r = Simulation::create(m, scene);
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("treatment hybrid"), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find("implicit"), std::string::npos) << r.error().message;
}
