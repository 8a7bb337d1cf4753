// SPDX-License-Identifier: MIT
// Tests of the runtime: energy, free fall, rigid rotation, damped
// cantilever against a direct linear solve, projection tolerance, redundant constraints,
// phase skipping, the paper's wedge stack (filtered stable, unfiltered diverging and reported),
// and a damaged cache refused with a status.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <vector>

#include <Eigen/Sparse>
#include <gtest/gtest.h>

#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/cache/cache.hpp"
#include "stab/config.hpp"
#include "stab/element/element.hpp"
#include "stab/runtime/simulation.hpp"

namespace {

using namespace stab;
using runtime::Scene;
using runtime::Simulation;
using runtime::StepStatus;

struct Baked {
    stab::Model model;
    bake::Summary summary;
};

Baked bake_mesh(const TetMesh& mesh, const Material& mat, double dt) {
    bake::Settings s;
    s.material = mat;
    s.dt = dt;
    s.threads = 1;
    Baked b;
    b.model = bake::bake(mesh, s, &b.summary);
    return b;
}

// Critical step of a mesh's unfiltered element bound.
double critical_step(const TetMesh& mesh, const Material& mat) {
    return bake_mesh(mesh, mat, 1e-9).summary.dt_critical_unfiltered;
}

// A mesh baked at `fraction` of its critical step: nothing filtered.
Baked unfiltered(const TetMesh& mesh, const Material& mat, double fraction = 0.8) {
    Baked b = bake_mesh(mesh, mat, fraction * critical_step(mesh, mat));
    EXPECT_TRUE(b.model.filtered.empty());
    return b;
}

Simulation make(stab::Model model, const Scene& scene = {}) {
    auto r = Simulation::create(std::move(model), scene);
    EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
    return std::move(r).value();
}

double max_abs(const std::vector<double>& v) {
    double m = 0;
    for (double d : v)
        m = std::max(m, std::abs(d));
    return m;
}

const Material soft{1e5, 0.3, 1000};

// ---------------------------------------------------------------------------------------------

TEST(Runtime, UndampedSymplecticEnergyBoundedOver1e4Steps) {
    for (Integrator integ : {Integrator::symplectic_euler, Integrator::stormer_verlet}) {
        Baked b = unfiltered(bake::cube_mesh(3, 0.3), soft);
        Scene scene;
        scene.integrator = integ;
        Simulation sim = make(b.model, scene);
        // Start from a large smooth deformation (a twist and a stretch) at rest.
        std::vector<double> x(sim.positions().begin(), sim.positions().end());
        for (std::size_t i = 0; i < sim.node_count(); ++i) {
            const double px = x[3 * i] - 0.15, py = x[3 * i + 1] - 0.15, pz = x[3 * i + 2];
            const double a = 0.8 * pz;
            x[3 * i] = 0.15 + std::cos(a) * px - std::sin(a) * py + 0.02 * px;
            x[3 * i + 1] = 0.15 + std::sin(a) * px + std::cos(a) * py;
        }
        ASSERT_TRUE(sim.set_positions(x));
        const auto e0 = sim.energy();
        const double h0 = e0.kinetic + e0.elastic;
        ASSERT_GT(h0, 0);
        double worst = 0;
        std::vector<double> history;
        for (int chunk = 0; chunk < 100; ++chunk) {
            ASSERT_EQ(sim.advance(100), StepStatus::ok);
            const auto e = sim.energy();
            history.push_back(e.kinetic + e.elastic);
            worst = std::max(worst, std::abs(history.back() - h0) / h0);
        }
        EXPECT_EQ(sim.totals().steps, 10000);
        // Bounded: an oscillating error (first order in ωΔt for symplectic Euler, whose velocity
        // lags half a step behind the positions; second order for Störmer-Verlet) and no drift.
        EXPECT_LT(worst, integ == Integrator::symplectic_euler ? 0.2 : 0.05)
            << "integrator " << static_cast<int>(integ);
        double first = 0, last = 0;
        for (int i = 0; i < 20; ++i) {
            first += history[static_cast<std::size_t>(i)] / 20;
            last += history[history.size() - 1 - static_cast<std::size_t>(i)] / 20;
        }
        EXPECT_NEAR(last, first, 0.02 * first) << "no drift, integrator " << static_cast<int>(integ);
    }
}

TEST(Runtime, FreeBodyFallsAsHalfGTSquaredWithoutDeforming) {
    Baked b = unfiltered(bake::cube_mesh(2, 0.2), soft);
    Scene scene;
    scene.integrator = Integrator::stormer_verlet;
    scene.gravity = {0, 0, -9.81};
    Simulation sim = make(b.model, scene);
    const std::vector<double> x0(sim.positions().begin(), sim.positions().end());
    const int steps = 500;
    ASSERT_EQ(sim.advance(steps), StepStatus::ok);
    const double t = sim.time();
    const double drop = 0.5 * 9.81 * t * t;
    double err = 0;
    for (std::size_t i = 0; i < sim.node_count(); ++i) {
        err = std::max(err, std::abs(sim.positions()[3 * i] - x0[3 * i]));
        err = std::max(err, std::abs(sim.positions()[3 * i + 1] - x0[3 * i + 1]));
        err = std::max(err, std::abs(sim.positions()[3 * i + 2] - (x0[3 * i + 2] - drop)));
    }
    EXPECT_GT(drop, 1e-3);
    EXPECT_LT(err, 1e-9 * (1 + drop));
    EXPECT_LT(sim.last_step().elastic_energy, 1e-12 * sim.last_step().kinetic_energy);

    // Symplectic Euler: x_n = −g Δt² n(n+1)/2, also without deforming.
    Scene se = scene;
    se.integrator = Integrator::symplectic_euler;
    Simulation s2 = make(b.model, se);
    ASSERT_EQ(s2.advance(steps), StepStatus::ok);
    const double dt = s2.dt();
    const double drop_se = 0.5 * 9.81 * dt * dt * steps * (steps + 1);
    for (std::size_t i = 0; i < s2.node_count(); ++i)
        EXPECT_NEAR(s2.positions()[3 * i + 2], x0[3 * i + 2] - drop_se, 1e-9 * (1 + drop_se));
}

TEST(Runtime, RigidRotationGivesNoElasticForceWarpedAndSomeLinear) {
    Baked b = unfiltered(bake::cube_mesh(3, 0.3), soft);
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    const Eigen::Vector3d shift(0.3, -0.2, 1.0);
    auto transform = [&](std::span<const double> x) {
        std::vector<double> y(x.size());
        for (std::size_t i = 0; i < x.size() / 3; ++i) {
            const Eigen::Vector3d p = r * Eigen::Vector3d(x[3 * i], x[3 * i + 1], x[3 * i + 2]) + shift;
            for (int a = 0; a < 3; ++a)
                y[3 * i + a] = p[a];
        }
        return y;
    };
    // Force scale: a 1% stretch along x.
    Simulation ref = make(b.model);
    std::vector<double> stretch(ref.positions().begin(), ref.positions().end());
    for (std::size_t i = 0; i < stretch.size(); i += 3)
        stretch[i] *= 1.01;
    ASSERT_TRUE(ref.set_positions(stretch));
    std::vector<double> f(stretch.size());
    ASSERT_TRUE(ref.internal_forces(f));
    const double scale = max_abs(f);
    ASSERT_GT(scale, 0);

    for (bool corot : {true, false}) {
        Scene scene;
        scene.corotational = corot;
        Simulation sim = make(b.model, scene);
        EXPECT_EQ(sim.phases().rotation, corot);
        ASSERT_TRUE(sim.set_positions(transform(sim.positions())));
        ASSERT_TRUE(sim.internal_forces(f));
        if (corot)
            EXPECT_LT(max_abs(f), 1e-10 * scale);
        else
            EXPECT_GT(max_abs(f), 1.0 * scale);
    }
}

TEST(Runtime, MatrixFreeForcesMatchWarpedElementStiffness) {
    Baked b = unfiltered(bake::cube_mesh(1, 1.0), soft);
    Simulation sim = make(b.model);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-0.1, 0.1);
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(1.1, Eigen::Vector3d(-1, 0.5, 2).normalized()).toRotationMatrix();
    const auto& rest = b.model.rest_positions;
    std::vector<double> x(rest.size());
    for (std::size_t i = 0; i < rest.size() / 3; ++i) {
        const Eigen::Vector3d p =
            r * Eigen::Vector3d(rest[3 * i] + u(rng), rest[3 * i + 1] + u(rng), rest[3 * i + 2] + u(rng));
        for (int a = 0; a < 3; ++a)
            x[3 * i + a] = p[a];
    }
    ASSERT_TRUE(sim.set_positions(x));
    std::vector<double> f(x.size());
    ASSERT_TRUE(sim.internal_forces(f));
    std::vector<double> expect(x.size(), 0.0);
    for (std::size_t e = 0; e < b.model.tet_count(); ++e) {
        element::Corners x0, xe;
        for (int k = 0; k < 4; ++k)
            for (int a = 0; a < 3; ++a) {
                const auto node = static_cast<std::size_t>(b.model.tets[4 * e + k]);
                x0(a, k) = rest[3 * node + a];
                xe(a, k) = x[3 * node + a];
            }
        const Eigen::Matrix<double, 4, 3> g = element::shape_gradients(x0);
        const Eigen::Matrix3d fgrad = xe * g;
        Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
        element::extract_rotation(fgrad, q, 200);
        const Eigen::Matrix3d re = q.toRotationMatrix();
        element::Vec12 ue;
        for (int k = 0; k < 4; ++k)
            ue.segment<3>(3 * k) = re.transpose() * xe.col(k) - x0.col(k);
        const element::Vec12 ge = element::stiffness(x0, b.model.info.material) * ue;
        for (int k = 0; k < 4; ++k) {
            const Eigen::Vector3d fk = -re * ge.segment<3>(3 * k);
            for (int a = 0; a < 3; ++a)
                expect[3 * static_cast<std::size_t>(b.model.tets[4 * e + k]) + a] += fk[a];
        }
    }
    const double scale = max_abs(expect);
    for (std::size_t i = 0; i < f.size(); ++i)
        EXPECT_NEAR(f[i], expect[i], 1e-8 * scale) << i;
}

