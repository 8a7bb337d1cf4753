// SPDX-License-Identifier: MIT
#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "stab/core/error.hpp"
#include "tet_shapes.hpp"

using namespace stab::element;
using namespace stab::element::testing;
using stab::Material;

namespace {

Material material(double nu) { return Material{2.0e5, nu, 1100.0}; }

/// Ve εᵀ D ε without D: twice the strain energy λ/2 tr(ε)² + μ ε:ε.
double energy_twice(const Mat3& eps, double volume, const Material& m) {
    const double e = m.young_modulus, nu = m.poisson_ratio;
    const double l = e * nu / ((1 + nu) * (1 - 2 * nu)), mu = e / (2 * (1 + nu));
    return volume * (l * eps.trace() * eps.trace() + 2 * mu * eps.cwiseProduct(eps).sum());
}

Mat3 random_symmetric(std::mt19937& rng) {
    std::uniform_real_distribution<double> u(-1e-2, 1e-2);
    Mat3 a;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            a(i, j) = u(rng);
    return 0.5 * (a + a.transpose());
}

}  // namespace

TEST(Stiffness, ElasticityMatrixVoigtOrder) {
    const Material m = material(0.3);
    const auto d = elasticity_matrix(m);
    const double mu = m.young_modulus / (2 * (1 + m.poisson_ratio));
    // Pure shear γyz = 1 gives σyz = μ (Voigt slot 3 = yz, engineering strain).
    for (int i = 3; i < 6; ++i)
        EXPECT_NEAR(d(i, i), mu, 1e-9 * mu);
    // Uniaxial stress: the compliance D⁻¹ has 1/E on the diagonal and −ν/E off it.
    const Eigen::Matrix<double, 6, 6> c = d.inverse();
    EXPECT_NEAR(c(0, 0) * m.young_modulus, 1.0, 1e-12);
    EXPECT_NEAR(-c(0, 1) * m.young_modulus, m.poisson_ratio, 1e-12);
    EXPECT_NEAR(c(3, 3) * mu, 1.0, 1e-12);
}

TEST(Stiffness, ShapeGradientsInterpolateCorners) {
    std::mt19937 rng(3);
    for (int trial = 0; trial < 20; ++trial) {
        const Corners x = random_similarity(jittered_regular(rng), rng);
        const auto g = shape_gradients(x);
        // Ni(xj) − Ni(x0) = ∇Ni·(xj − x0) = δij − δi0.
        for (int i = 0; i < 4; ++i)
            for (int j = 1; j < 4; ++j) {
                const double expect = (i == j ? 1.0 : 0.0) - (i == 0 ? 1.0 : 0.0);
                EXPECT_NEAR(g.row(i).dot(x.col(j) - x.col(0)), expect, 1e-10);
            }
        EXPECT_LT(g.colwise().sum().norm(), 1e-10 * g.norm());
    }
}

TEST(Stiffness, EqualsVoigtProduct) {
    // Ke against Ve Beᵀ D Be built here from the Voigt definition (xx, yy, zz, yz, xz, xy with
    // engineering shear γ = 2ε).
    std::mt19937 rng(4);
    for (double nu : {-0.2, 0.0, 0.3, 0.45}) {
        for (int trial = 0; trial < 10; ++trial) {
            const Corners x = random_similarity(jittered_regular(rng, 0.3), rng);
            const auto g = shape_gradients(x);
            Eigen::Matrix<double, 6, 12> b = Eigen::Matrix<double, 6, 12>::Zero();
            for (int i = 0; i < 4; ++i) {
                const double gx = g(i, 0), gy = g(i, 1), gz = g(i, 2);
                b(0, 3 * i) = gx;
                b(1, 3 * i + 1) = gy;
                b(2, 3 * i + 2) = gz;
                b(3, 3 * i + 1) = gz, b(3, 3 * i + 2) = gy;
                b(4, 3 * i) = gz, b(4, 3 * i + 2) = gx;
                b(5, 3 * i) = gy, b(5, 3 * i + 1) = gx;
            }
            const Mat12 expect =
                std::abs(signed_volume(x)) * b.transpose() * elasticity_matrix(material(nu)) * b;
            EXPECT_LT((stiffness(x, material(nu)) - expect).norm(), 1e-12 * expect.norm());
        }
    }
}

