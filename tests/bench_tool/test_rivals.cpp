// SPDX-License-Identifier: MIT
// stab-bench's rivals against independent truths: mass scaling's two load conventions (statics
// exact with physical loads, free fall exact with weighted ones), selective mass scaling's added
// mass and certificate, and the front of error against run time.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "bench_core.hpp"
#include "report.hpp"
#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/bake/spectrum.hpp"
#include "stab/runtime/simulation.hpp"

namespace {

using namespace stab;

const Material material{1e5, 0.3, 1000};

/// The unfiltered model of a 3×3×3 Kuhn cube, its bottom face (z = 0) fixed when `clamped`. Its
/// tets are congruent, so a limit below max ω²e scales every one of them.
stab::Model cube(bool clamped) {
    TetMesh mesh = bake::cube_mesh(3, 1.0);
    if (clamped) {
        mesh.fixed.assign(mesh.points.size(), 0);
        for (std::size_t i = 0; i < mesh.points.size(); ++i)
            mesh.fixed[i] = mesh.points[i][2] < 1e-9 ? 1 : 0;
    }
    bake::Settings s;
    s.material = material;
    s.dt = 1e-6;
    s.threads = 1;
    s.treatment = Treatment::none;
    stab::Model m = bake::bake(mesh, s);
    EXPECT_TRUE(m.filtered.empty());
    return m;
}

double max_omega2(const stab::Model& m) { return *std::max_element(m.omega2.begin(), m.omega2.end()); }

runtime::Simulation make(stab::Model model, const runtime::Scene& scene) {
    auto r = runtime::Simulation::create(std::move(model), scene);
    if (!r.ok())
        throw std::runtime_error("create failed: " + r.error().message);
    return std::move(r).value();
}

/// The static displacement of the unscaled, linear model under gravity: K u = M g on the free DOFs.
std::vector<double> static_displacement(const stab::Model& m, const runtime::Vec3d& g) {
    const std::vector<double> ones(m.node_count(), 1.0);
    const bake::ScaledStiffness k(m.tets, ones, m.fixed, [&](std::size_t e) {
        element::Corners c;
        for (int j = 0; j < 4; ++j) {
            const auto i = static_cast<std::size_t>(m.tets[4 * e + static_cast<std::size_t>(j)]);
            c.col(j) = element::Vec3(m.rest_positions[3 * i], m.rest_positions[3 * i + 1],
                                     m.rest_positions[3 * i + 2]);
        }
        return element::stiffness(c, m.info.material);
    });
    const Eigen::MatrixXd kd = k.dense();
    Eigen::VectorXd f(kd.rows());
    std::size_t d = 0;
    for (std::size_t i = 0; i < m.node_count(); ++i)
        if (!m.fixed[i])
            for (int a = 0; a < 3; ++a)
                f(static_cast<Eigen::Index>(d++)) = m.node_mass[i] * g[static_cast<std::size_t>(a)];
    const Eigen::VectorXd uf = kd.ldlt().solve(f);
    std::vector<double> u(3 * m.node_count(), 0.0);
    d = 0;
    for (std::size_t i = 0; i < m.node_count(); ++i)
        if (!m.fixed[i])
            for (int a = 0; a < 3; ++a)
                u[3 * i + static_cast<std::size_t>(a)] = uf(static_cast<Eigen::Index>(d++));
    return u;
}

/// Largest change of position over `steps` steps of `model` started at rest at rest + u.
double drift_from(stab::Model model, runtime::Scene scene, const std::vector<double>& u, int steps) {
    runtime::Simulation sim = make(std::move(model), scene);
    std::vector<double> x(sim.positions().begin(), sim.positions().end());
    for (std::size_t j = 0; j < x.size(); ++j)
        x[j] += u[j];
    EXPECT_TRUE(sim.set_positions(x));
    EXPECT_EQ(sim.advance(steps), runtime::StepStatus::ok);
    double worst = 0;
    for (std::size_t j = 0; j < x.size(); ++j)
        worst = std::max(worst, std::abs(sim.positions()[j] - x[j]));
    return worst;
}

TEST(MassScalingPhysicalLoads, HangsAtTheUnscaledStaticDeflection) {
    const stab::Model m = cube(true);
    const runtime::Vec3d g{0, 0, -9.81};
    const std::vector<double> u = static_displacement(m, g);
    double umax = 0;
    for (double v : u)
        umax = std::max(umax, std::abs(v));
    ASSERT_GT(umax, 0);

    stab::Model scaled = m;
    const auto ms = bench::scale_mass(scaled, 0.3 * max_omega2(m));
    ASSERT_GT(ms.added_mass_percent, 1.0);
    runtime::Scene scene;
    scene.corotational = false;
    scene.dt = 2 / std::sqrt(0.3 * max_omega2(m)) * 0.9;
    scene.gravity = g;
    runtime::FixedSet mask;
    mask.selection = runtime::Selection::model_mask;
    scene.fixed = {mask};
    runtime::Scene physical = scene;
    bench::gravity_on_physical_mass(physical, m.node_mass, m.fixed);
    EXPECT_EQ(physical.gravity, (runtime::Vec3d{0, 0, 0}));
    // The unscaled static state is the scaled model's too: it does not move (to 1e-9 of the sag).
    EXPECT_LT(drift_from(scaled, physical, u, 200), 1e-9 * umax);
    // With the loads on the scaled mass it is not: the sag grows with the added mass.
    EXPECT_GT(drift_from(scaled, scene, u, 200), 1e-4 * umax);
}

TEST(MassScalingWeightedLoads, FallsAtExactlyG) {
    stab::Model m = cube(false);
    const double limit = 0.3 * max_omega2(m);
    ASSERT_GT(bench::scale_mass(m, limit).added_mass_percent, 1.0);
    runtime::Scene scene;
    scene.dt = 0.9 * 2 / std::sqrt(limit);  // certified by the scaled bounds
    scene.gravity = {0, -9.81, 0};
    runtime::Simulation sim = make(m, scene);
    ASSERT_EQ(sim.advance(100), runtime::StepStatus::ok);
    for (std::size_t i = 0; i < sim.node_count(); ++i)
        EXPECT_NEAR(sim.velocities()[3 * i + 1], -9.81 * sim.time(), 1e-12 * 9.81 * sim.time())
            << "node " << i;
}

TEST(SelectiveMassScaling, AddedMassIsPsdWithTranslationsInItsNullSpaceAndKeepsTheTotal) {
    stab::Model m = cube(false);
    const double limit = 0.3 * max_omega2(m);
    const stab::Model original = m;
    const bench::SelectiveScaling sms = bench::selective_mass(m, limit);
    ASSERT_FALSE(sms.elements.empty());
    EXPECT_EQ(m.node_mass, original.node_mass);  // no node gains mass
    for (std::size_t k = 0; k < sms.elements.size(); ++k) {
        const auto e = static_cast<std::size_t>(sms.elements[k]);
        EXPECT_NEAR(sms.beta[k], original.omega2[e] / limit - 1, 1e-12 * sms.beta[k]);
        EXPECT_EQ(m.omega2[e], limit);
    }
    const Eigen::MatrixXd b = Eigen::MatrixXd(bench::selective_mass_matrix(m, {}, sms));
    Eigen::MatrixXd lambda = b;
    for (std::size_t i = 0; i < m.node_count(); ++i)
        for (int a = 0; a < 3; ++a)
            lambda(static_cast<Eigen::Index>(3 * i + a), static_cast<Eigen::Index>(3 * i + a)) -=
                m.node_mass[i];
    const double scale = lambda.cwiseAbs().maxCoeff();
    ASSERT_GT(scale, 0);
    EXPECT_LT((lambda - lambda.transpose()).cwiseAbs().maxCoeff(), 1e-14 * scale);
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(lambda);
    EXPECT_GT(es.eigenvalues().minCoeff(), -1e-12 * scale);
    double total = 0;
    for (double v : m.node_mass)
        total += v;
    for (int a = 0; a < 3; ++a) {
        Eigen::VectorXd t = Eigen::VectorXd::Zero(b.rows());
        for (Eigen::Index i = a; i < t.size(); i += 3)
            t(i) = 1;
        EXPECT_LT((lambda * t).cwiseAbs().maxCoeff(), 1e-12 * scale);  // a translation carries no added mass
        EXPECT_NEAR(t.dot(b * t), total, 1e-12 * total);               // the total mass is kept
    }
}

TEST(SelectiveMassScaling, LanczosCertificateMatchesDenseAndTheElementBound) {
    stab::Model m = cube(true);
    const double limit = 0.2 * max_omega2(m);
    const bench::SelectiveScaling sms = bench::selective_mass(m, limit);
    const auto lz = bench::selective_lambda_max(m, m.fixed, sms);
    const double dense = bench::selective_lambda_max_dense(m, m.fixed, sms);
    EXPECT_TRUE(lz.converged);
    EXPECT_NEAR(lz.lambda_max, dense, 1e-7 * dense);
    // Every element's own bound with M + Λ is at most the limit, so the global value is too.
    EXPECT_LE(dense, limit * (1 + 1e-9));
    // And the scaling did lower it: the unscaled model is above the limit.
    EXPECT_GT(bench::global_lambda_max_dense(cube(true), m.fixed), limit);
}

bench::Row row(const std::string& variant, const std::string& kind, double t_second, double error,
               const std::string& status = "ok") {
    bench::Row r;
    r.variant = variant;
    r.kind = kind;
    r.status = status;
    r.dt = 1e-3;
    r.seconds_per_step = t_second * r.dt;
    r.seconds_per_simulated_second = t_second;
    r.trajectory_error = error;
    return r;
}

TEST(BenchFront, MarksTheParetoOptimalFinishedRuns) {
    std::vector<bench::Row> rows = {
        row("reference", "reference", 100, 0),                    // the truth: never on the front
        row("unfiltered_global", "unfiltered_global", 10, 1e-4),  // on: the most accurate run
        row("implicit", "implicit", 2, 1e-3),                     // on
        row("implicit_x2", "implicit", 3, 2e-3),                  // off: implicit is faster and better
        row("mass_scaling", "mass_scaling", 1, 5e-3),             // on: the fastest
        row("selective_mass_scaling", "selective_mass_scaling", 1, 5e-3),  // on: ties do not dominate
        row("backward_euler", "backward_euler", 0.5, 0.2, "capped"),       // off: capped
        row("method", "method", 0.1, 1e-6, "diverged"),                    // off: did not finish
        row("no_projection", "no_projection", 2, 1e-3),                    // on: equal to implicit
    };
    bench::mark_front(rows);
    const std::vector<bool> expected = {false, true, true, false, true, true, false, false, true};
    for (std::size_t i = 0; i < rows.size(); ++i)
        EXPECT_EQ(rows[i].on_front, expected[i]) << rows[i].variant;

    // The CSV carries the marks in its on_front column.
    const auto file = std::filesystem::temp_directory_path() / "stab_test_front.csv";
    bench::write_csv(file, rows);
    std::ifstream in(file);
    std::string line;
    std::getline(in, line);
    std::vector<std::string> header;
    std::stringstream hs(line);
    for (std::string c; std::getline(hs, c, ',');)
        header.push_back(c);
    const auto col =
        static_cast<std::size_t>(std::find(header.begin(), header.end(), "on_front") - header.begin());
    ASSERT_LT(col, header.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
        ASSERT_TRUE(std::getline(in, line));
        std::vector<std::string> f;
        std::stringstream ls(line);
        for (std::string c; std::getline(ls, c, ',');)
            f.push_back(c);
        ASSERT_GT(f.size(), col);
        EXPECT_EQ(f[col], expected[i] ? "1" : "0") << rows[i].variant;
    }
    std::filesystem::remove(file);
}

TEST(BenchFront, SummaryNamesTheFastestRunAndTheFastestRivalAtEachError) {
    std::vector<bench::Row> rows = {
        row("unfiltered_global", "unfiltered_global", 10, 1e-4),
        row("implicit", "implicit", 2, 5e-4),
        row("mass_scaling", "mass_scaling", 1, 5e-3),
        row("backward_euler_x2", "backward_euler", 4, 8e-4),
    };
    bench::add_speedups(rows);
    const std::string s = bench::front_summary(rows);
    // ≤ 1 %: mass scaling is fastest and is itself the fastest rival; ≤ 0.1 %: implicit, then
    // backward Euler (4 s: 2.5 × over the 10 s of unfiltered_global).
    EXPECT_NE(s.find("| ≤ 1 % | `mass_scaling` | 0.5 % | 10 × | `mass_scaling` | 0.5 % | 10 × |"),
              std::string::npos)
        << s;
    EXPECT_NE(s.find("| ≤ 0.1 % | `implicit` | 0.05 % | 5 × | `backward_euler_x2` | 0.08 % | 2.5 × |"),
              std::string::npos)
        << s;
}

}  // namespace