TEST(Runtime, DampedCantileverSettlesToDirectLinearSolve) {
    const TetMesh mesh = bake::box_mesh(8, 2, 2, 0.05);
    const Material mat{1e6, 0.3, 1000};
    Baked b = unfiltered(mesh, mat);
    Scene scene;
    scene.corotational = false;  // the same linear FEM as the direct solve
    scene.gravity = {0, 0, -9.81};
    runtime::FixedSet wall;
    wall.selection = runtime::Selection::half_space;
    wall.a = {1e-9, 0, 0};
    wall.b = {1, 0, 0};
    scene.fixed.push_back(wall);
    scene.integrator = Integrator::stormer_verlet;
    // Mass damping near critical for the first bending mode (ω1 ≈ 3.52 √(EI/ρAL⁴)).
    const double length = 0.4, h = 0.1;
    const double w1 = 3.52 * std::sqrt(mat.young_modulus * h * h / 12 / mat.density) / (length * length);
    scene.damping = 2 * w1;
    Simulation sim = make(b.model, scene);

    // Direct solve: K u = f on the free dofs.
    const std::size_t n = sim.node_count();
    std::vector<Eigen::Triplet<double>> trip;
    for (std::size_t e = 0; e < b.model.tet_count(); ++e) {
        element::Corners c;
        for (int k = 0; k < 4; ++k)
            for (int a = 0; a < 3; ++a)
                c(a, k) = b.model.rest_positions[3 * static_cast<std::size_t>(b.model.tets[4 * e + k]) + a];
        const element::Mat12 ke = element::stiffness(c, mat);
        for (int i = 0; i < 12; ++i)
            for (int j = 0; j < 12; ++j)
                trip.emplace_back(3 * b.model.tets[4 * e + i / 3] + i % 3,
                                  3 * b.model.tets[4 * e + j / 3] + j % 3, ke(i, j));
    }
    Eigen::SparseMatrix<double> k(static_cast<Eigen::Index>(3 * n), static_cast<Eigen::Index>(3 * n));
    k.setFromTriplets(trip.begin(), trip.end());
    std::vector<int> free_index(3 * n, -1);
    int nf = 0;
    for (std::size_t i = 0; i < n; ++i)
        if (!sim.fixed_mask()[i])
            for (int a = 0; a < 3; ++a)
                free_index[3 * i + a] = nf++;
    ASSERT_GT(nf, 0);
    ASSERT_LT(nf, static_cast<int>(3 * n));
    std::vector<Eigen::Triplet<double>> tf;
    for (int col = 0; col < k.outerSize(); ++col)
        for (Eigen::SparseMatrix<double>::InnerIterator it(k, col); it; ++it)
            if (free_index[it.row()] >= 0 && free_index[it.col()] >= 0)
                tf.emplace_back(free_index[it.row()], free_index[it.col()], it.value());
    Eigen::SparseMatrix<double> kf(nf, nf);
    kf.setFromTriplets(tf.begin(), tf.end());
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(nf);
    for (std::size_t i = 0; i < n; ++i)
        if (free_index[3 * i + 2] >= 0)
            rhs[free_index[3 * i + 2]] = -9.81 * b.model.node_mass[i];
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(kf);
    ASSERT_EQ(ldlt.info(), Eigen::Success);
    const Eigen::VectorXd ustatic = ldlt.solve(rhs);
    const double tip = ustatic.cwiseAbs().maxCoeff();
    ASSERT_GT(tip, 0);

    // Settle: step until the displacement error is below 1% of the largest static displacement.
    double err = 1;
    std::int64_t steps = 0;
    while (steps < 200000) {
        ASSERT_EQ(sim.advance(1000), StepStatus::ok);
        steps += 1000;
        err = 0;
        for (std::size_t i = 0; i < 3 * n; ++i)
            if (free_index[i] >= 0)
                err = std::max(
                    err, std::abs(sim.positions()[i] - b.model.rest_positions[i] - ustatic[free_index[i]]));
        if (err < 1e-3 * tip && sim.last_step().kinetic_energy < 1e-9)
            break;
    }
    EXPECT_LT(err, 0.01 * tip) << "after " << steps << " steps, static tip deflection " << tip << " m";
}

