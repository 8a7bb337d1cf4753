// SPDX-License-Identifier: MIT
// The global Lanczos estimate against a dense eigensolver, and mass scaling's certificate.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "bench_core.hpp"
#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/core/error.hpp"

namespace {

stab::Model bake_at(stab::TetMesh mesh, double dt, const stab::Material& mat) {
    stab::bake::Settings s;
    s.material = mat;
    s.dt = dt;
    s.threads = 1;
    return stab::bake::bake(mesh, s);
}

double max_omega2(const stab::Model& m) { return *std::max_element(m.omega2.begin(), m.omega2.end()); }

TEST(BenchLanczos, MatchesDenseOnAClampedCube) {
    auto mesh = stab::bake::cube_mesh(3, 1.0);
    mesh.fixed.assign(mesh.points.size(), 0);
    for (std::size_t i = 0; i < mesh.points.size(); ++i)
        mesh.fixed[i] = mesh.points[i][2] > 0.999 ? 1 : 0;
    const stab::Material mat{1e5, 0.3, 1000};
    const auto model = bake_at(mesh, 1e-6, mat);
    ASSERT_TRUE(model.filtered.empty());
    const auto lz = stab::bench::global_lambda_max(model, model.fixed);
    const double dense = stab::bench::global_lambda_max_dense(model, model.fixed);
    EXPECT_TRUE(lz.converged);
    EXPECT_EQ(lz.free_dofs, 3u * (64u - 16u));
    EXPECT_NEAR(lz.lambda_max, dense, 1e-6 * dense);
    // The element bound is an upper bound of the true value.
    EXPECT_LE(dense, max_omega2(model) * (1 + 1e-12));
}

TEST(BenchLanczos, MatchesDenseOnTheFreeWedgeStackAndItsFilteredModel) {
    const stab::Material mat{1e4, 0.3, 0.05};
    const auto mesh = stab::bake::wedge_stack(19.0, 1.0);
    const auto plain = bake_at(mesh, 1e-6, mat);
    const auto lz = stab::bench::global_lambda_max(plain, {});
    const double dense = stab::bench::global_lambda_max_dense(plain, {});
    EXPECT_NEAR(lz.lambda_max, dense, 1e-6 * dense);
    // The element bound is pessimistic here: the wedges' nodes carry their neighbours' mass.
    EXPECT_LT(dense, max_omega2(plain));

    const auto filtered = bake_at(mesh, 7e-4, mat);
    ASSERT_FALSE(filtered.filtered.empty());
    const double dense_f = stab::bench::global_lambda_max_dense(filtered, {});
    EXPECT_NEAR(stab::bench::global_lambda_max(filtered, {}).lambda_max, dense_f, 1e-6 * dense_f);
    EXPECT_LT(dense_f, dense);
}

TEST(BenchLanczos, StableStepUndampedIsSafetyTimesTwoOverOmega) {
    EXPECT_NEAR(stab::bench::stable_step(400.0, stab::Integrator::symplectic_euler, 0.0, 0.9), 0.9 * 2 / 20.0,
                1e-13);
    // Damping lowers the stable step.
    EXPECT_LT(stab::bench::stable_step(400.0, stab::Integrator::symplectic_euler, 5.0, 1.0), 0.1);
}

TEST(BenchMassScaling, ScaledModelIsCertifiedAndTheAddedMassIsCounted) {
    const stab::Material mat{1e4, 0.3, 0.05};
    const auto mesh = stab::bake::wedge_stack(19.0, 1.0);
    auto model = bake_at(mesh, 1e-6, mat);
    double before = 0;
    for (double m : model.node_mass)
        before += m;
    const double limit = max_omega2(model) / 50;
    const auto r = stab::bench::scale_mass(model, limit);
    EXPECT_GE(r.scaled_elements, 6u);
    double after = 0;
    for (double m : model.node_mass)
        after += m;
    EXPECT_NEAR(after - before, r.added_mass, 1e-12 * after);
    EXPECT_NEAR(r.added_mass_percent, 100 * (after - before) / before, 1e-9);
    EXPECT_LE(max_omega2(model), limit * (1 + 1e-12));
    // The scaled bound is rigorous: the true λmax with the scaled masses is below it.
    EXPECT_LE(stab::bench::global_lambda_max_dense(model, {}), limit * (1 + 1e-9));
    // A filtered model is refused.
    auto filtered = bake_at(mesh, 7e-4, mat);
    EXPECT_THROW(stab::bench::scale_mass(filtered, limit), stab::Exception);
}

}  // namespace
