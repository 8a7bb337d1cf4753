// SPDX-License-Identifier: MIT
// The filtered elements' rotations taken from their patch (FilteredRotation::patch) or from their
// own corners' shape match (FilteredRotation::corners, the default): the forces are the gradient
// of the energy the runtime reports, rotation's derivative included, so they conserve linear and
// angular momentum (docs/stability.md, "Rotations from the patch", "Rotations from the corners").
#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/runtime/simulation.hpp"

namespace {

using namespace stab;
using runtime::Scene;
using runtime::Simulation;

// The largest |a − b| and the largest |a| over two vectors of the same size.
struct Difference {
    double diff = 0, norm = 0;
};
Difference max_difference(const std::vector<double>& a, const std::vector<double>& b) {
    Difference d;
    for (std::size_t i = 0; i < a.size(); ++i) {
        d.diff = std::max(d.diff, std::abs(a[i] - b[i]));
        d.norm = std::max(d.norm, std::abs(a[i]));
    }
    return d;
}

// The wedge stack (or `mesh`) baked with the filter at 10 × its element-bound step: every wedge
// filtered.
stab::Model filtered_wedges(const TetMesh& mesh = bake::wedge_stack()) {
    bake::Settings s;
    s.material = {1e4, 0.3, 0.05};
    s.threads = 1;
    s.dt = 1e-9;
    bake::Summary sum;
    bake::bake(mesh, s, &sum);
    s.dt = 10 * sum.dt_critical_unfiltered;
    s.treatment = Treatment::none;
    return bake::bake(mesh, s);
}

Simulation patch_simulation(const stab::Model& model,
                            runtime::FilteredTreatmentKind treatment = runtime::FilteredTreatmentKind::none,
                            runtime::FilteredRotation rotation = runtime::FilteredRotation::patch,
                            runtime::ImplicitSolver solver = runtime::ImplicitSolver::cholmod) {
    Scene scene;
    scene.dt = model.info.dt;
    scene.filtered_treatment = treatment;
    scene.implicit.solver = solver;  // CHOLMOD: exact solves, conservation to rounding
    scene.implicit.cg_tolerance = 1e-13;
    scene.filtered_rotation = rotation;
    scene.rotation_iterations = 16;  // converged polar factors: the gradient is that of the exact energy
    scene.fixed.clear();
    auto r = Simulation::create(model, scene);
    if (!r.ok())
        throw std::runtime_error(r.error().message);
    return std::move(r).value();
}

// A large deformation on top of a rigid rotation by about 0.7 rad.
std::vector<double> deformed(const stab::Model& model, std::mt19937& rng, double amplitude) {
    std::uniform_real_distribution<double> u(-1, 1);
    const double c = std::cos(0.7), s = std::sin(0.7);
    std::vector<double> x(model.rest_positions.size());
    for (std::size_t i = 0; i < x.size() / 3; ++i) {
        const double* p = &model.rest_positions[3 * i];
        x[3 * i] = c * p[0] - s * p[1] + amplitude * u(rng);
        x[3 * i + 1] = s * p[0] + c * p[1] + amplitude * u(rng);
        x[3 * i + 2] = p[2] + amplitude * u(rng);
    }
    return x;
}

// The simulation set to a deformed state (a seeded deformation of `amplitude`) and its forces.
struct Deformed {
    Simulation sim;
    std::vector<double> x, f;
};
Deformed deformed_state(const stab::Model& model, unsigned seed, double amplitude, std::mt19937& rng,
                        runtime::FilteredTreatmentKind treatment = runtime::FilteredTreatmentKind::none,
                        runtime::FilteredRotation rotation = runtime::FilteredRotation::patch,
                        runtime::ImplicitSolver solver = runtime::ImplicitSolver::cholmod) {
    rng.seed(seed);
    Deformed d{patch_simulation(model, treatment, rotation, solver), deformed(model, rng, amplitude), {}};
    EXPECT_TRUE(d.sim.set_positions(d.x));
    d.f.resize(d.x.size());
    EXPECT_TRUE(d.sim.internal_forces(d.f));
    return d;
}

double elastic_at(Simulation& sim, const std::vector<double>& x) {
    EXPECT_TRUE(sim.set_positions(x));
    return sim.energy().elastic;
}

}  // namespace