// The paper's wedge stack (section 6.1).
const Material wedge_material{1e4, 0.3, 0.05};

Scene wedge_scene() {
    Scene scene;
    runtime::FixedSet ring;
    ring.selection = runtime::Selection::nodes;
    ring.nodes = {10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21};  // the outer tets hold the stack
    scene.fixed.push_back(ring);
    scene.gravity = {0, 0, -9.81};
    scene.initial_velocity = {0.2, -0.1, 1.0};  // something happens: the core swings inside its shell
    return scene;
}

TEST(Runtime, WedgeStackFilteredAt20xRuns1e5StepsUnfilteredDivergesAndIsReported) {
    const TetMesh mesh = bake::wedge_stack();
    const double dt_crit = critical_step(mesh, wedge_material);
    const double dt = 20 * dt_crit;

    Baked filtered = bake_mesh(mesh, wedge_material, dt);
    ASSERT_FALSE(filtered.model.filtered.empty());
    Simulation sim = make(filtered.model, wedge_scene());
    EXPECT_NEAR(sim.dt(), dt, 1e-15);
    EXPECT_TRUE(sim.phases().projection);
    const auto e0 = sim.energy();
    const double work_scale = e0.kinetic + 10.0;  // J; gravity on 0.05 kg/m³ does very little work
    double peak = 0;
    for (int chunk = 0; chunk < 100; ++chunk) {
        const StepStatus s = sim.advance(1000);
        ASSERT_FALSE(runtime::is_failure(s))
            << runtime::step_status_name(s) << " at step " << sim.totals().steps;
        peak = std::max(peak, sim.last_step().kinetic_energy + sim.last_step().elastic_energy);
    }
    EXPECT_EQ(sim.totals().steps, 100000);
    EXPECT_LT(peak, work_scale) << "energy must stay bounded";
    EXPECT_EQ(sim.totals().projection_not_converged, 0);

    // At 20× the element bound filters every element, so held by its outer tets the stack is
    // rigid and fixed. Held by its bottom apex alone it is a rigid body that topples and swings
    // about a point under gravity: large rotations through the constraints, 10⁵ steps.
    Scene pivot = wedge_scene();
    pivot.fixed[0].nodes = {9};
    Simulation swing = make(filtered.model, pivot);
    const auto s0 = swing.energy();
    double top = 0, moved = 0;
    for (int chunk = 0; chunk < 100; ++chunk) {
        const StepStatus s = swing.advance(1000);
        ASSERT_FALSE(runtime::is_failure(s))
            << runtime::step_status_name(s) << " at step " << swing.totals().steps;
        const auto e = swing.energy();
        top = std::max(top, e.kinetic + e.elastic + e.potential - (s0.kinetic + s0.elastic + s0.potential));
        moved = std::max(moved,
                         std::abs(swing.positions()[3 * 8 + 2] - filtered.model.rest_positions[3 * 8 + 2]));
    }
    EXPECT_GT(moved, 0.1) << "the top apex moves (m)";
    EXPECT_LT(top, 0.1 * (s0.kinetic + 1e-3)) << "mechanical energy (with gravity) must not grow";

    // The unfiltered model at the same Δt: refused unless forced, then diverges and says so.
    Baked plain = unfiltered(mesh, wedge_material);
    Scene scene = wedge_scene();
    scene.dt = dt;
    auto refused = Simulation::create(plain.model, scene);
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.error().code, runtime::ErrorCode::unstable_step);
    scene.force_dt = true;
    Simulation bad = make(plain.model, scene);
    const StepStatus s = bad.advance(100000);
    EXPECT_TRUE(s == StepStatus::energy_blow_up || s == StepStatus::non_finite)
        << runtime::step_status_name(s);
    EXPECT_LT(bad.totals().steps, 100000);
    EXPECT_EQ(bad.step(), s) << "a failed simulation keeps reporting its failure";
}

