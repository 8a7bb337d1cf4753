// SPDX-License-Identifier: MIT
// The error metrics of stab-bench on perturbations whose error is known in closed form.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "bench_core.hpp"
#include "stab/core/error.hpp"

namespace {

using stab::bench::Trajectory;

/// Four nodes with unequal masses; the reference moves node i by (k·0.01·(i+1), 0, 0) at sample k.
struct Motion {
    std::vector<double> rest = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
    std::vector<double> mass = {1.0, 2.0, 3.0, 4.0};
    Trajectory ref;
    Motion() {
        for (int k = 0; k <= 5; ++k) {
            std::vector<double> x = rest;
            for (int i = 0; i < 4; ++i)
                x[3 * i] += 0.01 * k * (i + 1);
            ref.push(0.1 * k, x);
        }
    }
    Trajectory perturbed(const std::vector<double>& offset_per_node_x, bool every_sample = true) const {
        Trajectory t;
        for (std::size_t k = 0; k < ref.size(); ++k) {
            std::vector<double> x(ref.at(k).begin(), ref.at(k).end());
            if (every_sample || k + 1 == ref.size())
                for (int i = 0; i < 4; ++i)
                    x[3 * i] += offset_per_node_x[static_cast<std::size_t>(i)];
            t.push(ref.times[k], x);
        }
        return t;
    }
};

TEST(BenchMetrics, IdenticalRunHasZeroError) {
    Motion s;
    EXPECT_EQ(stab::bench::trajectory_error(s.ref, s.ref, s.rest, s.mass), 0.0);
    EXPECT_EQ(stab::bench::final_error(s.ref, s.ref, s.rest, s.mass), 0.0);
}

TEST(BenchMetrics, UniformOffsetGivesEpsilonOverRmsDisplacement) {
    Motion s;
    const double eps = 1e-3;
    const auto run = s.perturbed({eps, eps, eps, eps});
    const double rms = stab::bench::rms_displacement(s.ref, s.rest, s.mass);
    EXPECT_NEAR(stab::bench::trajectory_error(run, s.ref, s.rest, s.mass), eps / rms, 1e-12 * eps / rms);
    // RMS displacement by hand: Σk Σi mi (0.01 k (i+1))² / (6 · 10).
    double num = 0;
    for (int k = 0; k <= 5; ++k)
        for (int i = 0; i < 4; ++i)
            num += s.mass[static_cast<std::size_t>(i)] * std::pow(0.01 * k * (i + 1), 2);
    EXPECT_NEAR(rms, std::sqrt(num / 60.0), 1e-15);
}

TEST(BenchMetrics, OneNodeOffsetIsWeightedBySqrtOfItsMassShare) {
    Motion s;
    const double d = 2e-3;
    const auto run = s.perturbed({0, 0, d, 0});  // node 2, m = 3 of M = 10
    const double rms = stab::bench::rms_displacement(s.ref, s.rest, s.mass);
    EXPECT_NEAR(stab::bench::trajectory_error(run, s.ref, s.rest, s.mass), std::sqrt(3.0 / 10.0) * d / rms,
                1e-12);
}

TEST(BenchMetrics, FinalErrorUsesTheLastSampleOnly) {
    Motion s;
    const double eps = 1e-3;
    const auto run = s.perturbed({eps, eps, eps, eps}, false);
    // Last sample: reference displacement of node i is 0.05 (i+1).
    double den = 0;
    for (int i = 0; i < 4; ++i)
        den += s.mass[static_cast<std::size_t>(i)] * std::pow(0.05 * (i + 1), 2);
    EXPECT_NEAR(stab::bench::final_error(run, s.ref, s.rest, s.mass), std::sqrt(10.0 * eps * eps / den),
                1e-12);
    // The trajectory error sees one perturbed sample of six.
    const double rms = stab::bench::rms_displacement(s.ref, s.rest, s.mass);
    EXPECT_NEAR(stab::bench::trajectory_error(run, s.ref, s.rest, s.mass), std::sqrt(1.0 / 6.0) * eps / rms,
                1e-12);
}

TEST(BenchMetrics, MismatchedTrajectoriesAndStillReferenceAreRefused) {
    Motion s;
    Trajectory short_run;
    short_run.push(0, s.rest);
    EXPECT_THROW((void)stab::bench::trajectory_error(short_run, s.ref, s.rest, s.mass), stab::Exception);
    Trajectory still;
    still.push(0, s.rest);
    still.push(1, s.rest);
    EXPECT_THROW((void)stab::bench::trajectory_error(still, still, s.rest, s.mass), stab::Exception);
}

TEST(BenchMetrics, EnergyDriftIsRelativeToTheMovingEnergyAndOriginFree) {
    // E = K + U + P; P shifted by a constant (another origin) changes nothing.
    const std::vector<double> kin = {1.0, 0.5, 0.0}, ela = {0.0, 0.5, 1.2};
    const std::vector<double> pot = {3.0, 3.0, 3.0};
    EXPECT_NEAR(stab::bench::energy_drift(kin, ela, pot), 0.2 / 1.2, 1e-15);
    const std::vector<double> pot2 = {-100.0, -100.0, -100.0};
    EXPECT_NEAR(stab::bench::energy_drift(kin, ela, pot2), 0.2 / 1.2, 1e-13);
    const std::vector<double> zero = {0.0, 0.0};
    EXPECT_EQ(stab::bench::energy_drift(zero, zero, zero), 0.0);
}

TEST(BenchMetrics, InvertedElementsCountedOnceOverSamples) {
    const std::vector<std::int32_t> tets = {0, 1, 2, 3, 1, 0, 2, 3};  // the second is inverted at rest
    Motion s;
    Trajectory t;
    t.push(0, s.rest);
    std::vector<double> flat = s.rest;
    flat[11] = 0;  // node 3 into the plane z = 0: both degenerate
    t.push(1, flat);
    t.push(2, s.rest);
    EXPECT_EQ(stab::bench::inverted_count(t, tets), 2u);
    Trajectory fine;
    fine.push(0, s.rest);
    EXPECT_EQ(stab::bench::inverted_count(fine, tets), 1u);
}

}  // namespace

namespace {

TEST(BenchMetrics, EnergyDriftAgainstAGivenScale) {
    // A run that freezes keeps almost no moving energy: measured against the reference's scale.
    const std::vector<double> kin = {1e-12, 0.0}, ela = {0.0, 0.0}, pot = {0.0, -0.5};
    EXPECT_NEAR(stab::bench::energy_drift(kin, ela, pot, 2.0), 0.25, 1e-12);
    EXPECT_NEAR(stab::bench::moving_energy(std::vector<double>{1.0, 0.5}, std::vector<double>{0.0, 0.7}), 1.2,
                1e-15);
}

}  // namespace