TEST(Stiffness, SymmetricPsdWithSixRigidModes) {
    std::mt19937 rng(5);
    for (double nu : {-0.3, 0.0, 0.3, 0.45}) {
        for (int trial = 0; trial < 25; ++trial) {
            const Corners x = random_similarity(jittered_regular(rng), rng);
            const Mat12 k = stiffness(x, material(nu));
            EXPECT_EQ((k - k.transpose()).norm(), 0.0);
            Eigen::SelfAdjointEigenSolver<Mat12> es(k);
            const Vec12 ev = es.eigenvalues();
            const double top = ev(11);
            for (int i = 0; i < 6; ++i)
                EXPECT_LT(std::abs(ev(i)), 1e-10 * top) << "nu " << nu;
            EXPECT_GT(ev(6), 1e-3 * top) << "nu " << nu;  // a jittered regular tet is well conditioned
        }
    }
}

TEST(Stiffness, UniformStrainEnergy) {
    std::mt19937 rng(9);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (double nu : {0.0, 0.25, 0.49}) {
        const Material m = material(nu);
        for (int trial = 0; trial < 20; ++trial) {
            const Corners x = random_similarity(jittered_regular(rng, 0.3), rng);
            const Mat3 eps = random_symmetric(rng);
            Mat3 w;  // infinitesimal rotation and a translation carry no energy
            const Vec3 om(u(rng), u(rng), u(rng)), t(u(rng), u(rng), u(rng));
            w << 0, -om.z(), om.y(), om.z(), 0, -om.x(), -om.y(), om.x(), 0;
            // Rigid parts of the tet's own size, so that rounding of Ke·(rigid) stays below the
            // check.
            const Vec3 c = x.rowwise().mean();
            const double size = (x.col(1) - x.col(0)).norm();
            Vec12 disp;
            for (int i = 0; i < 4; ++i)
                disp.segment<3>(3 * i) = eps * x.col(i) + 1e-2 * (w * (x.col(i) - c) + size * t);
            const double v = std::abs(signed_volume(x));
            Eigen::Matrix<double, 6, 1> voigt;
            voigt << eps(0, 0), eps(1, 1), eps(2, 2), 2 * eps(1, 2), 2 * eps(0, 2), 2 * eps(0, 1);
            const double ute = disp.dot(stiffness(x, m) * disp);
            const double expect = v * voigt.dot(elasticity_matrix(m) * voigt);
            EXPECT_NEAR(ute, expect, 1e-8 * expect);
            EXPECT_NEAR(ute, energy_twice(eps, v, m), 1e-8 * expect);
        }
    }
}

TEST(Stiffness, InvertedTetUsesItsVolumeMagnitude) {
    Corners x = regular_tet(1.0);
    const Mat12 k = stiffness(x, material(0.3));
    // Mirroring the tet gives a mirrored Ke with the same spectrum, not a negative one.
    Corners y = x;
    y.row(0) *= -1.0;
    EXPECT_LT(signed_volume(y), 0);
    EXPECT_NEAR(lambda_max(stiffness(y, material(0.3))), lambda_max(k), 1e-10 * lambda_max(k));
}

TEST(Stiffness, DegenerateTetThrows) {
    const Corners flat = corners({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0)});
    EXPECT_THROW(stiffness(flat, material(0.3)), stab::Exception);
    EXPECT_THROW(stiffness_lambda_max(flat, material(0.3)), stab::Exception);
}

