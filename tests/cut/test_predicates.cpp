// SPDX-License-Identifier: MIT
// element::orient3d and element::plane_side against CGAL's exact predicates and exact numbers,
// on random, nearly degenerate and exactly degenerate inputs.

#include <array>
#include <cmath>
#include <random>

#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <gtest/gtest.h>

#include "stab/element/predicates.hpp"

namespace {

using P = std::array<double, 3>;
using Epick = CGAL::Exact_predicates_inexact_constructions_kernel;
using Epeck = CGAL::Exact_predicates_exact_constructions_kernel;

int cgal_orient(const P& a, const P& b, const P& c, const P& d) {
    const Epick::Point_3 pa(a[0], a[1], a[2]), pb(b[0], b[1], b[2]), pc(c[0], c[1], c[2]),
        pd(d[0], d[1], d[2]);
    // CGAL: POSITIVE when d lies on the positive side of the oriented plane (a, b, c), i.e.
    // when (b−a, c−a, d−a) is positively oriented: the same sign as ours.
    return static_cast<int>(CGAL::orientation(pa, pb, pc, pd));
}

int cgal_plane_side(const P& n, double offset, const P& x) {
    const Epeck::FT v =
        Epeck::FT(n[0]) * x[0] + Epeck::FT(n[1]) * x[1] + Epeck::FT(n[2]) * x[2] - Epeck::FT(offset);
    return static_cast<int>(CGAL::sign(v));
}

TEST(Predicates, Orient3dAgreesWithCgalOnRandomAndNearlyFlatTets) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
    int decided_exactly = 0;
    for (int trial = 0; trial < 20000; ++trial) {
        P a{u(rng), u(rng), u(rng)}, b{u(rng), u(rng), u(rng)}, c{u(rng), u(rng), u(rng)}, d{};
        if (trial % 2 == 0) {
            d = {u(rng), u(rng), u(rng)};
        } else {
            // d on the plane of a, b, c up to rounding, then moved by a few ulps.
            const double s = u(rng), t = u(rng);
            for (int k = 0; k < 3; ++k)
                d[k] = a[k] + s * (b[k] - a[k]) + t * (c[k] - a[k]);
            for (int k = 0; k < 3; ++k)
                for (int ulp = trial % 7; ulp > 0; --ulp)
                    d[k] = std::nextafter(d[k], trial % 3 ? 2.0 : -2.0);
            ++decided_exactly;
        }
        const int ours = stab::element::orient3d(a, b, c, d), cgal = cgal_orient(a, b, c, d);
        ASSERT_EQ(ours, cgal) << "trial " << trial;
    }
    EXPECT_GT(decided_exactly, 0);
    // Exactly coplanar points on a grid of dyadic numbers: zero, exactly.
    for (int i = 0; i < 200; ++i) {
        const double s = std::ldexp(1.0, -i % 40);
        const P a{0, 0, 0}, b{s, 0, 0}, c{0, s, 0}, d{0.375 * s, 0.625 * s, 0};
        EXPECT_EQ(stab::element::orient3d(a, b, c, d), 0);
        EXPECT_EQ(cgal_orient(a, b, c, d), 0);
    }
    // A positively oriented unit tet, and its mirror.
    EXPECT_EQ(stab::element::orient3d({0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}), 1);
    EXPECT_EQ(stab::element::orient3d({0, 0, 0}, {0, 1, 0}, {1, 0, 0}, {0, 0, 1}), -1);
}

TEST(Predicates, PlaneSideAgreesWithExactArithmeticNearThePlane) {
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-1, 1);
    int nonzero_tiny = 0;
    for (int trial = 0; trial < 20000; ++trial) {
        const P n{u(rng), u(rng), 1.0 + u(rng)};
        P x{u(rng), u(rng), 0};
        // x on the plane n·x = offset up to rounding, then moved by 0..3 ulps in z.
        const double offset = u(rng);
        x[2] = (offset - n[0] * x[0] - n[1] * x[1]) / n[2];
        for (int ulp = trial % 4; ulp > 0; --ulp)
            x[2] = std::nextafter(x[2], trial % 2 ? 5.0 : -5.0);
        const int ours = stab::element::plane_side(n, offset, x), exact = cgal_plane_side(n, offset, x);
        ASSERT_EQ(ours, exact) << "trial " << trial;
        nonzero_tiny += exact != 0 && std::abs(n[0] * x[0] + n[1] * x[1] + n[2] * x[2] - offset) < 1e-15;
    }
    EXPECT_GT(nonzero_tiny, 0);  // the filter was not enough for these: the exact stage decided
    // Exactly on the plane (dyadic values).
    EXPECT_EQ(stab::element::plane_side({0.5, 0.25, 1}, 1.0, {0.5, 1, 0.5}), 0);
    EXPECT_EQ(cgal_plane_side({0.5, 0.25, 1}, 1.0, {0.5, 1, 0.5}), 0);
}

}  // namespace