// The filter alone's forces against a central difference of its energy along random directions.
void expect_forces_are_the_gradient(runtime::FilteredRotation rotation) {
    const stab::Model model = filtered_wedges();
    ASSERT_GT(model.filtered.size(), 0u);
    std::mt19937 rng;
    auto [sim, x, f] = deformed_state(model, 7, 0.05, rng, runtime::FilteredTreatmentKind::none, rotation);
    std::normal_distribution<double> n(0, 1);
    for (int trial = 0; trial < 5; ++trial) {
        std::vector<double> d(x.size());
        for (auto& v : d)
            v = n(rng);
        const double h = 1e-6;
        std::vector<double> xp = x, xm = x;
        double fd = 0;
        for (std::size_t i = 0; i < x.size(); ++i) {
            xp[i] += h * d[i];
            xm[i] -= h * d[i];
            fd -= f[i] * d[i];
        }
        const double slope = (elastic_at(sim, xp) - elastic_at(sim, xm)) / (2 * h);
        EXPECT_NEAR(slope, fd, 1e-6 * std::abs(fd)) << "direction " << trial;
    }
}

TEST(PatchRotation, FilteredForcesAreTheGradientOfTheEnergy) {
    expect_forces_are_the_gradient(runtime::FilteredRotation::patch);
}
TEST(CornerRotation, FilteredForcesAreTheGradientOfTheEnergy) {
    expect_forces_are_the_gradient(runtime::FilteredRotation::corners);
}

// The forces of `treatment` at a seeded deformed state carry no net force (to 1e-12 of Σ |f||x|)
// and no net torque (to 1e-10).
void expect_no_net_force_or_torque(runtime::FilteredTreatmentKind treatment,
                                   runtime::FilteredRotation rotation = runtime::FilteredRotation::patch) {
    const stab::Model model = filtered_wedges();
    std::mt19937 rng;
    const auto [sim, x, f] = deformed_state(model, 11, 0.1, rng, treatment, rotation);
    double net[3] = {}, torque[3] = {}, scale = 0;
    for (std::size_t i = 0; i < x.size() / 3; ++i) {
        const double* p = &x[3 * i];
        const double* fi = &f[3 * i];
        for (int a = 0; a < 3; ++a)
            net[a] += fi[a];
        torque[0] += p[1] * fi[2] - p[2] * fi[1];
        torque[1] += p[2] * fi[0] - p[0] * fi[2];
        torque[2] += p[0] * fi[1] - p[1] * fi[0];
        scale += std::sqrt(fi[0] * fi[0] + fi[1] * fi[1] + fi[2] * fi[2]) *
                 std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    }
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(net[a], 0, 1e-12 * scale);
        EXPECT_NEAR(torque[a], 0, 1e-10 * scale) << "axis " << a;
    }
}

TEST(PatchRotation, FilteredForcesHaveNoNetForceOrTorque) {
    expect_no_net_force_or_torque(runtime::FilteredTreatmentKind::none);
}

// The implicit treatment's forces use the full Ke, and so does the patch rotation's torque: they
// are the gradient of the unfiltered energy in the patch frames, with no net force or torque.
TEST(PatchRotation, ImplicitTreatmentForcesHaveNoNetForceOrTorque) {
    expect_no_net_force_or_torque(runtime::FilteredTreatmentKind::implicit);
}
TEST(CornerRotation, FilteredForcesHaveNoNetForceOrTorque) {
    expect_no_net_force_or_torque(runtime::FilteredTreatmentKind::none, runtime::FilteredRotation::corners);
    expect_no_net_force_or_torque(runtime::FilteredTreatmentKind::implicit,
                                  runtime::FilteredRotation::corners);
}