TEST(Runtime, ProjectionMeetsToleranceWithinCap) {
    const TetMesh mesh = bake::wedge_stack();
    Baked filtered = bake_mesh(mesh, wedge_material, 20 * critical_step(mesh, wedge_material));
    using runtime::Factorization;
    for (Factorization fact : {Factorization::dense, Factorization::simplicial, Factorization::supernodal})
        for (bool reuse : {true, false}) {
            if (!STAB_WITH_CHOLMOD && fact != Factorization::dense)
                continue;  // a build without CHOLMOD
            SCOPED_TRACE(testing::Message()
                         << "factorization " << static_cast<int>(fact) << " reuse " << reuse);
            Scene scene = wedge_scene();
            scene.projection.tolerance = 1e-10;
            scene.projection.max_iterations = 8;
            scene.projection.factorization = fact;
            scene.projection.reuse_factorization = reuse;
            Simulation sim = make(filtered.model, scene);
            // Start far off the constraint manifold: a random perturbation of every free node.
            std::vector<double> x(sim.positions().begin(), sim.positions().end());
            std::mt19937 rng(3);
            std::uniform_real_distribution<double> u(-0.01, 0.01);
            for (std::size_t i = 0; i < sim.node_count(); ++i)
                if (!sim.fixed_mask()[i])
                    for (int a = 0; a < 3; ++a)
                        x[3 * i + a] += u(rng);
            ASSERT_TRUE(sim.set_positions(x));
            int most = 0;
            for (int i = 0; i < 200; ++i) {
                ASSERT_EQ(sim.step(), StepStatus::ok) << "step " << i;
                const auto& st = sim.last_step();
                EXPECT_TRUE(st.projection_converged);
                EXPECT_LT(st.max_violation, scene.projection.tolerance);
                EXPECT_LE(st.projection_iterations, scene.projection.max_iterations);
                EXPECT_LE(st.projection_factorizations, st.projection_iterations);
                most = std::max(most, st.projection_iterations);
            }
            EXPECT_GE(most, 2) << "the perturbed start needs Newton iterations";
            if (reuse) {
                EXPECT_LT(sim.totals().projection_factorizations, sim.totals().projection_iterations);
            }
            std::vector<double> per_element(sim.tet_count());
            ASSERT_TRUE(sim.element_violation(per_element));
            EXPECT_LT(max_abs(per_element), scene.projection.tolerance);

            // A cap of one iteration on the perturbed start is reported, not hidden.
            scene.projection.max_iterations = 1;
            Simulation capped = make(filtered.model, scene);
            ASSERT_TRUE(capped.set_positions(x));
            EXPECT_EQ(capped.step(), StepStatus::projection_not_converged);
            EXPECT_FALSE(capped.last_step().projection_converged);
            EXPECT_EQ(capped.last_step().projection_iterations, 1);
        }
}

