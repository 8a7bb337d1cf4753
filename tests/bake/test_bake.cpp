// SPDX-License-Identifier: MIT
// The bake: the element bound is a rigorous bound of the global spectrum (docs/shape-classes.md),
// filtering brings the global spectrum under (c/Δt)², the constraint set follows the class
// rules with shared edges stored once, and the result does not depend on the thread count.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <random>

#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/bake/validate.hpp"
#include "stab/cache/cache.hpp"
#include "stab/core/error.hpp"

using namespace stab;

namespace {

/// Dense global stiffness from per-element 12×12 matrices (stored K'e for filtered elements).
Eigen::MatrixXd assemble(const stab::Model& m, bool filtered) {
    const auto n = static_cast<Eigen::Index>(m.node_count());
    Eigen::MatrixXd k = Eigen::MatrixXd::Zero(3 * n, 3 * n);
    std::vector<std::int32_t> slot(m.tet_count(), -1);
    for (std::size_t f = 0; f < m.filtered.size(); ++f)
        slot[static_cast<std::size_t>(m.filtered[f])] = static_cast<std::int32_t>(f);
    for (std::size_t t = 0; t < m.tet_count(); ++t) {
        element::Mat12 ke;
        if (filtered && slot[t] >= 0) {
            ke = Eigen::Map<const Eigen::Matrix<double, 12, 12, Eigen::RowMajor>>(
                &m.filtered_stiffness[144 * static_cast<std::size_t>(slot[t])]);
        } else {
            element::Corners x;
            for (int i = 0; i < 4; ++i)
                for (int d = 0; d < 3; ++d)
                    x(d, i) = m.rest_positions[3 * static_cast<std::size_t>(m.tets[4 * t + i]) + d];
            ke = element::stiffness(x, m.info.material);
        }
        for (int a = 0; a < 4; ++a)
            for (int b = 0; b < 4; ++b)
                k.block<3, 3>(3 * m.tets[4 * t + a], 3 * m.tets[4 * t + b]) += ke.block<3, 3>(3 * a, 3 * b);
    }
    return k;
}

/// λmax(M⁻¹K) through the symmetric M^-1/2 K M^-1/2.
double global_lambda_max(const stab::Model& m, bool filtered) {
    const Eigen::MatrixXd k = assemble(m, filtered);
    Eigen::VectorXd s(k.rows());
    for (Eigen::Index i = 0; i < k.rows(); ++i)
        s[i] = 1.0 / std::sqrt(m.node_mass[static_cast<std::size_t>(i / 3)]);
    const Eigen::MatrixXd a = s.asDiagonal() * k * s.asDiagonal();
    return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(a, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
}

/// A cube mesh with its nodes jittered: a mix of shapes, some bad.
TetMesh jittered_cube(int n, double amount, unsigned seed) {
    auto m = bake::cube_mesh(n);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-amount, amount);
    for (auto& p : m.points)
        for (auto& c : p)
            c += u(rng) / n;
    bake::ValidateOptions o;
    o.reorient = true;
    bake::validate(m, o);
    return m;
}

bake::Settings settings_with(double dt) {
    bake::Settings s;
    s.material = {1e4, 0.3, 1000};
    s.dt = dt;
    s.threads = 1;
    return s;
}

}  // namespace

TEST(Bake, ElementBoundBoundsTheGlobalSpectrum) {
    for (unsigned seed = 1; seed <= 4; ++seed) {
        const auto mesh = jittered_cube(2, 0.3, seed);
        bake::Summary sum;
        const auto m = bake::bake(mesh, settings_with(0), &sum);
        const double bound = *std::max_element(m.omega2.begin(), m.omega2.end());
        const double global = global_lambda_max(m, false);
        EXPECT_LE(global, bound * (1 + 1e-9)) << "seed " << seed;
        EXPECT_GT(global, 0);
    }
    const auto wedges = bake::bake(bake::wedge_stack(), settings_with(0));
    EXPECT_LE(global_lambda_max(wedges, false),
              *std::max_element(wedges.omega2.begin(), wedges.omega2.end()) * (1 + 1e-9));
}