// The velocity solve's matrix Σ Jeᵀ ΔKe Je, with the patch rotation's derivative in Je, annihilates
// the rigid motions of the deformed state, so its correction carries no net force or torque: a
// free, deformed, spinning body keeps its linear and angular momentum step after step (exactly,
// with the direct solver). Without the derivative (the corners' Re ΔKe Reᵀ alone) a deformed
// element's rigid rotation reads as removed-mode velocity and the correction turns the body.
void expect_momentum_kept(runtime::FilteredRotation rotation) {
    const stab::Model model = filtered_wedges();
    std::mt19937 rng;
    auto d = deformed_state(model, 5, 0.05, rng, runtime::FilteredTreatmentKind::implicit, rotation);
    const std::size_t n = d.x.size() / 3;
    std::normal_distribution<double> noise(0, 1);
    std::vector<double> v(d.x.size());
    for (std::size_t i = 0; i < n; ++i) {  // a spin about z plus noise
        const double* p = &d.x[3 * i];
        v[3 * i] = -p[1] + 0.05 * noise(rng);
        v[3 * i + 1] = p[0] + 0.05 * noise(rng);
        v[3 * i + 2] = 0.05 * noise(rng);
    }
    ASSERT_TRUE(d.sim.set_velocities(v));
    auto momenta = [&](double lin[3], double ang[3], double& scale) {
        const auto x = d.sim.positions();
        const auto u = d.sim.velocities();
        scale = 0;
        for (int a = 0; a < 3; ++a)
            lin[a] = ang[a] = 0;
        for (std::size_t i = 0; i < n; ++i) {
            const double m = model.node_mass[i];
            const double* p = &x[3 * i];
            const double* w = &u[3 * i];
            for (int a = 0; a < 3; ++a)
                lin[a] += m * w[a];
            ang[0] += m * (p[1] * w[2] - p[2] * w[1]);
            ang[1] += m * (p[2] * w[0] - p[0] * w[2]);
            ang[2] += m * (p[0] * w[1] - p[1] * w[0]);
            scale += m * std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) *
                     (1 + std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]));
        }
    };
    double lin0[3], ang0[3], scale = 0;
    momenta(lin0, ang0, scale);
    for (int step = 0; step < 40; ++step)
        ASSERT_FALSE(runtime::is_failure(d.sim.step())) << "step " << step;
    double lin[3], ang[3], unused = 0;
    momenta(lin, ang, unused);
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(lin[a], lin0[a], 1e-10 * scale) << "axis " << a;
        EXPECT_NEAR(ang[a], ang0[a], 1e-10 * scale) << "axis " << a;
    }
}

TEST(PatchRotation, ImplicitTreatmentKeepsLinearAndAngularMomentum) {
    expect_momentum_kept(runtime::FilteredRotation::patch);
}
TEST(CornerRotation, ImplicitTreatmentKeepsLinearAndAngularMomentum) {
    expect_momentum_kept(runtime::FilteredRotation::corners);
}

// With the corners' rotations the CG runs the plain kernels on columns that hold the rotation's
// derivative at the element's own corners; CHOLMOD assembles the same matrix from the patch
// terms. Both solves of the same deformed, spinning state agree to the CG's tolerance.
TEST(CornerRotation, TheCgOnFoldedColumnsSolvesWhatCholmodSolves) {
    const stab::Model model = filtered_wedges();
    std::vector<std::vector<double>> after;
    for (const auto solver : {runtime::ImplicitSolver::cholmod, runtime::ImplicitSolver::cg}) {
        std::mt19937 rng;
        auto d = deformed_state(model, 5, 0.05, rng, runtime::FilteredTreatmentKind::implicit,
                                runtime::FilteredRotation::corners, solver);
        std::vector<double> v(d.x.size());
        for (std::size_t i = 0; i < v.size() / 3; ++i) {
            v[3 * i] = -d.x[3 * i + 1];
            v[3 * i + 1] = d.x[3 * i];
        }
        ASSERT_TRUE(d.sim.set_velocities(v));
        ASSERT_FALSE(runtime::is_failure(d.sim.step()));
        const auto u = d.sim.velocities();
        after.emplace_back(u.begin(), u.end());
    }
    const Difference d = max_difference(after[0], after[1]);
    EXPECT_GT(d.norm, 0.1);
    EXPECT_LE(d.diff, 1e-8 * d.norm);
}

