// SPDX-License-Identifier: MIT
// Tests of the treatments beyond the paper (docs/accuracy.md): the implicit removed stiffness converges to
// the unfiltered model as Δt → 0 and keeps the exact static answer; its certificate and the
// explicit one are sharp (a long run just inside stays bounded, just outside diverges); modal
// constraints are met by the projection; the certified selection's model is accepted and runs.

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <gtest/gtest.h>

#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/bake/spectrum.hpp"
#include "stab/element/element.hpp"
#include "stab/config.hpp"
#include "stab/runtime/simulation.hpp"
#include "test_meshes.hpp"

namespace {

using namespace stab;
using runtime::Scene;
using runtime::Simulation;
using runtime::StepStatus;

const Material wedge_material{1e4, 0.3, 0.05};

stab::Model bake_as(const TetMesh& mesh, const Material& mat, double dt, Treatment t,
                    FilterSelection sel = FilterSelection::element_bound, bake::Summary* summary = nullptr,
                    double damping = 0, Integrator integrator = Integrator::symplectic_euler) {
    bake::Settings s;
    s.integrator = integrator;
    s.material = mat;
    s.dt = dt;
    s.damping = damping;
    s.threads = 1;
    s.treatment = t;
    s.selection = sel;
    return bake::bake(mesh, s, summary);
}

double element_critical_step(const TetMesh& mesh, const Material& mat) {
    bake::Summary sum;
    bake_as(mesh, mat, 1e-9, Treatment::none, FilterSelection::element_bound, &sum);
    return sum.dt_critical_unfiltered;
}

Simulation make(stab::Model model, const Scene& scene) {
    auto r = Simulation::create(std::move(model), scene);
    if (!r.ok())
        throw std::runtime_error("create failed: " + r.error().message);
    return std::move(r).value();
}

Scene wedge_scene() {
    Scene scene;
    runtime::FixedSet ring;
    ring.selection = runtime::Selection::nodes;
    ring.nodes = {10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21};  // the outer tets hold the stack
    scene.fixed.push_back(ring);
    scene.gravity = {0, 0, -9.81};
    scene.initial_velocity = {0.2, -0.1, 1.0};
    return scene;
}

std::vector<double> positions_at(stab::Model model, Scene scene, double dt, double t_end) {
    scene.dt = dt;
    scene.force_dt = true;
    Simulation sim = make(std::move(model), scene);
    const auto steps = static_cast<std::int64_t>(std::llround(t_end / dt));
    EXPECT_EQ(sim.advance(steps), StepStatus::ok);
    return {sim.positions().begin(), sim.positions().end()};
}

double distance(const std::vector<double>& a, const std::vector<double>& b) {
    double s = 0;
    for (std::size_t i = 0; i < a.size(); ++i)
        s += (a[i] - b[i]) * (a[i] - b[i]);
    return std::sqrt(s);
}

// λmax over the free DOFs of M⁻¹(K − γ ΣΔKe) (γ = 1: M⁻¹K'; γ = 2: M⁻¹(K' − ΔK)), dense.
double certificate_lambda(const stab::Model& m, std::span<const std::uint8_t> fixed, double gamma) {
    auto corners = [&](std::size_t e) {
        element::Corners c;
        for (int k = 0; k < 4; ++k)
            for (int a = 0; a < 3; ++a)
                c(a, k) = m.rest_positions[3 * static_cast<std::size_t>(m.tets[4 * e + k]) + a];
        return c;
    };
    std::vector<std::int64_t> slot(m.tet_count(), -1);
    for (std::size_t i = 0; i < m.filtered.size(); ++i)
        slot[static_cast<std::size_t>(m.filtered[i])] = static_cast<std::int64_t>(i);
    bake::ScaledStiffness op(m.tets, m.node_mass, fixed, [&](std::size_t e) -> element::Mat12 {
        const element::Mat12 k = element::stiffness(corners(e), m.info.material);
        if (slot[e] < 0)
            return k;
        const element::Mat12 kp = Eigen::Map<const Eigen::Matrix<double, 12, 12, Eigen::RowMajor>>(
            m.filtered_stiffness.data() + 144 * static_cast<std::size_t>(slot[e]));
        return k - gamma * (k - kp);
    });
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(op.dense(), Eigen::EigenvaluesOnly);
    return es.eigenvalues().maxCoeff();
}

// ---------------------------------------------------------------------------------------------

// The implicit treatment's force pass applies each filtered element's full stiffness Ke (the
// removed part comes back in the velocity solve). Its forces must then be those of the same mesh
// unfiltered, whose block kernel computes the same linear elasticity from ∇N and the volume
// without a 12 × 12 matrix, at a seeded deformed state: linear, and corotational with each
// element's own F for its rotation, as the blocks take theirs.
TEST(ImplicitTreatment, ForcesAreThoseOfTheUnfilteredModel) {
    const TetMesh mesh = bake::wedge_stack();
    const double dt = 10 * element_critical_step(mesh, wedge_material);
    const stab::Model filtered = bake_as(mesh, wedge_material, dt, Treatment::implicit);
    ASSERT_GT(filtered.filtered.size(), 0u);
    const stab::Model plain = bake_as(mesh, wedge_material, 1e-9, Treatment::none);
    ASSERT_EQ(plain.filtered.size(), 0u);
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(-1, 1);
    std::vector<double> x = plain.rest_positions;
    const double c = std::cos(0.4), s = std::sin(0.4);
    for (std::size_t i = 0; i < x.size() / 3; ++i) {
        const double* p = &plain.rest_positions[3 * i];
        x[3 * i] = c * p[0] - s * p[1] + 0.03 * u(rng);
        x[3 * i + 1] = s * p[0] + c * p[1] + 0.03 * u(rng);
        x[3 * i + 2] = p[2] + 0.03 * u(rng);
    }
    for (const bool corotational : {false, true}) {
        std::vector<std::vector<double>> forces;
        for (const stab::Model* m : {&filtered, &plain}) {
            Scene scene;
            scene.dt = m->info.dt;  // the forces do not depend on it
            scene.fixed.clear();
            scene.corotational = corotational;
            scene.filtered_rotation = runtime::FilteredRotation::element;
            scene.filtered_treatment = runtime::FilteredTreatmentKind::implicit;
            Simulation sim = make(*m, scene);
            ASSERT_TRUE(sim.set_positions(x));
            std::vector<double> f(x.size());
            ASSERT_TRUE(sim.internal_forces(f));
            forces.push_back(f);
        }
        double diff = 0, norm = 0;
        for (std::size_t i = 0; i < x.size(); ++i) {
            diff = std::max(diff, std::abs(forces[0][i] - forces[1][i]));
            norm = std::max(norm, std::abs(forces[1][i]));
        }
        EXPECT_GT(norm, 0.0);
        EXPECT_LE(diff, 1e-11 * norm) << (corotational ? "corotational" : "linear");
    }
}

TEST(Implicit, SplitReproducesTheUnfilteredTrajectoryAsDtShrinks) {
    const TetMesh mesh = bake::wedge_stack();
    const double h = element_critical_step(mesh, wedge_material);
    const double dt0 = 10 * h;
    const stab::Model implicit = bake_as(mesh, wedge_material, dt0, Treatment::implicit);
    const stab::Model none = bake_as(mesh, wedge_material, dt0, Treatment::none);
    const stab::Model plain = bake_as(mesh, wedge_material, 0.5 * h, Treatment::none);
    ASSERT_FALSE(implicit.filtered.empty());
    ASSERT_TRUE(plain.filtered.empty());
    const double t_end = 80 * dt0;
    Scene scene = wedge_scene();
    const auto ref = positions_at(plain, scene, 0.05 * h, t_end);
    const auto start = positions_at(plain, scene, 0.05 * h, 0.0);
    const double motion = distance(ref, start);
    ASSERT_GT(motion, 1e-3);

    // The filtered elements' ΔK enters as Δt²ΔK: as Δt → 0 the split is the unfiltered model,
    // with either integrator (the fourth-order one's correction does not change that).
    double previous = 0;
    for (Integrator integrator : {Integrator::fourth_order, Integrator::symplectic_euler}) {
        scene.integrator = integrator;
        SCOPED_TRACE("integrator " + std::to_string(static_cast<int>(integrator)));
        previous = 0;
        for (double f : {1.0, 0.5, 0.25, 0.125}) {
            const double e = distance(positions_at(implicit, scene, f * dt0, t_end), ref) / motion;
            if (previous > 0) {
                EXPECT_LT(e, 0.75 * previous) << "at " << f << " dt0";
            }
            previous = e;
        }
        EXPECT_LT(previous, 0.05);
    }
    // The filter without a treatment is another model: its error does not vanish with Δt.
    const double e_none = distance(positions_at(none, scene, 0.125 * dt0, t_end), ref) / motion;
    EXPECT_GT(e_none, 3 * previous);
}

TEST(Implicit, StaticAnswerIsExact) {
    // A damped cantilever of jittered cubes, with filtered elements, settles to the unfiltered
    // linear static solution under the implicit treatment (full K in the forces); the filter alone
    // settles elsewhere.
    const TetMesh mesh = bake::box_mesh(8, 2, 2, 0.05);
    const Material mat{1e6, 0.3, 1000};
    const double h = element_critical_step(mesh, mat);
    Scene scene;
    scene.corotational = false;
    scene.gravity = {0, 0, -9.81};
    runtime::FixedSet wall;
    wall.selection = runtime::Selection::half_space;
    wall.a = {1e-9, 0, 0};
    wall.b = {1, 0, 0};
    scene.fixed.push_back(wall);
    const double damping = 40;  // about critical for the first bending mode
    scene.damping = damping;
    auto settle = [&](const stab::Model& m, double dt) {
        Scene s = scene;
        s.dt = dt;
        Simulation sim = make(m, s);
        const auto steps = static_cast<std::int64_t>(std::llround(3.0 / dt));
        EXPECT_EQ(sim.advance(steps), StepStatus::ok);
        return std::vector<double>(sim.positions().begin(), sim.positions().end());
    };
    bake::Summary sum;
    const double dt = 3 * h;
    const stab::Model imp =
        bake_as(mesh, mat, dt, Treatment::implicit, FilterSelection::element_bound, &sum, damping);
    ASSERT_GT(sum.filtered_elements, 0u);
    const auto exact =
        settle(bake_as(mesh, mat, 0.5 * h, Treatment::none, FilterSelection::element_bound, nullptr, damping),
               0.5 * h);
    std::vector<double> rest(imp.rest_positions);
    const double tip = distance(exact, rest);
    ASSERT_GT(tip, 0);
    EXPECT_LT(distance(settle(imp, dt), exact), 1e-6 * tip);
    EXPECT_GT(distance(settle(bake_as(mesh, mat, dt, Treatment::none, FilterSelection::element_bound, nullptr,
                                      damping),
                              dt),
                       exact),
              1e-3 * tip);
}

// A long linear, undamped run from random velocities at `factor` × the certificate's critical step.
StepStatus run_at(const stab::Model& m, runtime::FilteredTreatmentKind kind, runtime::ImplicitScheme scheme,
                  double dt, std::int64_t steps, double* growth,
                  Integrator integrator = Integrator::symplectic_euler) {
    Scene scene = wedge_scene();
    scene.integrator = integrator;
    scene.gravity = {0, 0, 0};
    scene.initial_velocity = {0, 0, 0};
    scene.corotational = false;  // frozen rotations: where the certificate is a theorem
    scene.filtered_treatment = kind;
    scene.implicit.scheme = scheme;
    scene.dt = dt;
    scene.force_dt = true;
    Simulation sim = make(m, scene);
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-1e-3, 1e-3);
    std::vector<double> v(3 * sim.node_count());
    for (std::size_t i = 0; i < v.size(); ++i)
        v[i] = sim.fixed_mask()[i / 3] ? 0.0 : u(rng);
    EXPECT_TRUE(sim.set_velocities(v));
    // Growth: the peak of kinetic + elastic energy over the second half of the run against the
    // first half. (The schemes conserve a modified energy with the mass M + σΔt²ΔK, so the
    // physical one swings within a bounded band; a bounded run does not grow from half to half.)
    double first = 0, second = 0;
    StepStatus s = StepStatus::ok;
    for (std::int64_t done = 0; done < steps && !runtime::is_failure(s); done += 1000) {
        s = sim.advance(1000);
        const auto e = sim.energy();
        const double total = e.kinetic + e.elastic;
        if (!std::isfinite(total))
            continue;
        (done < steps / 2 ? first : second) = std::max(done < steps / 2 ? first : second, total);
    }
    *growth = first > 0 ? second / first : 0;
    return s;
}

