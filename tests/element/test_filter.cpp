// SPDX-License-Identifier: MIT
#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "stab/core/error.hpp"
#include "tet_shapes.hpp"

using namespace stab::element;
using namespace stab::element::testing;

namespace {

const stab::Material kMaterial{1.0e6, 0.35, 1000.0};

/// The six rigid motions of the tet (three translations, three rotations about the centroid).
Eigen::Matrix<double, 12, 6> rigid_modes(const Corners& x) {
    const Vec3 c = x.rowwise().mean();
    Eigen::Matrix<double, 12, 6> r = Eigen::Matrix<double, 12, 6>::Zero();
    for (int i = 0; i < 4; ++i) {
        r.block<3, 3>(3 * i, 0).setIdentity();
        const Vec3 p = x.col(i) - c;
        for (int a = 0; a < 3; ++a)
            r.block<3, 1>(3 * i, 3 + a) = Vec3::Unit(a).cross(p);
    }
    return r;
}

void check_filter(const Corners& x, double fraction) {
    const Mat12 k = stiffness(x, kMaterial);
    const double top = lambda_max(k);
    const double limit = fraction * top;
    const Filtered f = filter_stiffness(k, limit);

    EXPECT_EQ((f.stiffness - f.stiffness.transpose()).norm(), 0.0);
    int above = 0;
    for (int i = 0; i < 12; ++i)
        above += f.eigenvalues(i) > limit;
    EXPECT_EQ(f.clamped_modes, above);
    EXPECT_GE(f.clamped_modes, 1);
    for (int i = 1; i < 12; ++i)
        EXPECT_LE(f.eigenvalues(i - 1), f.eigenvalues(i));
    EXPECT_LT((f.eigenvectors.transpose() * f.eigenvectors - Mat12::Identity()).norm(), 1e-12);

    // Every eigenvalue of K' is at most the limit.
    Eigen::SelfAdjointEigenSolver<Mat12> es(f.stiffness, Eigen::EigenvaluesOnly);
    EXPECT_LE(es.eigenvalues()(11), limit + 1e-13 * top);  // up to rounding of size ε·λmax(Ke)
    // Unclamped eigenpairs unchanged, clamped ones moved to the limit, same eigenvectors.
    for (int i = 0; i < 12; ++i) {
        const auto phi = f.eigenvectors.col(i);
        const double lam = i < 12 - f.clamped_modes ? f.eigenvalues(i) : limit;
        EXPECT_LT((f.stiffness * phi - lam * phi).norm(), 1e-12 * top) << "mode " << i;
    }
    // Rigid motions stay free of force, as in Ke.
    const auto r = rigid_modes(x);
    for (int j = 0; j < 6; ++j) {
        const double n = r.col(j).norm();
        EXPECT_LT((f.stiffness * r.col(j)).norm(), 1e-11 * top * n) << "rigid mode " << j;
        EXPECT_LT((f.stiffness * r.col(j) - k * r.col(j)).norm(), 1e-11 * top * n);
    }
}

}  // namespace

TEST(Filter, ClampsBadShapesAndKeepsTheRest) {
    std::mt19937 rng(23);
    for (const Corners& s : {needle(), wedge(), spindle(), sliver(), cap(), regular_tet()})
        for (double fraction : {0.9, 0.5, 0.1, 1e-3})
            for (int trial = 0; trial < 3; ++trial)
                check_filter(random_similarity(s, rng), fraction);
}

TEST(Filter, LimitAboveSpectrumChangesNothing) {
    const Mat12 k = stiffness(sliver(), kMaterial);
    const Filtered f = filter_stiffness(k, 1.01 * lambda_max(k));
    EXPECT_EQ(f.clamped_modes, 0);
    EXPECT_EQ((f.stiffness - k).norm(), 0.0);
}

TEST(Filter, RigidModesNeverClampedEvenForATinyLimit) {
    const Mat12 k = stiffness(regular_tet(), kMaterial);
    const double top = lambda_max(k);
    const Filtered f = filter_stiffness(k, 1e-20 * top);  // below the rounding noise
    EXPECT_EQ(f.clamped_modes, 6);
    Eigen::SelfAdjointEigenSolver<Mat12> es(f.stiffness, Eigen::EigenvaluesOnly);
    for (int i = 0; i < 6; ++i)
        EXPECT_LT(std::abs(es.eigenvalues()(i)), 1e-11 * top);
}

TEST(Filter, RejectsNonPositiveLimit) {
    const Mat12 k = stiffness(regular_tet(), kMaterial);
    EXPECT_THROW(filter_stiffness(k, 0.0), stab::Exception);
    EXPECT_THROW(filter_stiffness(k, -1.0), stab::Exception);
    EXPECT_THROW(filter_stiffness(k, std::nan("")), stab::Exception);
}
