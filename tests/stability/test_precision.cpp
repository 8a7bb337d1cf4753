// SPDX-License-Identifier: MIT
// Where double precision could lose the answer (docs/stability.md, Precision): the measures,
// the element bound and the validation of near-degenerate tets, against references computed
// in long double (64-bit mantissa: 2048 times finer than double) from the same double corners.
// Each comparison asserts the forward error bound of the double computation, not a tuned
// tolerance: for the triple product a·(b×c) of edge vectors a, b, c it is about 10u|a||b||c|
// (u = 2⁻⁵³), so the relative error of a volume V is ≤ 10u|a||b||c| / |6V|, about 2·10⁻⁴ at
// V = 10⁻¹² L³ and 2·10⁻³ at the 10⁻¹³ L³ below which validate() refuses a tet.

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <random>
#include <string>

#include "stab/bake/validate.hpp"
#include "stab/core/error.hpp"
#include "stab/element/element.hpp"

namespace {

using namespace stab;
using LD = long double;
using P = std::array<double, 3>;
constexpr double u = 0x1p-53;

element::Corners corners(const std::array<P, 4>& p) {
    element::Corners x;
    for (int k = 0; k < 4; ++k)
        for (int d = 0; d < 3; ++d)
            x(d, k) = p[std::size_t(k)][std::size_t(d)];
    return x;
}

using V3 = Eigen::Matrix<LD, 3, 1>;
V3 edge(const std::array<P, 4>& p, int i, int j) {
    V3 e;
    for (int d = 0; d < 3; ++d)
        e(d) = LD(p[std::size_t(j)][std::size_t(d)]) - LD(p[std::size_t(i)][std::size_t(d)]);
    return e;
}

LD volume_ld(const std::array<P, 4>& p) { return edge(p, 0, 1).dot(edge(p, 0, 2).cross(edge(p, 0, 3))) / 6; }

/// |a||b||c| of the edges leaving corner 0: the scale of the triple product's rounding error.
double edge_product(const std::array<P, 4>& p) {
    return double(edge(p, 0, 1).norm() * edge(p, 0, 2).norm() * edge(p, 0, 3).norm());
}

/// A sliver: the unit square's corners with the last one lifted by δ (V = δ/6), moved by `offset`.
std::array<P, 4> sliver(double delta, double offset) {
    return {P{offset, offset, offset}, P{offset + 1, offset, offset}, P{offset + 1, offset + 1, offset},
            P{offset, offset + 1, offset + delta}};
}

/// A cap: the triangle (0,0,0) (1,0,0) (0,1,0) and an apex above its centroid at height h.
std::array<P, 4> cap(double h) { return {P{0, 0, 0}, P{1, 0, 0}, P{0, 1, 0}, P{1.0 / 3, 1.0 / 3, h}}; }

TEST(Precision, VolumesAndHeightsOfSliversMeetTheForwardErrorBound) {
    for (const double offset : {0.0, 0.37, 1e3}) {
        for (int k = 3; k <= 13; ++k) {
            const double rel = std::pow(10.0, -k);
            const double longest = std::sqrt(2.0);
            const auto p = sliver(6 * rel * longest * longest * longest, offset);
            SCOPED_TRACE("V/L^3 = 1e-" + std::to_string(k) + ", offset " + std::to_string(offset));
            const LD v_ref = volume_ld(p);
            ASSERT_GT(v_ref, 0);
            const double bound = 10 * u * edge_product(p) / double(6 * v_ref);
            const auto g = element::measure(corners(p));
            EXPECT_LE(std::abs(double((LD(g.volume) - v_ref) / v_ref)), bound);
            EXPECT_LE(std::abs(double((LD(element::signed_volume(corners(p))) - v_ref) / v_ref)), bound);
            // heights: |6V| / |cross of the opposite face|; the cross product of a non-degenerate
            // face is accurate to a few u, so the volume's bound carries over
            for (int i = 0; i < 4; ++i) {
                const int a = element::face_corners[i][0], b = element::face_corners[i][1],
                          c = element::face_corners[i][2];
                const LD h_ref = 6 * v_ref / edge(p, a, b).cross(edge(p, a, c)).norm();
                EXPECT_LE(std::abs(double((LD(g.height[std::size_t(i)]) - h_ref) / h_ref)), bound + 8 * u)
                    << "corner " << i;
            }
        }
    }
}

TEST(Precision, DihedralsNearZeroAndNearStraightAreAccurate) {
    // atan2(|n1×n2|, n1·n2): |n1×n2| of nearly parallel normals has absolute error ~u|n1||n2|,
    // so the angle's absolute error stays ~u whether it is near 0 or near π (acos would lose
    // half the digits there).
    for (const double h : {1e-2, 1e-4, 1e-6, 1e-8}) {
        const auto p = cap(h);
        const auto g = element::measure(corners(p));
        for (int e = 0; e < 6; ++e) {
            const int a = element::edge_nodes[e][0], b = element::edge_nodes[e][1];
            const int c = element::edge_nodes[element::opposite_edge[e]][0],
                      d = element::edge_nodes[element::opposite_edge[e]][1];
            const V3 t = edge(p, a, b);
            const V3 n1 = t.cross(edge(p, a, c)), n2 = t.cross(edge(p, a, d));
            const LD ref = std::atan2(n1.cross(n2).norm(), n1.dot(n2));
            EXPECT_NEAR(g.dihedral[std::size_t(e)], double(ref), 64 * u) << "h " << h << " edge " << e;
        }
        EXPECT_GT(g.max_dihedral, M_PI - 20 * h);  // the apex edges are nearly straight
    }
    // the cap of the stability suite: 179.99° is resolved to ~1e-14 rad
    const auto g = element::measure(corners(cap(1e-4)));
    EXPECT_GT(g.max_dihedral * 180 / M_PI, 179.9);
    EXPECT_LT(g.min_dihedral, 1e-3);
}

TEST(Precision, EdgeRatioOfANeedle) {
    // the short edge is the difference of two nearby corners: exact in double (Sterbenz)
    for (const double r : {1e-5, 1e-8, 1e-12}) {
        const std::array<P, 4> p = {P{0, 0, 0}, P{r, 0, 0}, P{0.5, 1, 0}, P{0.5, 0.3, 1}};
        const auto g = element::measure(corners(p));
        LD longest = 0;
        for (int i = 0; i < 4; ++i)
            for (int j = i + 1; j < 4; ++j)
                longest = std::max(longest, edge(p, i, j).norm());
        EXPECT_NEAR(g.edge_ratio, double(LD(r) / longest), 4 * u * g.edge_ratio);
    }
}

/// λmax(Ke) / me of a tet in long double: shape gradients from the inverse edge matrix,
/// Ke = V Bᵀ D B, eigenvalues by Eigen's self-adjoint solver.
LD omega2_ld(const std::array<P, 4>& p, const Material& m) {
    Eigen::Matrix<LD, 3, 3> E;
    E.col(0) = edge(p, 0, 1);
    E.col(1) = edge(p, 0, 2);
    E.col(2) = edge(p, 0, 3);
    const LD v = std::abs(E.determinant()) / 6;
    const Eigen::Matrix<LD, 3, 3> Einv = E.inverse();  // rows: ∇N1, ∇N2, ∇N3
    Eigen::Matrix<LD, 4, 3> grad;
    grad.row(0) = -(Einv.row(0) + Einv.row(1) + Einv.row(2));
    grad.row(1) = Einv.row(0);
    grad.row(2) = Einv.row(1);
    grad.row(3) = Einv.row(2);
    const LD E_ = m.young_modulus, nu = m.poisson_ratio;
    const LD lambda = E_ * nu / ((1 + nu) * (1 - 2 * nu)), mu = E_ / (2 * (1 + nu));
    Eigen::Matrix<LD, 6, 6> D = Eigen::Matrix<LD, 6, 6>::Zero();
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j)
            D(i, j) = lambda;
        D(i, i) = lambda + 2 * mu;
        D(i + 3, i + 3) = mu;
    }
    Eigen::Matrix<LD, 6, 12> B = Eigen::Matrix<LD, 6, 12>::Zero();
    for (int n = 0; n < 4; ++n) {
        const LD gx = grad(n, 0), gy = grad(n, 1), gz = grad(n, 2);
        B(0, 3 * n) = gx;
        B(1, 3 * n + 1) = gy;
        B(2, 3 * n + 2) = gz;
        B(3, 3 * n + 1) = gz;
        B(3, 3 * n + 2) = gy;
        B(4, 3 * n) = gz;
        B(4, 3 * n + 2) = gx;
        B(5, 3 * n) = gy;
        B(5, 3 * n + 1) = gx;
    }
    const Eigen::Matrix<LD, 12, 12> K = v * B.transpose() * D * B;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<LD, 12, 12>> es(K, Eigen::EigenvaluesOnly);
    return es.eigenvalues()(11) / (m.density * v / 4);
}