TEST(Implicit, CertificatesAreSharpInLongRuns) {
    const TetMesh mesh = bake::wedge_stack();
    const double dt0 = 10 * element_critical_step(mesh, wedge_material);
    const stab::Model m = bake_as(mesh, wedge_material, dt0, Treatment::implicit);
    std::vector<std::uint8_t> fixed(m.node_count(), 0);
    for (int i = 10; i <= 21; ++i)
        fixed[static_cast<std::size_t>(i)] = 1;

    struct Case {
        runtime::FilteredTreatmentKind kind;
        runtime::ImplicitScheme scheme;
        double gamma;  // the certificate operator is K − γ ΣΔKe, γ = σc²
    };
    using K = runtime::FilteredTreatmentKind;
    using S = runtime::ImplicitScheme;
    for (const Case& c : {Case{K::implicit, S::trapezoidal, 1.0}, Case{K::implicit, S::midpoint, 2.0},
                          Case{K::implicit, S::backward, 2.0}, Case{K::implicit, S::damped, 2.0},
                          Case{K::none, S::trapezoidal, 1.0}}) {
        const double lambda = certificate_lambda(m, fixed, c.gamma);
        ASSERT_GT(lambda, 0);
        const double dt_c = 2 / std::sqrt(lambda);  // undamped: c = 2
        SCOPED_TRACE("scheme " + std::to_string(static_cast<int>(c.scheme)) + ", gamma " +
                     std::to_string(c.gamma));
        double inside = 0, outside = 0;
        const StepStatus in = run_at(m, c.kind, c.scheme, 0.98 * dt_c, 100000, &inside);
        EXPECT_EQ(in, StepStatus::ok);
        EXPECT_LT(inside, 1.5) << "energy does not grow over 1e5 steps just inside";
        const StepStatus out = run_at(m, c.kind, c.scheme, 1.03 * dt_c, 100000, &outside);
        EXPECT_TRUE(runtime::is_failure(out)) << "just outside must diverge, energy grew " << outside;
    }
}