TEST(Bake, FilteringBringsTheGlobalSpectrumUnderTheLimit) {
    for (unsigned seed = 1; seed <= 3; ++seed) {
        const auto mesh = jittered_cube(2, 0.35, seed);
        const auto probe = bake::bake(mesh, settings_with(0));
        const double worst = *std::max_element(probe.omega2.begin(), probe.omega2.end());
        const double dt = 10 * 2 / std::sqrt(worst);  // ten times the unfiltered critical step
        bake::Summary sum;
        const auto m = bake::bake(mesh, settings_with(dt), &sum);
        ASSERT_GT(sum.filtered_elements, 0u);
        const double limit = std::pow(m.info.safety * m.info.stability_radius / dt, 2);
        EXPECT_NEAR(m.info.omega2_limit, limit, 1e-12 * limit);
        EXPECT_GT(global_lambda_max(m, false), limit);
        EXPECT_LE(global_lambda_max(m, true), limit * (1 + 1e-9)) << "seed " << seed;
    }
}

TEST(Bake, AutomaticStepFiltersAtMostTheRequestedFraction) {
    const auto mesh = jittered_cube(4, 0.3, 7);
    for (double fraction : {0.0, 0.01, 0.05, 0.2}) {
        auto s = settings_with(0);
        s.auto_step.filtered_fraction = fraction;
        bake::Summary sum;
        const auto m = bake::bake(mesh, s, &sum);
        EXPECT_TRUE(sum.dt_automatic);
        EXPECT_LE(static_cast<double>(sum.filtered_elements),
                  fraction * static_cast<double>(sum.tets) + 1e-9);
        EXPECT_NEAR(sum.gain, sum.dt / sum.dt_critical_unfiltered, 1e-12);
        if (fraction == 0.0) {
            EXPECT_EQ(sum.filtered_elements, 0u);
            EXPECT_NEAR(sum.gain, m.info.safety, 1e-9);
        }
    }
}

TEST(Bake, WedgeStackFiltersTheSixWedgesWithSharedEdgesStoredOnce) {
    const auto mesh = bake::wedge_stack(19.0);
    const auto probe = bake::bake(mesh, settings_with(0));
    std::vector<double> w = probe.omega2;
    std::sort(w.begin(), w.end(), std::greater<>());
    // The six wedges are the stiffest elements by far.
    ASSERT_GT(w[5], 4 * w[6]);
    std::size_t wedge = 0;
    while (probe.omega2[wedge] < w[5])
        ++wedge;
    // The wedge's two highest modes, from its own eigenproblem.
    element::Corners x;
    for (int i = 0; i < 4; ++i)
        for (int d = 0; d < 3; ++d)
            x(d, i) = mesh.points[static_cast<std::size_t>(mesh.tets[wedge][i])][d];
    const auto ev =
        element::filter_stiffness(element::stiffness(x, settings_with(0).material), 1e300).eigenvalues;
    const double me = element::corner_mass(element::signed_volume(x), 1000);
    ASSERT_GT(ev[11] / me, w[6]);

    // A step between the wedges' first and second mode: one mode each, the class rule applies:
    // wedge -> its shortest edge, shared by all six, stored once.
    const double safety = settings_with(0).safety;
    const double limit_one = std::sqrt(std::max(ev[10] / me, w[6]) * ev[11] / me);
    bake::Summary sum;
    const auto one = bake::bake(mesh, settings_with(safety * 2 / std::sqrt(limit_one)), &sum);
    EXPECT_EQ(sum.filtered_elements, 6u);
    EXPECT_EQ(sum.filtered_modes, 6u);
    for (auto t : one.filtered) {
        EXPECT_EQ(static_cast<ShapeClass>(one.shape_class[static_cast<std::size_t>(t)]), ShapeClass::wedge)
            << t;
        EXPECT_EQ(static_cast<ConstraintKind>(one.constraint_kind[static_cast<std::size_t>(t)]),
                  ConstraintKind::shortest_edge);
    }
    ASSERT_EQ(one.edge_rest.size(), 1u);
    EXPECT_EQ(one.edge_nodes[0], 0);
    EXPECT_EQ(one.edge_nodes[1], 1);
    EXPECT_NEAR(std::sqrt(one.edge_rest[0]), 1.0 / 19.0, 1e-12);
    EXPECT_TRUE(one.height_rest.empty());
    EXPECT_TRUE(one.volume_rest.empty());

    // A step that clamps at least two modes of each wedge and nothing else: the whole element
    // (6 edges). The six wedges have 19 distinct edges: the short one, 12 spokes, 6 ring edges.
    ASSERT_GT(ev[10] / me, w[6]);
    const double limit_many = std::sqrt(w[6] * ev[10] / me);
    const auto many = bake::bake(mesh, settings_with(safety * 2 / std::sqrt(limit_many)), &sum);
    EXPECT_EQ(sum.filtered_elements, 6u);
    for (auto t : many.filtered) {
        EXPECT_GT(many.filtered_modes[static_cast<std::size_t>(t)], 1);
        EXPECT_EQ(static_cast<ConstraintKind>(many.constraint_kind[static_cast<std::size_t>(t)]),
                  ConstraintKind::whole_element);
    }
    EXPECT_EQ(many.edge_rest.size(), 19u);
    for (std::size_t e = 0; e < many.edge_rest.size(); ++e)
        EXPECT_LT(many.edge_nodes[2 * e], many.edge_nodes[2 * e + 1]);
}