TEST(Precision, ElementBoundOfExtremeTetsAgreesWithLongDouble) {
    // ω²e scales as 1/h², h the smallest height: its relative error is about twice the
    // height's (bounded as above), plus the eigenvalue's few u.
    const Material m{1e6, 0.499, 1000};
    struct Shape {
        const char* name;
        std::array<P, 4> p;
    };
    const double longest = std::sqrt(2.0);
    const std::vector<Shape> shapes = {
        {"sliver 1e-12", sliver(6e-12 * longest * longest * longest, 0.0)},
        {"sliver 1e-12 at 1e3", sliver(6e-12 * longest * longest * longest, 1e3)},
        {"cap 179.99", cap(1.1e-4)},
        {"needle 1e-5", {P{0, 0, 0}, P{1e-5, 0, 0}, P{0.5, 1, 0}, P{0.5, 0.3, 1}}},
    };
    for (const auto& s : shapes) {
        const LD ref = omega2_ld(s.p, m);
        const double got = element::omega2_bound(corners(s.p), m);
        const double bound = 2 * 10 * u * edge_product(s.p) / double(6 * std::abs(volume_ld(s.p))) + 1e-12;
        EXPECT_LE(std::abs(double((LD(got) - ref) / ref)), bound)
            << s.name << ": " << got << " vs " << double(ref);
    }
}