TEST(Implicit, MidpointDampedAndBackwardNeedAStabilityRadiusOfAtLeastSqrt2) {
    const TetMesh mesh = bake::wedge_stack();
    const double h = element_critical_step(mesh, wedge_material);
    const double dt = 10 * h, damping = 1.5 / dt;  // symplectic Euler: c = √(4 − 2αΔt) = 1 < √2
    const stab::Model m = bake_as(mesh, wedge_material, dt, Treatment::implicit,
                                  FilterSelection::element_bound, nullptr, damping);
    Scene scene = wedge_scene();
    scene.damping = damping;
    EXPECT_TRUE(Simulation::create(m, scene).ok()) << "the trapezoidal scheme has no such limit";
    for (const auto scheme : {runtime::ImplicitScheme::midpoint, runtime::ImplicitScheme::damped,
                              runtime::ImplicitScheme::backward}) {
        scene.implicit.scheme = scheme;
        auto r = Simulation::create(m, scene);
        ASSERT_FALSE(r.ok());
        EXPECT_NE(r.error().message.find("sqrt(2)"), std::string::npos) << r.error().message;
    }
}

TEST(Implicit, DampedSchemeRefusesARetentionOutsideZeroToOne) {
    const TetMesh mesh = bake::wedge_stack();
    const stab::Model m =
        bake_as(mesh, wedge_material, 10 * element_critical_step(mesh, wedge_material), Treatment::implicit);
    Scene scene = wedge_scene();
    scene.implicit.scheme = runtime::ImplicitScheme::damped;
    for (const double retention : {0.0, -0.5, 1.5, std::nan("")}) {
        scene.implicit.retention = retention;
        auto r = Simulation::create(m, scene);
        ASSERT_FALSE(r.ok()) << retention;
        EXPECT_NE(r.error().message.find("retention"), std::string::npos) << r.error().message;
    }
    scene.implicit.retention = 1.0;  // the midpoint scheme
    EXPECT_TRUE(Simulation::create(m, scene).ok());
}