TEST(Runtime, RedundantConstraintsAreHandled) {
    Baked b = unfiltered(bake::cube_mesh(1, 1.0), soft);
    stab::Model m = b.model;
    // Tet 0: all six edges, the same edge twice, and its volume; plus an edge between two fixed nodes.
    const std::int32_t* t = &m.tets[0];
    auto rest_sq = [&](std::int32_t i, std::int32_t j) {
        double s = 0;
        for (int a = 0; a < 3; ++a) {
            const double d = m.rest_positions[3 * static_cast<std::size_t>(i) + a] -
                             m.rest_positions[3 * static_cast<std::size_t>(j) + a];
            s += d * d;
        }
        return s;
    };
    for (const auto& en : element::edge_nodes) {
        m.edge_nodes.push_back(std::min(t[en[0]], t[en[1]]));
        m.edge_nodes.push_back(std::max(t[en[0]], t[en[1]]));
        m.edge_rest.push_back(rest_sq(t[en[0]], t[en[1]]));
    }
    m.edge_nodes.push_back(m.edge_nodes[0]);
    m.edge_nodes.push_back(m.edge_nodes[1]);
    m.edge_rest.push_back(m.edge_rest[0]);
    element::Corners c;
    for (int k = 0; k < 4; ++k)
        for (int a = 0; a < 3; ++a)
            c(a, k) = m.rest_positions[3 * static_cast<std::size_t>(t[k]) + a];
    m.volume_nodes.assign(t, t + 4);
    m.volume_rest.push_back(6 * element::signed_volume(c));
    // Nodes of the z = 0 face are fixed; one edge constraint joins two of them.
    Scene scene;
    runtime::FixedSet base;
    base.a = {-1, -1, -1};
    base.b = {2, 2, 1e-9};
    scene.fixed.push_back(base);
    scene.projection.tolerance = 1e-9;
    scene.projection.factorization =
        runtime::Factorization::simplicial;  // CHOLMOD's LDLᵀ on the singular set
    std::vector<std::int32_t> fixed_nodes;
    for (std::size_t i = 0; i < m.node_count(); ++i)
        if (m.rest_positions[3 * i + 2] < 1e-9)
            fixed_nodes.push_back(static_cast<std::int32_t>(i));
    ASSERT_GE(fixed_nodes.size(), 2u);
    m.edge_nodes.push_back(fixed_nodes[0]);
    m.edge_nodes.push_back(fixed_nodes[1]);
    m.edge_rest.push_back(rest_sq(fixed_nodes[0], fixed_nodes[1]));

    for (auto fact : {runtime::Factorization::simplicial, runtime::Factorization::dense}) {
        if (!STAB_WITH_CHOLMOD && fact != runtime::Factorization::dense)
            continue;  // a build without CHOLMOD
        scene.projection.factorization = fact;
        Simulation sim = make(m, scene);
        ASSERT_TRUE(sim.phases().projection);
        std::vector<double> x(sim.positions().begin(), sim.positions().end());
        std::mt19937 rng(11);
        std::uniform_real_distribution<double> u(-0.02, 0.02);
        for (std::size_t i = 0; i < sim.node_count(); ++i)
            if (!sim.fixed_mask()[i])
                for (int a = 0; a < 3; ++a)
                    x[3 * i + a] += u(rng);
        ASSERT_TRUE(sim.set_positions(x));
        for (int i = 0; i < 20; ++i) {
            ASSERT_EQ(sim.step(), StepStatus::ok)
                << "step " << i << " iterations " << sim.last_step().projection_iterations << " violation "
                << sim.last_step().max_violation;
            EXPECT_LT(sim.last_step().max_violation, 1e-9);
        }
        for (double d : sim.positions())
            ASSERT_TRUE(std::isfinite(d));
    }
}

