// SPDX-License-Identifier: MIT
#include <random>

#include <gtest/gtest.h>

#include "tet_shapes.hpp"

using namespace stab::element;
using namespace stab::element::testing;

namespace {

/// Central difference of f with respect to point `which` of `p`.
template <class F>
Vec3 central_difference(F f, std::array<Vec3, 4> p, int which, double h) {
    Vec3 g;
    for (int k = 0; k < 3; ++k) {
        std::array<Vec3, 4> a = p, b = p;
        a[which][k] += h;
        b[which][k] -= h;
        g[k] = (f(a) - f(b)) / (2 * h);
    }
    return g;
}

std::array<Vec3, 4> random_points(std::mt19937& rng, double scale) {
    const Corners x = scale * jittered_regular(rng, 0.4);
    return {x.col(0), x.col(1), x.col(2), x.col(3)};
}

}  // namespace

TEST(Constraints, EdgeValueAndGradient) {
    std::mt19937 rng(43);
    for (double scale : {1e-3, 1.0, 1e2}) {
        for (int trial = 0; trial < 20; ++trial) {
            const auto p = random_points(rng, scale);
            const double l0 = 0.7 * (p[1] - p[0]).squaredNorm();
            Vec3 dx, dy;
            const double c = edge_constraint(p[0], p[1], l0, &dx, &dy);
            EXPECT_NEAR(c, (p[1] - p[0]).squaredNorm() - l0, 1e-14 * l0);
            const auto f = [&](const std::array<Vec3, 4>& q) {
                return edge_constraint(q[0], q[1], l0, nullptr, nullptr);
            };
            const double h = 1e-5 * scale;
            EXPECT_LT((dx - central_difference(f, p, 0, h)).norm(), 1e-7 * dx.norm());
            EXPECT_LT((dy - central_difference(f, p, 1, h)).norm(), 1e-7 * dy.norm());
        }
    }
}

TEST(Constraints, HeightValueAndGradient) {
    std::mt19937 rng(47);
    for (double scale : {1e-3, 1.0, 1e2}) {
        for (int trial = 0; trial < 20; ++trial) {
            const auto p = random_points(rng, scale);
            const Geometry g = measure(corners(p));
            const double h0 = 0.8 * g.height[3] * g.height[3];
            std::array<Vec3, 4> grad;
            const double c = height_constraint(p[0], p[1], p[2], p[3], h0, &grad);
            EXPECT_NEAR(c, g.height[3] * g.height[3] - h0, 1e-10 * h0);
            const auto f = [&](const std::array<Vec3, 4>& q) {
                return height_constraint(q[0], q[1], q[2], q[3], h0, nullptr);
            };
            const double h = 1e-5 * scale;
            double gn = 0;
            for (const auto& v : grad)
                gn = std::max(gn, v.norm());
            for (int i = 0; i < 4; ++i)
                EXPECT_LT((grad[i] - central_difference(f, p, i, h)).norm(), 1e-6 * gn) << "corner " << i;
            // Translation invariance: the gradients sum to zero.
            EXPECT_LT((grad[0] + grad[1] + grad[2] + grad[3]).norm(), 1e-10 * gn);
        }
    }
}

TEST(Constraints, HeightOfCollapsedBaseIsZeroWithoutDirection) {
    std::array<Vec3, 4> grad;
    const double c =
        height_constraint(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0), Vec3(0, 0, 1), 0.25, &grad);
    EXPECT_EQ(c, -0.25);
    for (const auto& v : grad)
        EXPECT_EQ(v.norm(), 0.0);
}

TEST(Constraints, VolumeValueAndGradient) {
    std::mt19937 rng(53);
    for (double scale : {1e-3, 1.0, 1e2}) {
        for (int trial = 0; trial < 20; ++trial) {
            const auto p = random_points(rng, scale);
            const double six_v = 6.0 * signed_volume(corners(p));
            const double six_v0 = 0.9 * six_v;
            std::array<Vec3, 4> grad;
            const double c = volume_constraint(p[0], p[1], p[2], p[3], six_v0, &grad);
            EXPECT_NEAR(c, six_v - six_v0, 1e-12 * std::abs(six_v));
            const auto f = [&](const std::array<Vec3, 4>& q) {
                return volume_constraint(q[0], q[1], q[2], q[3], six_v0, nullptr);
            };
            const double h = 1e-5 * scale;
            for (int i = 0; i < 4; ++i)
                EXPECT_LT((grad[i] - central_difference(f, p, i, h)).norm(), 1e-7 * grad[i].norm()) << i;
        }
    }
}