TEST(Implicit, BothSolversGiveTheSameTrajectory) {
    if (!STAB_WITH_CHOLMOD)
        GTEST_SKIP() << "built without CHOLMOD: the CG solver alone";
    const TetMesh mesh = bake::wedge_stack();
    const double dt0 = 10 * element_critical_step(mesh, wedge_material);
    const stab::Model m = bake_as(mesh, wedge_material, dt0, Treatment::implicit);
    // The fourth-order integrator solves twice a step, CHOLMOD reusing the factor of the force pass.
    for (Integrator integrator : {Integrator::symplectic_euler, Integrator::fourth_order}) {
        SCOPED_TRACE("integrator " + std::to_string(static_cast<int>(integrator)));
        Scene a = wedge_scene();
        a.integrator = integrator;
        a.implicit.solver = runtime::ImplicitSolver::cholmod;
        Scene b = a;
        b.implicit.solver = runtime::ImplicitSolver::cg;
        b.implicit.cg_tolerance = 1e-13;
        Simulation sa = make(m, a), sb = make(m, b);
        EXPECT_TRUE(sa.phases().implicit);
        EXPECT_TRUE(sa.phases().cholmod);
        EXPECT_FALSE(sb.phases().cholmod);
        EXPECT_FALSE(sa.phases().projection);
        ASSERT_EQ(sa.advance(500), StepStatus::ok);
        ASSERT_EQ(sb.advance(500), StepStatus::ok);
        // One factorisation a force pass, whichever integrator (Verlet's form: one pass more than steps).
        EXPECT_EQ(sa.totals().projection_factorizations, integrator == Integrator::fourth_order ? 501 : 500);
        const std::vector<double> xa(sa.positions().begin(), sa.positions().end()),
            xb(sb.positions().begin(), sb.positions().end());
        const std::vector<double> rest(m.rest_positions);
        EXPECT_LT(distance(xa, xb), 1e-8 * distance(xa, rest));
    }
}

