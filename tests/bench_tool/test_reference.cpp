// SPDX-License-Identifier: MIT
// The reference converges: halving Δt_ref changes the wedge stack's trajectory by far less than 1 %.
#include <gtest/gtest.h>

#include <cmath>

#include "bench_core.hpp"
#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/runtime/simulation.hpp"

namespace {

stab::bench::Trajectory run(const stab::Model& model, double dt, double duration, int samples) {
    stab::runtime::Scene scene;
    scene.dt = dt;
    scene.force_dt = true;
    scene.gravity = {0, 0, -9.81};
    scene.initial_velocity = {0.2, -0.1, 1.0};
    stab::runtime::FixedSet outer;
    outer.selection = stab::runtime::Selection::nodes;
    for (int i = 10; i < 22; ++i)
        outer.nodes.push_back(i);
    scene.fixed.push_back(outer);
    auto sim = stab::runtime::Simulation::create(model, scene);
    EXPECT_TRUE(sim.ok());
    stab::bench::Trajectory t;
    t.push(0, sim.value().positions());
    long long done = 0;
    for (int k = 1; k <= samples; ++k) {
        const double tk = duration * k / samples;
        const auto target = static_cast<long long>(std::llround(tk / dt));  // dt divides the sample spacing
        EXPECT_FALSE(stab::runtime::is_failure(sim.value().advance(target - done)));
        done = target;
        t.push(tk, sim.value().positions());
    }
    return t;
}

TEST(BenchReference, HalvingTheReferenceStepChangesTheWedgeStackByFarLessThanOnePercent) {
    stab::bake::Settings s;
    s.material = {1e4, 0.3, 0.05};
    s.dt = 1e-6;
    s.threads = 1;
    auto mesh = stab::bake::wedge_stack(19.0, 1.0);
    mesh.fixed.assign(mesh.points.size(), 0);
    for (int i = 10; i < 22; ++i)
        mesh.fixed[static_cast<std::size_t>(i)] = 1;
    const auto model = stab::bake::bake(mesh, s);
    const double lambda = stab::bench::global_lambda_max(model, model.fixed).lambda_max;
    const double critical = 2.0 / std::sqrt(lambda);
    // Δt_ref ≈ 0.25 × critical, rounded down so that a whole number of steps fits each sample.
    const double duration = 0.2, spacing = duration / 20;
    const double dt_ref = spacing / std::ceil(spacing / (0.25 * critical));
    const auto coarse = run(model, dt_ref, duration, 20);
    const auto fine = run(model, 0.5 * dt_ref, duration, 20);
    const double diff = stab::bench::trajectory_error(fine, coarse, model.rest_positions, model.node_mass);
    EXPECT_LT(diff, 2.5e-3) << "dt_ref = " << dt_ref << " s";  // measured 1.2e-3
    EXPECT_GT(diff, 0.0);
}

}  // namespace