TEST(Runtime, EachPhaseIsSkippedWhenNotNeeded) {
    // Unfiltered, free, undamped, corotational: forces, rotations, integration only.
    Baked plain = unfiltered(bake::cube_mesh(2, 0.2), soft);
    {
        Simulation sim = make(plain.model);
        const auto& p = sim.phases();
        EXPECT_TRUE(p.rotation);
        EXPECT_TRUE(p.matrix_free_forces);
        EXPECT_FALSE(p.filtered_forces);
        EXPECT_FALSE(p.projection);
        EXPECT_FALSE(p.cholmod);
        EXPECT_FALSE(p.external_forces);
        EXPECT_FALSE(p.damping);
        EXPECT_FALSE(p.prescribed_motion);
        EXPECT_FALSE(p.threads);
        ASSERT_EQ(sim.advance(10), StepStatus::ok);
        EXPECT_EQ(sim.totals().projection_iterations, 0);
        EXPECT_EQ(sim.constraint_count(), 0u);
    }
    {
        Scene scene;
        scene.corotational = false;
        scene.gravity = {0, 0, -9.81};
        scene.damping = 1.0;
        runtime::FixedSet moving;
        moving.a = {-1, -1, -1};
        moving.b = {2, 2, 1e-9};
        moving.path.velocity = {0.01, 0, 0};
        scene.fixed.push_back(moving);
        Simulation sim = make(plain.model, scene);
        const auto& p = sim.phases();
        EXPECT_FALSE(p.rotation);
        EXPECT_TRUE(p.external_forces);
        EXPECT_TRUE(p.damping);
        EXPECT_TRUE(p.prescribed_motion);
        ASSERT_EQ(sim.advance(100), StepStatus::ok);
        // The moving nodes follow their path exactly.
        for (std::size_t i = 0; i < sim.node_count(); ++i)
            if (sim.fixed_mask()[i]) {
                EXPECT_NEAR(sim.positions()[3 * i], plain.model.rest_positions[3 * i] + 0.01 * sim.time(),
                            1e-12);
            }
    }
    // Filtered: forces from K'e and the projection with CHOLMOD; the ablation leaves it out.
    const TetMesh mesh = bake::wedge_stack();
    Baked filtered = bake_mesh(mesh, wedge_material, 20 * critical_step(mesh, wedge_material));
    {
        Simulation sim = make(filtered.model, wedge_scene());
        EXPECT_TRUE(sim.phases().filtered_forces);
        EXPECT_TRUE(sim.phases().projection);
        EXPECT_FALSE(sim.phases().cholmod) << "a few dozen constraints: dense factorisation";
        EXPECT_GT(sim.constraint_count(), 0u);
        if (STAB_WITH_CHOLMOD) {
            Scene sparse = wedge_scene();
            sparse.projection.factorization = runtime::Factorization::simplicial;
            EXPECT_TRUE(make(filtered.model, sparse).phases().cholmod);
        }
    }
    {
        Scene scene = wedge_scene();
        scene.filtered_treatment = runtime::FilteredTreatmentKind::none;
        Simulation sim = make(filtered.model, scene);
        EXPECT_TRUE(sim.phases().filtered_forces);
        EXPECT_FALSE(sim.phases().projection);
        EXPECT_FALSE(sim.phases().cholmod);
        ASSERT_FALSE(runtime::is_failure(sim.advance(100)));
        EXPECT_EQ(sim.totals().projection_iterations, 0);
        EXPECT_EQ(sim.last_step().max_violation, 0.0);
    }
}