TEST(Precision, ValidateRefusesWhatDoubleCannotDecideAndNamesTheTet) {
    // Near-flat tets whose double determinant is at the rounding level (V/L³ ~ 1e-16): the sign
    // of the double triple product is noise there. validate() must call every one of them
    // (near-)flat, never inverted and never accept it, whatever the rounding did.
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> unit(0, 1);
    int inverted_by_double = 0;
    for (int trial = 0; trial < 200; ++trial) {
        // the fourth corner put on the plane of the other three in double: off it by rounding only
        const P a{unit(rng), unit(rng), unit(rng)}, b{unit(rng), unit(rng), unit(rng)},
            c{unit(rng), unit(rng), unit(rng)};
        const double s = unit(rng), t = unit(rng);
        P d;
        for (std::size_t k = 0; k < 3; ++k)
            d[k] = a[k] + s * (b[k] - a[k]) + t * (c[k] - a[k]);
        const std::array<P, 4> p = {a, b, c, d};
        TetMesh mesh;
        mesh.source = "flat.msh";
        for (const auto& q : p)
            mesh.points.push_back(q);
        mesh.tets = {{0, 1, 2, 3}};
        if (element::signed_volume(corners(p)) < 0)
            ++inverted_by_double;
        try {
            bake::validate(mesh);
            ADD_FAILURE() << "accepted a tet flat up to rounding (trial " << trial << ")";
        } catch (const Exception& e) {
            const std::string msg = e.what();
            EXPECT_NE(msg.find("flat.msh: 1 tetrahedra of zero or near-zero volume"), std::string::npos)
                << msg;
            EXPECT_NE(msg.find("tet 0 (nodes 0 1 2 3)"), std::string::npos) << msg;
        }
    }
    std::cout << "[          ] the double determinant called " << inverted_by_double
              << " of 200 near-flat tets inverted; validate called all of them flat\n";
    // Just above the threshold the tet is accepted, also away from the origin.
    for (const double off : {0.0, 1e3}) {
        TetMesh mesh;
        mesh.source = "ok.msh";
        const double longest = std::sqrt(2.0);
        for (const auto& q : sliver(6 * 2e-13 * longest * longest * longest, off))
            mesh.points.push_back(q);
        mesh.tets = {{0, 1, 2, 3}};
        EXPECT_NO_THROW(bake::validate(mesh)) << "offset " << off;
    }
}