// The capacitance preconditioner is the exact inverse of the system it was factorised for (the
// Woodbury identity on M + U Uᵀ): a solve on a fresh factor meets the stop at its start, and the
// factor is remade when a solve needs more than one CG iteration, so the solves average
// two iterations at most where block-Jacobi CG takes several, on the same trajectory. With each
// element's own rotation (the plain columns) and the corners' (the folded ones, the default),
// with symplectic Euler and the fourth-order integrator (two solves a step); rotations from the
// patch are refused by name.
TEST(Implicit, TheCapacitancePreconditionerSolvesAtItsStartWhenFresh) {
    const TetMesh mesh = bake::wedge_stack();
    const double dt0 = 10 * element_critical_step(mesh, wedge_material);
    const stab::Model m = bake_as(mesh, wedge_material, dt0, Treatment::implicit);
    ASSERT_GT(m.filtered.size(), 0u);
    for (const auto rotation : {runtime::FilteredRotation::corners, runtime::FilteredRotation::element})
        for (const Integrator integrator : {Integrator::symplectic_euler, Integrator::fourth_order}) {
            SCOPED_TRACE("rotation " + std::to_string(static_cast<int>(rotation)) + ", integrator " +
                         std::to_string(static_cast<int>(integrator)));
            Scene a = wedge_scene();
            a.integrator = integrator;
            a.filtered_rotation = rotation;
            a.implicit.solver = runtime::ImplicitSolver::cg;
            a.implicit.cg_tolerance = 1e-12;
            Scene b = a;
            b.implicit.preconditioner = runtime::ImplicitPreconditioner::capacitance;
            Simulation sa = make(m, a), sb = make(m, b);
            if (integrator == Integrator::symplectic_euler) {  // one solve, on the first factor
                ASSERT_EQ(sb.step(), StepStatus::ok);
                EXPECT_EQ(sb.last_step().projection_iterations, 1);
                ASSERT_EQ(sa.step(), StepStatus::ok);
            }
            constexpr int steps = 500;
            ASSERT_EQ(sa.advance(steps), StepStatus::ok);
            ASSERT_EQ(sb.advance(steps), StepStatus::ok);
            // The fourth-order integrator solves for the acceleration of every force pass (one more
            // than steps, as in BothSolversGiveTheSameTrajectory) and for each step's velocity;
            // symplectic Euler once a step, the first one's included.
            const int solves = integrator == Integrator::fourth_order ? 2 * steps + 1 : steps + 1;
            EXPECT_LE(sb.totals().projection_iterations, 2 * solves);
            EXPECT_GT(sa.totals().projection_iterations, 2 * sb.totals().projection_iterations);
            EXPECT_EQ(sb.totals().projection_not_converged, 0);
            EXPECT_EQ(sb.totals().projection_factorizations, 0);  // no fallback to CHOLMOD
            const std::vector<double> xa(sa.positions().begin(), sa.positions().end()),
                xb(sb.positions().begin(), sb.positions().end());
            const std::vector<double> rest(m.rest_positions);
            EXPECT_LT(distance(xa, xb), 1e-8 * distance(xa, rest));
            if (integrator == Integrator::symplectic_euler) {  // a new state gets a fresh factor
                ASSERT_TRUE(sb.set_positions(rest));
                ASSERT_EQ(sb.step(), StepStatus::ok);
                EXPECT_EQ(sb.last_step().projection_iterations, 1);
            }
        }
    Scene patch = wedge_scene();
    patch.filtered_rotation = runtime::FilteredRotation::patch;
    patch.implicit.preconditioner = runtime::ImplicitPreconditioner::capacitance;
    const auto refused = Simulation::create(m, patch);
    ASSERT_FALSE(refused.ok());
    EXPECT_NE(refused.error().message.find("capacitance preconditioner"), std::string::npos)
        << refused.error().message;
}

TEST(Implicit, ModalConstraintsAreMetByTheProjection) {
    const TetMesh mesh = bake::wedge_stack();
    const double dt0 = 10 * element_critical_step(mesh, wedge_material);
    bake::Summary sum;
    const stab::Model m = bake_as(mesh, wedge_material, dt0, Treatment::modal_constraints,
                                  FilterSelection::element_bound, &sum);
    ASSERT_GT(sum.modal_constraints, 0u);
    EXPECT_EQ(sum.modal_constraints, sum.filtered_modes);
    Scene scene = wedge_scene();
    scene.projection.tolerance = 1e-8;
    Simulation sim = make(m, scene);
    EXPECT_TRUE(sim.phases().projection);
    EXPECT_EQ(sim.constraint_count(), sum.modal_constraints);
    for (int i = 0; i < 20; ++i) {
        ASSERT_EQ(sim.advance(500), StepStatus::ok);
        EXPECT_LT(sim.last_step().max_violation, 1e-8);
    }
    EXPECT_EQ(sim.totals().projection_not_converged, 0);
}