TEST(Runtime, FixedNodesFromTheModelMaskAndMovedByHand) {
    Baked b = unfiltered(bake::cube_mesh(2, 0.2), soft);
    stab::Model m = b.model;
    m.fixed.assign(m.node_count(), 0);
    m.fixed[0] = m.fixed[1] = 1;
    Simulation sim = make(m);  // no fixed set in the scene: the model's mask applies
    EXPECT_EQ(sim.fixed_mask()[0], 1);
    EXPECT_EQ(sim.fixed_mask()[1], 1);
    EXPECT_EQ(std::count(sim.fixed_mask().begin(), sim.fixed_mask().end(), 1), 2);
    const std::int32_t node = 1;
    const double target[3] = {m.rest_positions[3] + 0.01, m.rest_positions[4], m.rest_positions[5] - 0.002};
    EXPECT_FALSE(sim.move_fixed_nodes(std::vector<std::int32_t>{2}, target)) << "node 2 is not fixed";
    ASSERT_TRUE(sim.move_fixed_nodes(std::span<const std::int32_t>(&node, 1), target));
    EXPECT_TRUE(sim.phases().prescribed_motion);
    ASSERT_EQ(sim.advance(3), StepStatus::ok);
    for (int a = 0; a < 3; ++a)
        EXPECT_DOUBLE_EQ(sim.positions()[3 + static_cast<std::size_t>(a)], target[a]);
    for (int a = 0; a < 3; ++a)
        EXPECT_DOUBLE_EQ(sim.positions()[static_cast<std::size_t>(a)],
                         m.rest_positions[static_cast<std::size_t>(a)]);
}