// Regular tet with edge a (derivation in docs/shape-classes.md, "Modal bound of a regular tet"):
// by symmetry S = Σ ∇Ni ∇Niᵀ = (tr S / 3) I with tr S = Σ 1/hi² = 4·3/(2a²), so S = (2/a²) I;
// the non-zero spectrum of Ke is Ve (2/a²){3λ+2μ, 2μ (×5)}, and with me = ρ Ve / 4
//   ω²max = 8 (3λ + 2μ) / (ρ a²) = 8 E / ((1 − 2ν) ρ a²)   for ν ≥ 0,
//   ω²max = 16 μ / (ρ a²)        = 8 E / ((1 + ν) ρ a²)    for ν < 0.
TEST(Stiffness, RegularTetOmegaClosedForm) {
    std::mt19937 rng(13);
    for (double nu : {-0.4, -0.1, 0.0, 0.2, 0.3, 0.45}) {
        for (double a : {1e-3, 0.37, 1.0, 12.0}) {
            const Material m = material(nu);
            const Corners x = random_similarity(regular_tet(a), rng);  // rotated, shifted, rescaled
            const double edge = (x.col(1) - x.col(0)).norm();
            const double me = corner_mass(std::abs(signed_volume(x)), m.density);
            const double expect = 8.0 * m.young_modulus / (m.density * edge * edge) *
                                  std::max(1.0 / (1.0 - 2.0 * nu), 1.0 / (1.0 + nu));
            EXPECT_NEAR(omega2_bound(stiffness(x, m), me), expect, 1e-9 * expect) << nu << " " << a;
            EXPECT_NEAR(stiffness_lambda_max(x, m) / me, expect, 1e-9 * expect) << nu << " " << a;
            EXPECT_NEAR(omega2_bound(x, m), expect, 1e-9 * expect) << nu << " " << a;
            // The rest of the non-zero spectrum is the 5-fold 2μ value (6-fold at ν = 0, where
            // 3λ + 2μ = 2μ).
            Eigen::SelfAdjointEigenSolver<Mat12> es(stiffness(x, m), Eigen::EigenvaluesOnly);
            const double mu = m.young_modulus / (2 * (1 + nu));
            const double shear = 16.0 * mu / (m.density * edge * edge) * me;
            int shear_count = 0;
            for (int i = 6; i < 12; ++i)
                shear_count += std::abs(es.eigenvalues()(i) - shear) < 1e-9 * shear;
            EXPECT_EQ(shear_count, nu == 0.0 ? 6 : 5);
        }
    }
}

TEST(Stiffness, OmegaScalesAsEOverRhoASquared) {
    std::mt19937 rng(17);
    const Corners x = jittered_regular(rng, 0.3);
    const Material m = material(0.3);
    const double base = omega2_bound(stiffness(x, m), corner_mass(std::abs(signed_volume(x)), m.density));
    for (double s : {1e-3, 0.5, 7.0, 1e3}) {
        Material m2 = m;
        m2.young_modulus *= 3.0;
        m2.density *= 0.25;
        const Corners y = s * x;
        const double w2 = omega2_bound(stiffness(y, m2), corner_mass(std::abs(signed_volume(y)), m2.density));
        EXPECT_NEAR(w2, base * 12.0 / (s * s), 1e-10 * base * 12.0 / (s * s));
    }
}

TEST(Stiffness, FastLambdaMaxMatchesDenseSolver) {
    std::mt19937 rng(19);
    const Corners shapes[] = {needle(), wedge(), spindle(), sliver(), cap(), regular_tet()};
    for (double nu : {-0.3, 0.0, 0.3, 0.49}) {
        for (const Corners& s : shapes) {
            for (int trial = 0; trial < 10; ++trial) {
                const Corners x = random_similarity(s, rng);
                const double dense = lambda_max(stiffness(x, material(nu)));
                EXPECT_NEAR(stiffness_lambda_max(x, material(nu)), dense, 1e-10 * dense);
            }
        }
        for (int trial = 0; trial < 50; ++trial) {
            const Corners x = random_similarity(jittered_regular(rng, 0.5), rng);
            const double dense = lambda_max(stiffness(x, material(nu)));
            EXPECT_NEAR(stiffness_lambda_max(x, material(nu)), dense, 1e-10 * dense);
        }
    }
    // Extreme slivers: lifts down to 1e-6 of the edge.
    for (double h : {1e-2, 1e-4, 1e-6}) {
        const Corners x =
            random_similarity(corners({Vec3(1, 0, h), Vec3(0, 1, -h), Vec3(-1, 0, h), Vec3(0, -1, -h)}), rng);
        const double dense = lambda_max(stiffness(x, material(0.3)));
        EXPECT_NEAR(stiffness_lambda_max(x, material(0.3)), dense, 1e-9 * dense) << h;
    }
}
