// SPDX-License-Identifier: MIT
// The filtered elements' rotations taken from their patch (FilteredRotation::patch): the forces
// are the gradient of the energy the runtime reports, rotation's derivative included, so they
// conserve linear and angular momentum (docs/stability.md, "Rotations from the patch").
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

// The wedge stack baked with the filter at 10 × its element-bound step: every wedge filtered.
stab::Model filtered_wedges() {
    const TetMesh mesh = bake::wedge_stack();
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

Simulation patch_simulation(const stab::Model& model) {
    Scene scene;
    scene.dt = model.info.dt;
    scene.filtered_treatment = runtime::FilteredTreatmentKind::none;
    scene.filtered_rotation = runtime::FilteredRotation::patch;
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
Deformed deformed_state(const stab::Model& model, unsigned seed, double amplitude, std::mt19937& rng) {
    rng.seed(seed);
    Deformed d{patch_simulation(model), deformed(model, rng, amplitude), {}};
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

TEST(PatchRotation, FilteredForcesAreTheGradientOfTheEnergy) {
    const stab::Model model = filtered_wedges();
    ASSERT_GT(model.filtered.size(), 0u);
    std::mt19937 rng;
    auto [sim, x, f] = deformed_state(model, 7, 0.05, rng);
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

TEST(PatchRotation, FilteredForcesHaveNoNetForceOrTorque) {
    const stab::Model model = filtered_wedges();
    std::mt19937 rng;
    const auto [sim, x, f] = deformed_state(model, 11, 0.1, rng);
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
