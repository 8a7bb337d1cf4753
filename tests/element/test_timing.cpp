// SPDX-License-Identifier: MIT
// Per-element cost of the kernels. Disabled by default (timings are not assertions); run with
//   test_element --gtest_also_run_disabled_tests --gtest_filter='*Timing*'
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "tet_shapes.hpp"

using namespace stab::element;
using namespace stab::element::testing;

namespace {

template <class F>
double best_ns(std::size_t n, F f) {
    double best = 1e300, sink = 0;
    for (int rep = 0; rep < 7; ++rep) {
        const auto t0 = std::chrono::steady_clock::now();
        for (std::size_t i = 0; i < n; ++i)
            sink += f(i);
        const auto t1 = std::chrono::steady_clock::now();
        best = std::min(best, std::chrono::duration<double, std::nano>(t1 - t0).count() / n);
    }
    EXPECT_TRUE(std::isfinite(sink));
    return best;
}

}  // namespace

TEST(DISABLED_Timing, PerElement) {
    std::mt19937 rng(1);
    const std::size_t n = 10000;
    std::vector<Corners> xs;
    for (std::size_t i = 0; i < n; ++i)
        xs.push_back(random_similarity(jittered_regular(rng, 0.3), rng));
    const stab::Material m{1e5, 0.3, 1000};
    std::vector<Mat12> ks;
    std::vector<Geometry> gs;
    for (const auto& x : xs) {
        ks.push_back(stiffness(x, m));
        gs.push_back(measure(x));
    }
    const auto report = [](const char* what, double ns) { std::printf("  %-44s %9.1f ns\n", what, ns); };
    std::printf("per element, min of 7 passes over %zu random well-shaped tets:\n", n);
    report("measure", best_ns(n, [&](std::size_t i) { return measure(xs[i]).min_dihedral; }));
    report("classify (Geometry given)",
           best_ns(n, [&](std::size_t i) { return double(classify(gs[i], 1.0)); }));
    report("stiffness", best_ns(n, [&](std::size_t i) { return stiffness(xs[i], m)(0, 0); }));
    report("lambda_max(Ke): dense 12x12, eigenvalues only",
           best_ns(n, [&](std::size_t i) { return lambda_max(ks[i]); }));
    report("stiffness_lambda_max(x): S eigenbasis",
           best_ns(n, [&](std::size_t i) { return stiffness_lambda_max(xs[i], m); }));
    report("omega2_bound(stiffness(x), me): dense route", best_ns(n, [&](std::size_t i) {
               return omega2_bound(stiffness(xs[i], m), corner_mass(gs[i].volume, m.density));
           }));
    report("bake path: measure + omega2_bound(x) + classify", best_ns(n, [&](std::size_t i) {
               const Geometry g = measure(xs[i]);
               return omega2_bound(xs[i], m) + double(classify(g, 1.0));
           }));
    report("filter_stiffness (clamped at lambda_max / 2)", best_ns(n, [&](std::size_t i) {
               return filter_stiffness(ks[i], 0.5 * stiffness_lambda_max(xs[i], m)).stiffness(0, 0);
           }));
    Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
    const Mat3 s = Vec3(1.2, 1.0, 0.85).asDiagonal();
    report("extract_rotation, warm, 0.01 rad per call", best_ns(n, [&](std::size_t i) {
               extract_rotation(Eigen::AngleAxisd(0.01 * double(i), Vec3(0.6, 0.8, 0)).toRotationMatrix() * s,
                                q);
               return q.w();
           }));
}