// The runtime turns the corner groups in vector lanes, four at a time, and the last few one by
// one. The wedge stack's six wedges, filtered, fill one lane and leave two; with the tets in
// reverse order the two left over go into the lane instead. The forces and the energy of a
// deformed, turned state are the same either way, to rounding.
TEST(CornerRotation, FilteredForcesDoNotDependOnTheElementOrder) {
    const TetMesh mesh = bake::wedge_stack();
    TetMesh reversed = mesh;
    std::reverse(reversed.tets.begin(), reversed.tets.end());
    std::vector<std::vector<double>> forces;
    std::vector<double> energy;
    for (const TetMesh* m : {&mesh, static_cast<const TetMesh*>(&reversed)}) {
        const stab::Model model = filtered_wedges(*m);
        ASSERT_EQ(model.filtered.size(), 6u);
        std::mt19937 rng;
        auto d = deformed_state(model, 3, 0.05, rng, runtime::FilteredTreatmentKind::none,
                                runtime::FilteredRotation::corners);
        forces.push_back(d.f);
        energy.push_back(d.sim.energy().elastic);
    }
    const Difference d = max_difference(forces[0], forces[1]);
    EXPECT_GT(d.norm, 0.0);
    EXPECT_LE(d.diff, 1e-12 * d.norm);
    EXPECT_GT(energy[0], 0.0);
    EXPECT_NEAR(energy[0], energy[1], 1e-12 * energy[0]);
}

namespace {

// The unit cube of six tets with a tet of edge 0.1 hanging from its corner (0, 0, 0), baked with
// the filter alone at 0.9 × the cube's own element-bound step: the hanging tet alone is filtered.
stab::Model cube_with_hanging_tet() {
    TetMesh mesh = bake::cube_mesh(1, 1.0);
    std::int32_t pin = -1;
    for (std::size_t i = 0; i < mesh.points.size(); ++i)
        if (mesh.points[i] == Vec3d{0, 0, 0})
            pin = static_cast<std::int32_t>(i);
    const auto first = static_cast<std::int32_t>(mesh.points.size());
    for (const Vec3d p : {Vec3d{-0.1, 0, 0}, Vec3d{0, -0.1, 0}, Vec3d{0, 0, -0.1}})
        mesh.points.push_back(p);
    mesh.tets.push_back({pin, first, first + 2, first + 1});  // positive volume
    bake::Settings s;
    s.material = {1e4, 0.3, 1000};
    s.threads = 1;
    s.dt = 1e-9;
    bake::Summary cube;
    bake::bake(bake::cube_mesh(1, 1.0), s, &cube);
    s.dt = 0.9 * cube.dt_critical_unfiltered;
    s.treatment = Treatment::none;
    return bake::bake(mesh, s);
}

// Positions: the rest positions, with the last three nodes (the hanging tet's free corners)
// turned about the origin by `angle` about (1, 2, 3)/√14 and then scaled about it by `scale`.
std::vector<double> turned_tip(const stab::Model& model, double angle, double scale) {
    const double n[3] = {1 / std::sqrt(14.0), 2 / std::sqrt(14.0), 3 / std::sqrt(14.0)};
    const double c = std::cos(angle), s = std::sin(angle);
    std::vector<double> x = model.rest_positions;
    for (std::size_t i = x.size() / 3 - 3; i < x.size() / 3; ++i) {
        const double* p = &model.rest_positions[3 * i];
        const double d = n[0] * p[0] + n[1] * p[1] + n[2] * p[2];
        const double k[3] = {n[1] * p[2] - n[2] * p[1], n[2] * p[0] - n[0] * p[2], n[0] * p[1] - n[1] * p[0]};
        for (int a = 0; a < 3; ++a)  // Rodrigues
            x[3 * i + static_cast<std::size_t>(a)] = scale * (c * p[a] + s * k[a] + (1 - c) * d * n[a]);
    }
    return x;
}

}  // namespace

