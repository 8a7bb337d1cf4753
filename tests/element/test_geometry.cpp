// SPDX-License-Identifier: MIT
#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "tet_shapes.hpp"

using namespace stab::element;
using namespace stab::element::testing;

namespace {

Corners corner_tet() { return corners({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)}); }

/// Distance of p to the plane through a, b, c, in long double.
double plane_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
    using V = Eigen::Matrix<long double, 3, 1>;
    const V pa = (p - a).cast<long double>(), ba = (b - a).cast<long double>(),
            ca = (c - a).cast<long double>();
    const V n = ba.cross(ca);
    return static_cast<double>(std::abs(n.dot(pa)) / n.norm());
}

}  // namespace

TEST(Geometry, VolumeSignFollowsOrientation) {
    const Corners x = corner_tet();
    EXPECT_NEAR(signed_volume(x), 1.0 / 6.0, 1e-15);
    Corners y = x;
    y.col(1).swap(y.col(2));
    EXPECT_NEAR(signed_volume(y), -1.0 / 6.0, 1e-15);
    EXPECT_NEAR(measure(y).volume, -1.0 / 6.0, 1e-15);
}

TEST(Geometry, RegularTetClosedForms) {
    const double a = 2.5;
    const Geometry g = measure(regular_tet(a));
    EXPECT_NEAR(g.volume, a * a * a / (6.0 * std::sqrt(2.0)), 1e-12);
    for (double l : g.edge_length)
        EXPECT_NEAR(l, a, 1e-12);
    for (double d : g.dihedral)
        EXPECT_NEAR(d, std::acos(1.0 / 3.0), 1e-12);
    for (double h : g.height)
        EXPECT_NEAR(h, a * std::sqrt(2.0 / 3.0), 1e-12);
    for (double f : g.face_area)
        EXPECT_NEAR(f, std::sqrt(3.0) / 4.0 * a * a, 1e-12);
    EXPECT_NEAR(g.edge_ratio, 1.0, 1e-12);
    EXPECT_NEAR(g.min_dihedral, g.max_dihedral, 1e-12);
}

TEST(Geometry, CornerTetDihedralsByEdge) {
    const Geometry g = measure(corner_tet());
    // Edges along the axes (0-1, 0-2, 0-3) meet two coordinate planes at a right angle; the
    // others meet one coordinate plane and the slanted face x+y+z=1 at acos(1/√3).
    for (int e = 0; e < 3; ++e)
        EXPECT_NEAR(g.dihedral[e], std::numbers::pi / 2, 1e-14);
    for (int e = 3; e < 6; ++e)
        EXPECT_NEAR(g.dihedral[e], std::acos(1.0 / std::sqrt(3.0)), 1e-14);
    EXPECT_NEAR(g.height[0], 1.0 / std::sqrt(3.0), 1e-14);
    for (int i = 1; i < 4; ++i)
        EXPECT_NEAR(g.height[i], 1.0, 1e-14);
    EXPECT_NEAR(g.edge_ratio, 1.0 / std::sqrt(2.0), 1e-14);
}

TEST(Geometry, HeightsAreVolumeOverFaceArea) {
    std::mt19937 rng(7);
    for (int trial = 0; trial < 50; ++trial) {
        const Corners x = random_similarity(jittered_regular(rng, 0.4), rng);
        const Geometry g = measure(x);
        for (int i = 0; i < 4; ++i) {
            EXPECT_NEAR(g.height[i] * g.face_area[i] / 3.0, std::abs(g.volume), 1e-12 * std::abs(g.volume));
            const auto& f = face_corners[i];
            EXPECT_NEAR(g.height[i], plane_distance(x.col(i), x.col(f[0]), x.col(f[1]), x.col(f[2])),
                        1e-10 * g.height[i]);
        }
    }
}

TEST(Geometry, InvariantUnderSimilarity) {
    std::mt19937 rng(11);
    for (int trial = 0; trial < 50; ++trial) {
        const Corners x = jittered_regular(rng, 0.4);
        double s = 1;
        const Geometry g0 = measure(x), g1 = measure(random_similarity(x, rng, &s));
        EXPECT_NEAR(g1.volume, s * s * s * g0.volume, 1e-10 * s * s * s * std::abs(g0.volume));
        for (int e = 0; e < 6; ++e) {
            EXPECT_NEAR(g1.edge_length[e], s * g0.edge_length[e], 1e-12 * s);
            EXPECT_NEAR(g1.dihedral[e], g0.dihedral[e], 1e-10);
        }
        for (int i = 0; i < 4; ++i)
            EXPECT_NEAR(g1.height[i], s * g0.height[i], 1e-10 * s * g0.height[i]);
        EXPECT_NEAR(g1.edge_ratio, g0.edge_ratio, 1e-12);
    }
}

TEST(Geometry, NearlyFlatSliverStaysAccurate) {
    // Symmetric sliver lifted by ±h: its small dihedrals shrink in proportion to h and its large
    // ones approach π, with no cancellation floor even at h = 1e-9 of the edge.
    for (double h : {1e-3, 1e-6, 1e-9}) {
        const auto sl = [](double lift) {
            return corners({Vec3(1, 0, lift), Vec3(0, 1, -lift), Vec3(-1, 0, lift), Vec3(0, -1, -lift)});
        };
        const Geometry g1 = measure(sl(h)), g2 = measure(sl(2 * h));
        EXPECT_GT(g1.min_dihedral, 0.0);
        EXPECT_NEAR(g2.min_dihedral / g1.min_dihedral, 2.0, 1e-5);
        EXPECT_NEAR((std::numbers::pi - g2.max_dihedral) / (std::numbers::pi - g1.max_dihedral), 2.0, 1e-5);
        const Corners x = sl(h);
        for (int i = 0; i < 4; ++i) {
            const auto& f = face_corners[i];
            EXPECT_NEAR(g1.height[i], plane_distance(x.col(i), x.col(f[0]), x.col(f[1]), x.col(f[2])),
                        1e-6 * g1.height[i]);
        }
    }
}

TEST(Geometry, FlatTetHasZeroHeightsAndStraightAngles) {
    const Geometry g = measure(corners({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0.3, 0.3, 0)}));
    EXPECT_EQ(g.volume, 0.0);
    for (double h : g.height)
        EXPECT_EQ(h, 0.0);
    EXPECT_NEAR(g.max_dihedral, std::numbers::pi, 1e-12);
    EXPECT_NEAR(g.min_dihedral, 0.0, 1e-12);
}