TEST(Implicit, CertifiedModelsRunEveryTreatmentButNeedTheirFixedNodes) {
    const TetMesh mesh = bake::wedge_stack();
    const double dt0 = 5 * element_critical_step(mesh, wedge_material);
    const TetMesh held = test::held_wedge_stack();
    bake::Summary sum;
    const stab::Model m =
        bake_as(held, wedge_material, dt0, Treatment::implicit, FilterSelection::certified, &sum);
    EXPECT_LT(sum.filtered_elements, sum.candidates);
    Scene scene = wedge_scene();
    for (auto kind : {runtime::FilteredTreatmentKind::baked, runtime::FilteredTreatmentKind::none}) {
        scene.filtered_treatment = kind;
        Simulation sim = make(m, scene);
        EXPECT_EQ(sim.advance(5000), StepStatus::ok);
    }
    Scene fewer = wedge_scene();
    fewer.fixed[0].nodes.pop_back();  // frees a node the certificate held fixed
    auto refused = Simulation::create(m, fewer);
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.error().code, runtime::ErrorCode::unstable_step);
    EXPECT_NE(refused.error().message.find("fixed in the bake"), std::string::npos)
        << refused.error().message;
}

// The health check and StepStats count the scheme's added inertia ½ σΔt² vᵀ ΔK_rot v: at rest
// (Re = I) it is ½ · ½ Δt² Σe veᵀ (Ke − K'e) ve for the midpoint scheme, from the cache's K'e
// and a dense Ke, whatever the low-rank form the runtime keeps.
TEST(Implicit, AddedKineticEnergyIsTheSchemesExtraInertia) {
    const TetMesh mesh = bake::wedge_stack();
    const double dt0 = 10 * element_critical_step(mesh, wedge_material);
    const stab::Model m = bake_as(mesh, wedge_material, dt0, Treatment::implicit);
    ASSERT_GT(m.filtered.size(), 0u);
    Scene scene;
    scene.implicit.scheme = runtime::ImplicitScheme::midpoint;
    Simulation sim = make(m, scene);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
    std::vector<double> v(m.rest_positions.size());
    for (auto& x : v)
        x = u(rng);
    ASSERT_TRUE(sim.set_velocities(v));
    double expected = 0;
    for (std::size_t i = 0; i < m.filtered.size(); ++i) {
        const auto e = static_cast<std::size_t>(m.filtered[i]);
        element::Corners c;
        Eigen::Matrix<double, 12, 1> ve;
        for (int k = 0; k < 4; ++k) {
            const auto node = static_cast<std::size_t>(m.tets[4 * e + static_cast<std::size_t>(k)]);
            for (int a = 0; a < 3; ++a) {
                c(a, k) = m.rest_positions[3 * node + static_cast<std::size_t>(a)];
                ve(3 * k + a) = v[3 * node + static_cast<std::size_t>(a)];
            }
        }
        const element::Mat12 kp = Eigen::Map<const Eigen::Matrix<double, 12, 12, Eigen::RowMajor>>(
            m.filtered_stiffness.data() + 144 * i);
        expected += ve.dot((element::stiffness(c, m.info.material) - kp) * ve);
    }
    expected *= 0.5 * 0.5 * sim.dt() * sim.dt();
    const auto energy = sim.energy();
    EXPECT_GT(expected, 0.0);
    EXPECT_NEAR(energy.added_kinetic, expected, 1e-9 * expected);
    // A rigid translation has no removed-stiffness energy.
    std::vector<double> rigid(v.size());
    for (std::size_t i = 0; i < rigid.size(); ++i)
        rigid[i] = i % 3 == 0 ? 1.0 : 0.0;
    ASSERT_TRUE(sim.set_velocities(rigid));
    EXPECT_LE(sim.energy().added_kinetic, 1e-12 * expected);
    // The other treatments add nothing.
    Scene none = scene;
    none.filtered_treatment = runtime::FilteredTreatmentKind::none;
    Simulation plain = make(m, none);
    ASSERT_TRUE(plain.set_velocities(v));
    EXPECT_EQ(plain.energy().added_kinetic, 0.0);
}

// The health check takes the added kinetic energy from the step's velocity solve, whose folded
// columns (the corners' rotation with its levers) it reuses; Simulation::energy() makes the
// rotations and levers anew at the positions it is given. At the positions the step's solve
// saw, with the velocity it ended with, the two agree to rounding.
TEST(Implicit, AddedKineticEnergyOfTheHealthCheckIsThatOfTheStepsSolve) {
    const TetMesh mesh = bake::wedge_stack();
    const double dt0 = 10 * element_critical_step(mesh, wedge_material);
    const stab::Model m = bake_as(mesh, wedge_material, dt0, Treatment::implicit);
    ASSERT_GT(m.filtered.size(), 0u);
    Scene scene;  // corotational, the corners' rotation, symplectic Euler
    scene.gravity = {0, 0, -9.81};
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-1, 1);
    std::vector<double> v(m.rest_positions.size());
    for (double& x : v)
        x = 0.05 * u(rng);
    Simulation sim = make(m, scene);
    ASSERT_TRUE(sim.set_velocities(v));
    for (int i = 0; i < 19; ++i)
        ASSERT_EQ(sim.step(), runtime::StepStatus::ok);
    const std::vector<double> x_n(sim.positions().begin(), sim.positions().end());
    ASSERT_EQ(sim.step(), runtime::StepStatus::ok);
    const double of_solve = sim.last_step().added_kinetic_energy;
    const std::vector<double> v_end(sim.velocities().begin(), sim.velocities().end());
    ASSERT_TRUE(sim.set_positions(x_n));
    ASSERT_TRUE(sim.set_velocities(v_end));
    const double anew = sim.energy().added_kinetic;
    EXPECT_GT(anew, 0.0);
    EXPECT_NEAR(of_solve, anew, 1e-12 * anew);  // without the levers: 9e-6
}