// A tet that shares only a node with the rest of the mesh turns about it freely: its patch stops
// at that node (docs/stability.md, "Tets that hang by a node"), so a finite rigid turn of it costs
// no energy and makes no force, as in the element's own frame. With a patch through the node, the
// cube's frame, the same turn reads as strain.
TEST(PatchRotation, ATetHangingByANodeTurnsAboutItFreely) {
    const stab::Model model = cube_with_hanging_tet();
    ASSERT_EQ(model.filtered.size(), 1u);
    Simulation sim = patch_simulation(model);
    std::vector<double> f(model.rest_positions.size());
    auto state = [&](const std::vector<double>& x, double& force) {
        EXPECT_TRUE(sim.set_positions(x));
        EXPECT_TRUE(sim.internal_forces(f));
        force = 0;
        for (double v : f)
            force = std::max(force, std::abs(v));
        return sim.energy().elastic;
    };
    double stretch_force = 0, turn_force = 0;
    const double stretched = state(turned_tip(model, 0.0, 1.01), stretch_force);  // a 1 % strain
    ASSERT_GT(stretched, 0);
    const double turned = state(turned_tip(model, 0.8, 1.0), turn_force);
    EXPECT_LE(turned, 1e-12 * stretched);
    EXPECT_LE(turn_force, 1e-10 * stretch_force);
}

// The filtered forces take each element's corner positions relative to its first corner, which
// the subtraction gives exactly, so they do not depend on where the body is: the same deformed,
// turned state 1024 m from the origin (an exact shift of the same doubles) gives the same forces
// to the rounding of the element's size. With Rᵀx − X from the absolute coordinates a 10⁻⁸
// deformation's forces erred there by 1.8·10⁻³ (filter alone) and 7.6·10⁻⁵ (implicit) of the
// largest force.
TEST(PatchRotation, FilteredForcesDoNotDependOnWhereTheBodyIs) {
    stab::Model near = filtered_wedges();
    const double shift = 1024;
    for (double& v : near.rest_positions)
        v = (v + shift) - shift;  // on the grid that the shift keeps exact
    stab::Model far = near;
    for (double& v : far.rest_positions)
        v += shift;
    std::mt19937 rng(3);
    std::vector<double> x = deformed(near, rng, 1e-8);
    for (double& v : x)
        v = (v + shift) - shift;
    std::vector<double> x_far = x;
    for (double& v : x_far)
        v += shift;
    for (const auto treatment :
         {runtime::FilteredTreatmentKind::none, runtime::FilteredTreatmentKind::implicit}) {
        Simulation a = patch_simulation(near, treatment), b = patch_simulation(far, treatment);
        std::vector<double> fa(x.size()), fb(x.size());
        ASSERT_TRUE(a.set_positions(x));
        ASSERT_TRUE(b.set_positions(x_far));
        ASSERT_TRUE(a.internal_forces(fa));
        ASSERT_TRUE(b.internal_forces(fb));
        const Difference d = max_difference(fa, fb);
        ASSERT_GT(d.norm, 0);
        EXPECT_LE(d.diff, 1e-6 * d.norm) << "treatment " << static_cast<int>(treatment);
    }
}