TEST(Bake, NoConstraintsWhenSwitchedOff) {
    const auto mesh = jittered_cube(2, 0.35, 3);
    const auto probe = bake::bake(mesh, settings_with(0));
    auto s = settings_with(20 / std::sqrt(*std::max_element(probe.omega2.begin(), probe.omega2.end())));
    s.treatment = Treatment::none;
    bake::Summary sum;
    const auto m = bake::bake(mesh, s, &sum);
    EXPECT_GT(sum.filtered_elements, 0u);
    EXPECT_TRUE(m.edge_rest.empty());
    EXPECT_TRUE(m.height_rest.empty());
    for (auto k : m.constraint_kind)
        EXPECT_EQ(k, 0);
}

TEST(Bake, MassIsLumpedAndConserved) {
    const auto mesh = jittered_cube(3, 0.2, 11);
    auto s = settings_with(0);
    ElementMeasures measures;
    const auto m = bake::bake(mesh, s, nullptr, &measures);
    double total = 0, volume = 0;
    for (double v : m.node_mass)
        total += v;
    for (double v : measures.volume)
        volume += v;
    EXPECT_NEAR(total, s.material.density * volume, 1e-9 * total);
}

TEST(Bake, ByteIdenticalForOneAndTwoThreads) {
    const auto mesh = jittered_cube(12, 0.15, 5);  // > one work chunk of elements (0.3 folds tets: refused)
    auto s = settings_with(0);
    s.auto_step.filtered_fraction = 0.05;
    s.threads = 1;
    const auto one = cache::serialize(bake::bake(mesh, s));
    s.threads = 2;
    const auto two = cache::serialize(bake::bake(mesh, s));
    EXPECT_TRUE(one == two);
}

TEST(Bake, ProgressReachesTheTotal) {
    const auto mesh = bake::cube_mesh(8);
    auto s = settings_with(0);
    std::size_t last_done = 0, last_total = 0;
    s.progress = [&](std::size_t d, std::size_t t) {
        last_done = std::max(last_done, d);
        last_total = t;
    };
    bake::bake(mesh, s);
    EXPECT_GT(last_total, 0u);
    EXPECT_EQ(last_done, last_total);
}

TEST(Bake, BadSettingsAreRefusedWithTheOption) {
    const auto mesh = bake::cube_mesh(1);
    auto expect_refused = [&](bake::Settings s, const std::string& option) {
        try {
            bake::bake(mesh, s);
            ADD_FAILURE() << option << " accepted";
        } catch (const Exception& e) {
            EXPECT_NE(std::string(e.what()).find(option), std::string::npos) << e.what();
        }
    };
    auto s = settings_with(0);
    s.material.young_modulus = -1;
    expect_refused(s, "young-modulus");
    s = settings_with(0);
    s.material.poisson_ratio = 0.5;
    expect_refused(s, "poisson-ratio");
    s = settings_with(0);
    s.material.density = 0;
    expect_refused(s, "density");
    s = settings_with(-1e-3);
    expect_refused(s, "dt");
    s = settings_with(0);
    s.safety = 1.5;
    expect_refused(s, "safety");
    s = settings_with(1.0);
    s.damping = 5;  // α Δt ≥ 2: nothing is stable
    expect_refused(s, "damping");
}

TEST(Bake, DampingLowersTheStabilityRadius) {
    const auto mesh = bake::cube_mesh(2);
    auto s = settings_with(1e-3);
    s.damping = 100;
    const auto m = bake::bake(mesh, s);
    EXPECT_NEAR(m.info.stability_radius, std::sqrt(4 - 2 * 100 * 1e-3), 1e-9);
    // Störmer-Verlet is more lenient with the same damping; the bake uses the scheme's own c.
    s.integrator = Integrator::stormer_verlet;
    const auto v = bake::bake(mesh, s);
    EXPECT_GT(v.info.stability_radius, m.info.stability_radius);
    EXPECT_NE(v.info.settings_hash, m.info.settings_hash);
}