// ---------------------------------------------------------------------------------------------
// The fourth-order integrator (docs/accuracy.md, "Fourth-order integrator").

TEST(FourthOrder, StabilityRadiusIsSqrt12AndDampingDoesNotLowerIt) {
    EXPECT_NEAR(runtime::stability_radius(Integrator::fourth_order, 0, 1e-3), std::sqrt(12.0), 1e-6);
    for (double damping : {1.0, 100.0, 1000.0})
        EXPECT_GE(runtime::stability_radius(Integrator::fourth_order, damping, 1e-3), std::sqrt(12.0) - 1e-6)
            << damping;
}

// Trajectory of the plain (unfiltered, linear) wedge stack at dt, as positions every `every` steps.
std::vector<std::vector<double>> trajectory(const stab::Model& m, Scene scene, double dt, double t_end,
                                            int every) {
    scene.dt = dt;
    scene.force_dt = true;
    Simulation sim = make(m, scene);
    std::vector<std::vector<double>> out{{sim.positions().begin(), sim.positions().end()}};
    const auto samples = static_cast<std::int64_t>(std::llround(t_end / (dt * every)));
    for (std::int64_t k = 0; k < samples; ++k) {
        EXPECT_EQ(sim.advance(every), StepStatus::ok);
        out.emplace_back(sim.positions().begin(), sim.positions().end());
    }
    return out;
}

// stab-bench's trajectory error (docs/stab-bench.md): mass-weighted RMS of the position difference over the
// trajectory, relative to the reference's RMS displacement.
double trajectory_error(const std::vector<std::vector<double>>& a,
                        const std::vector<std::vector<double>>& ref, const std::vector<double>& mass) {
    double num = 0, den = 0;
    const std::size_t n = std::min(a.size(), ref.size());
    for (std::size_t t = 0; t < n; ++t)
        for (std::size_t j = 0; j < a[t].size(); ++j) {
            const double m = mass[j / 3], d = a[t][j] - ref[t][j], u = ref[t][j] - ref[0][j];
            num += m * d * d;
            den += m * u * u;
        }
    return std::sqrt(num / den);
}

TEST(FourthOrder, ConvergesAtFourthOrderWhereVerletConvergesAtSecond) {
    const TetMesh mesh = bake::wedge_stack();
    const double h = element_critical_step(mesh, wedge_material);
    const stab::Model plain = bake_as(mesh, wedge_material, 0.5 * h, Treatment::none);
    ASSERT_TRUE(plain.filtered.empty());
    Scene scene = wedge_scene();
    scene.corotational = false;  // linear: the orders are theorems there
    const double dt = 0.8 * h, t_end = 200 * dt;
    scene.integrator = Integrator::fourth_order;
    const auto ref = trajectory(plain, scene, dt / 32, t_end, 32);
    for (Integrator integrator : {Integrator::fourth_order, Integrator::stormer_verlet}) {
        scene.integrator = integrator;
        const double e1 = trajectory_error(trajectory(plain, scene, dt, t_end, 1), ref, plain.node_mass);
        const double e2 = trajectory_error(trajectory(plain, scene, dt / 2, t_end, 2), ref, plain.node_mass);
        ASSERT_GT(e2, 0);
        const double ratio = e1 / e2;  // 16 for fourth order, 4 for second
        if (integrator == Integrator::fourth_order) {
            EXPECT_GT(ratio, 12) << "fourth order: halving Δt divides the error by about 16 (" << e1 << " -> "
                                 << e2 << ")";
        } else {
            EXPECT_GT(ratio, 3);
            EXPECT_LT(ratio, 5) << "Störmer-Verlet is second order (" << e1 << " -> " << e2 << ")";
        }
    }
}