#if STAB_WITH_TBB
TEST(Runtime, TwoThreadsGiveTheSameTrajectory) {
    Baked b = unfiltered(bake::cube_mesh(6, 0.6), soft);
    Scene scene;
    scene.gravity = {0, 0, -9.81};
    scene.initial_angular_velocity = {0, 2, 1};
    // The fourth-order integrator's stiffness product runs on the same threads as the forces.
    for (Integrator integrator : {Integrator::symplectic_euler, Integrator::fourth_order}) {
        SCOPED_TRACE("integrator " + std::to_string(static_cast<int>(integrator)));
        scene.integrator = integrator;
        scene.threads = 1;
        Simulation one = make(b.model, scene);
        scene.threads = 2;
        Simulation two = make(b.model, scene);
        EXPECT_TRUE(two.phases().threads);
        ASSERT_EQ(one.advance(200), StepStatus::ok);
        ASSERT_EQ(two.advance(200), StepStatus::ok);
        for (std::size_t i = 0; i < one.positions().size(); ++i)
            EXPECT_NEAR(one.positions()[i], two.positions()[i], 1e-12);
    }
}
#endif

TEST(Runtime, SameInputsGiveBitIdenticalStates) {
    const TetMesh mesh = bake::wedge_stack();
    Baked filtered = bake_mesh(mesh, wedge_material, 20 * critical_step(mesh, wedge_material));
    Scene scene = wedge_scene();
    scene.fixed[0].nodes = {9};
    auto run = [&] {
        Simulation sim = make(filtered.model, scene);
        EXPECT_EQ(sim.advance(2000), StepStatus::ok);
        return std::vector<double>(sim.positions().begin(), sim.positions().end());
    };
    const std::vector<double> a = run(), b = run();
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0);
}

TEST(Runtime, DamagedCacheGivesAnErrorStatusNotAThrow) {
    Baked b = unfiltered(bake::cube_mesh(2, 0.2), soft);
    const auto dir = std::filesystem::temp_directory_path() / "stab_test_runtime";
    std::filesystem::create_directories(dir);
    const auto path = dir / "cube.stab";
    cache::write(path, b.model);
    {
        auto ok = Simulation::load(path);
        ASSERT_TRUE(ok.ok()) << ok.error().message;
        EXPECT_EQ(ok.value().tet_count(), b.model.tet_count());
    }
    std::vector<char> bytes;
    {
        std::ifstream in(path, std::ios::binary);
        bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    auto write_bytes = [&](const std::vector<char>& v) {
        std::ofstream out(path, std::ios::binary | std::ios::trunc);
        out.write(v.data(), static_cast<std::streamsize>(v.size()));
    };
    write_bytes(
        std::vector<char>(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(bytes.size() / 2)));
    auto truncated = Simulation::load(path);
    ASSERT_FALSE(truncated.ok());
    EXPECT_EQ(truncated.error().code, runtime::ErrorCode::corrupt_cache);
    EXPECT_FALSE(truncated.error().message.empty());
    std::vector<char> flipped = bytes;
    flipped[flipped.size() - 9] ^= 0x10;
    write_bytes(flipped);
    auto bad = Simulation::load(path);
    ASSERT_FALSE(bad.ok());
    EXPECT_EQ(bad.error().code, runtime::ErrorCode::corrupt_cache);
    auto missing = Simulation::load(dir / "does-not-exist.stab");
    ASSERT_FALSE(missing.ok());
    EXPECT_EQ(missing.error().code, runtime::ErrorCode::io);
    std::filesystem::remove_all(dir);
}

TEST(Runtime, StabilityRadius) {
    EXPECT_NEAR(runtime::stability_radius(Integrator::symplectic_euler, 0, 1e-3), 2.0, 1e-6);
    EXPECT_NEAR(runtime::stability_radius(Integrator::stormer_verlet, 0, 1e-3), 2.0, 1e-6);
    // Explicit mass damping in symplectic Euler: c² = 4 − 2αΔt exactly.
    EXPECT_NEAR(runtime::stability_radius(Integrator::symplectic_euler, 100, 1e-3), std::sqrt(4 - 0.2), 1e-6);
    // Störmer-Verlet as implemented (damping at vₙ in the first half kick, at v½ in the second):
    // between Klein's damped-Verlet radius 2(√(ξ²+1) − ξ), ξ = αΔt/4, and 2, and decreasing in α.
    const double xi = 100 * 1e-3 / 4;
    const double c = runtime::stability_radius(Integrator::stormer_verlet, 100, 1e-3);
    EXPECT_GT(c, 2 * (std::sqrt(xi * xi + 1) - xi));
    EXPECT_LT(c, 2.0);
    EXPECT_LT(runtime::stability_radius(Integrator::stormer_verlet, 200, 1e-3), c);
}

}  // namespace