TEST(Precision, FilterOfAStiffSliverClampsRoundingNoiseToo) {
    // A 10⁻¹² L³ sliver filtered at a limit 10²¹ below λmax(Ke): the plain clamp's rounding
    // (ε λmax ≈ 10⁵ × limit) stays in K'; the rest-shape overload clamps it and keeps the rigid
    // motions exact.
    const Material m{1e6, 0.3, 1000};
    const double longest = std::sqrt(2.0);
    const auto x = corners(sliver(6e-12 * longest * longest * longest, 0.0));
    const element::Mat12 k = element::stiffness(x, m);
    const double top = element::lambda_max(k);
    const double limit = 1e-21 * top;
    const auto plain = element::filter_stiffness(k, limit);
    const auto robust = element::filter_stiffness(k, limit, x);
    EXPECT_FALSE(plain.reclamped);
    EXPECT_TRUE(robust.reclamped);
    EXPECT_EQ(robust.clamped_modes, plain.clamped_modes);
    const double plain_max = element::lambda_max(plain.stiffness),
                 robust_max = element::lambda_max(robust.stiffness);
    std::cout << "[          ] lambda_max(K') / limit: plain clamp " << plain_max / limit << ", robust "
              << robust_max / limit << "\n";
    EXPECT_GT(plain_max, 10 * limit);  // the loss this overload exists for
    EXPECT_LE(robust_max, limit * (1 + 1e-9));
    EXPECT_EQ((robust.stiffness - robust.stiffness.transpose()).norm(), 0.0);
    // rigid motions: translations and rotations about the centroid give no force
    const element::Vec3 c = x.rowwise().mean();
    for (int a = 0; a < 6; ++a) {
        element::Vec12 r = element::Vec12::Zero();
        for (int i = 0; i < 4; ++i) {
            if (a < 3)
                r(3 * i + a) = 1;
            else
                r.segment<3>(3 * i) = element::Vec3::Unit(a - 3).cross(x.col(i) - c);
        }
        EXPECT_LE((robust.stiffness * r).norm(), 1e-9 * limit * r.norm()) << "rigid mode " << a;
    }
    // an ordinary element and limit: the overload is the plain filter, bit for bit
    const std::array<P, 4> tet = {P{0, 0, 0}, P{1, 0, 0}, P{0, 1, 0}, P{0, 0, 1}};
    const element::Mat12 kt = element::stiffness(corners(tet), m);
    const auto a = element::filter_stiffness(kt, 0.3 * element::lambda_max(kt));
    const auto b = element::filter_stiffness(kt, 0.3 * element::lambda_max(kt), corners(tet));
    EXPECT_FALSE(b.reclamped);
    EXPECT_EQ((a.stiffness - b.stiffness).norm(), 0.0);
}

}  // namespace