TEST(FourthOrder, CertificatesAreSharpInLongRuns) {
    // λmax(M̃⁻¹K) Δt² ≤ 12 with M̃ = M + σΔt²ΔK, i.e. λmax(M⁻¹(K − 12σ ΣΔKe)) ≤ 12/Δt²:
    // γ = 12σ = 1 for trapezoidal (σ = 1/c² = 1/12: the filter's own certificate), 6 for midpoint.
    const TetMesh mesh = bake::wedge_stack();
    const double dt0 = 10 * element_critical_step(mesh, wedge_material);
    const stab::Model m = bake_as(mesh, wedge_material, dt0, Treatment::implicit,
                                  FilterSelection::element_bound, nullptr, 0, Integrator::fourth_order);
    ASSERT_FALSE(m.filtered.empty());
    std::vector<std::uint8_t> fixed(m.node_count(), 0);
    for (int i = 10; i <= 21; ++i)
        fixed[static_cast<std::size_t>(i)] = 1;
    using K = runtime::FilteredTreatmentKind;
    using S = runtime::ImplicitScheme;
    struct Case {
        K kind;
        S scheme;
        double gamma;
    };
    for (const Case& c : {Case{K::implicit, S::trapezoidal, 1.0}, Case{K::implicit, S::midpoint, 6.0},
                          Case{K::none, S::trapezoidal, 1.0}}) {
        const double lambda = certificate_lambda(m, fixed, c.gamma);
        ASSERT_GT(lambda, 0);
        const double dt_c = std::sqrt(12.0 / lambda);
        SCOPED_TRACE("scheme " + std::to_string(static_cast<int>(c.scheme)) + ", gamma " +
                     std::to_string(c.gamma));
        double inside = 0, outside = 0;
        EXPECT_EQ(run_at(m, c.kind, c.scheme, 0.98 * dt_c, 100000, &inside, Integrator::fourth_order),
                  StepStatus::ok);
        EXPECT_LT(inside, 1.5) << "energy does not grow over 1e5 steps just inside";
        const StepStatus out =
            run_at(m, c.kind, c.scheme, 1.03 * dt_c, 100000, &outside, Integrator::fourth_order);
        EXPECT_TRUE(runtime::is_failure(out)) << "just outside must diverge, energy grew " << outside;
    }
}

TEST(FourthOrder, WedgeStackAtThePapersStepIsWithinThreePercent) {
    // The accuracy target of docs/accuracy.md: the damped stack hanging under gravity at the paper's 0.7 ms
    // (2.25× the unfiltered global step with c = 2), with the implicit treatment. Störmer-Verlet's own
    // dispersion of the resolved modes is above it; the fourth-order correction removes it.
    const TetMesh mesh = bake::wedge_stack();
    const double dt = 7e-4, damping = 5, t_end = 2;
    Scene scene = wedge_scene();
    scene.initial_velocity = {0, 0, 0};
    scene.damping = damping;
    const stab::Model plain =
        bake_as(mesh, wedge_material, 1e-5, Treatment::none, FilterSelection::element_bound, nullptr, damping,
                Integrator::fourth_order);
    ASSERT_TRUE(plain.filtered.empty());
    scene.integrator = Integrator::fourth_order;
    const auto ref = trajectory(plain, scene, dt / 28, t_end, 28);
    double error[2] = {};
    int k = 0;
    for (Integrator integrator : {Integrator::fourth_order, Integrator::stormer_verlet}) {
        const stab::Model m = bake_as(mesh, wedge_material, dt, Treatment::implicit,
                                      FilterSelection::element_bound, nullptr, damping, integrator);
        ASSERT_FALSE(m.filtered.empty());
        scene.integrator = integrator;
        error[k++] = trajectory_error(trajectory(m, scene, dt, t_end, 1), ref, plain.node_mass);
    }
    EXPECT_LT(error[0], 0.03) << "fourth order";
    EXPECT_LT(5 * error[0], error[1]) << "fourth order " << error[0] << ", Störmer-Verlet " << error[1];
}

TEST(FourthOrder, BackwardAndDampedSchemesAreRefusedWithIt) {
    const TetMesh mesh = bake::wedge_stack();
    const double dt = 10 * element_critical_step(mesh, wedge_material);
    const stab::Model m = bake_as(mesh, wedge_material, dt, Treatment::implicit,
                                  FilterSelection::element_bound, nullptr, 0, Integrator::fourth_order);
    Scene scene = wedge_scene();
    scene.integrator = Integrator::fourth_order;
    EXPECT_TRUE(Simulation::create(m, scene).ok()) << "the automatic scheme is midpoint with it";
    for (const auto scheme : {runtime::ImplicitScheme::backward, runtime::ImplicitScheme::damped}) {
        scene.implicit.scheme = scheme;
        auto r = Simulation::create(m, scene);
        ASSERT_FALSE(r.ok());
        EXPECT_EQ(r.error().code, runtime::ErrorCode::invalid_scene);
        EXPECT_NE(r.error().message.find("fourth-order"), std::string::npos) << r.error().message;
    }
}

}  // namespace
