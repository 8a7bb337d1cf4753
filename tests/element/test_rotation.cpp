// SPDX-License-Identifier: MIT
#include <cmath>
#include <numbers>
#include <random>

#include <Eigen/SVD>
#include <gtest/gtest.h>

#include "tet_shapes.hpp"

using namespace stab::element;
using namespace stab::element::testing;

namespace {

Mat3 random_spd(std::mt19937& rng, double lo, double hi) {
    std::uniform_real_distribution<double> u(lo, hi);
    const Mat3 q = random_rotation(rng);
    return q * Vec3(u(rng), u(rng), u(rng)).asDiagonal() * q.transpose();
}

/// Largest tr(Rᵀ F) over rotations: s1 + s2 + sign(det F) s3.
double best_trace(const Mat3& f) {
    const Vec3 s = Eigen::JacobiSVD<Mat3>(f).singularValues();
    return s(0) + s(1) + (f.determinant() < 0 ? -s(2) : s(2));
}

void expect_unit(const Eigen::Quaterniond& q) {
    ASSERT_TRUE(q.coeffs().allFinite());
    EXPECT_NEAR(q.norm(), 1.0, 1e-12);
}

void expect_polar(const Mat3& f, const Eigen::Quaterniond& q, double tol) {
    expect_unit(q);
    const Mat3 r = q.toRotationMatrix();
    const Mat3 s = r.transpose() * f;
    EXPECT_LT((s - s.transpose()).norm(), tol * f.norm());  // F = R S with S symmetric
    EXPECT_NEAR(s.trace(), best_trace(f), tol * f.norm());  // ... and the best such R
}

}  // namespace

TEST(Rotation, RecoversRotationOfAStretch) {
    std::mt19937 rng(59);
    for (int trial = 0; trial < 100; ++trial) {
        const Mat3 r0 = random_rotation(rng);
        const Mat3 f = r0 * random_spd(rng, 0.3, 3.0);
        Eigen::Quaterniond q = Eigen::Quaterniond::Identity();  // cold start, default iterations
        extract_rotation(f, q);
        expect_polar(f, q, 1e-9);
        EXPECT_LT((q.toRotationMatrix() - r0).norm(), 1e-8);
    }
}

TEST(Rotation, InvertedDeformation) {
    std::mt19937 rng(61);
    for (int trial = 0; trial < 100; ++trial) {
        const Mat3 b = random_rotation(rng);
        const Mat3 s = b * Vec3(1.3, 0.8, -0.4).asDiagonal() * b.transpose();  // one axis flipped
        const Mat3 f = random_rotation(rng) * s;
        ASSERT_LT(f.determinant(), 0);
        Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
        extract_rotation(f, q);
        expect_polar(f, q, 1e-8);
    }
}

TEST(Rotation, DegenerateDeformations) {
    std::mt19937 rng(67);
    for (int trial = 0; trial < 50; ++trial) {
        const Mat3 r0 = random_rotation(rng), b = random_rotation(rng);
        // Flattened to a plane: rank 2, the rotation is still unique.
        const Mat3 flat = r0 * (b * Vec3(1.1, 0.7, 0.0).asDiagonal() * b.transpose());
        Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
        extract_rotation(flat, q, 200);
        expect_polar(flat, q, 1e-8);
        // Collapsed to a line, or to a point: any rotation will do, but it must be one.
        const Mat3 line = r0 * (b * Vec3(1.0, 0.0, 0.0).asDiagonal() * b.transpose());
        extract_rotation(line, q, 200);
        expect_unit(q);
        EXPECT_NEAR((q.toRotationMatrix().transpose() * line).trace(), best_trace(line), 1e-8);
    }
    Eigen::Quaterniond q(0.5, 0.5, 0.5, 0.5);
    const Eigen::Quaterniond before = q;
    extract_rotation(Mat3::Zero(), q);
    expect_unit(q);
    EXPECT_TRUE(q.isApprox(before));
    Mat3 bad = Mat3::Identity();
    bad(1, 2) = std::nan("");
    extract_rotation(bad, q);
    expect_unit(q);
    EXPECT_TRUE(q.isApprox(before));
}

TEST(Rotation, NonUnitOrZeroStartIsNormalised) {
    const Mat3 r0 = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
    Eigen::Quaterniond q(3.0, 0.0, 0.0, 0.0);
    extract_rotation(r0, q, 200);
    expect_unit(q);
    EXPECT_LT((q.toRotationMatrix() - r0).norm(), 1e-10);
    Eigen::Quaterniond z(0.0, 0.0, 0.0, 0.0);
    extract_rotation(r0, z, 200);
    expect_unit(z);
    EXPECT_LT((z.toRotationMatrix() - r0).norm(), 1e-10);
}

TEST(Rotation, EscapesHalfTurnSaddle) {
    // From the identity, a half turn has zero torque: the plain iteration would stop at once.
    for (const Vec3& axis : {Vec3(0, 0, 1), Vec3(1, 0, 0), Vec3(1, 1, 0).normalized()}) {
        const Mat3 f =
            Eigen::AngleAxisd(std::numbers::pi, axis).toRotationMatrix() * Vec3(1.5, 1.0, 0.7).asDiagonal();
        Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
        extract_rotation(f, q, 200);
        expect_polar(f, q, 1e-8);
    }
}

TEST(Rotation, WarmStartTracksASpinningStretch) {
    // A stretched body spinning by 0.05 rad per step: from the last step's rotation, two
    // iterations per step keep the rotation accurate all the way round.
    const Mat3 s = Vec3(1.4, 1.0, 0.8).asDiagonal();
    const Vec3 axis = Vec3(0.3, -0.5, 0.8).normalized();
    Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
    double worst = 0;
    for (int step = 1; step <= 200; ++step) {
        const Mat3 r0 = Eigen::AngleAxisd(0.05 * step, axis).toRotationMatrix();
        extract_rotation(r0 * s, q, 2);
        expect_unit(q);
        worst = std::max(worst, (q.toRotationMatrix() - r0).norm());
    }
    EXPECT_LT(worst, 1e-9);
    // A cold start with the same two iterations is far off: the warm start is what makes it work.
    Eigen::Quaterniond cold = Eigen::Quaterniond::Identity();
    const Mat3 r_end = Eigen::AngleAxisd(0.05 * 200, axis).toRotationMatrix();
    extract_rotation(r_end * s, cold, 2);
    EXPECT_GT((cold.toRotationMatrix() - r_end).norm(), 10 * worst);
}
