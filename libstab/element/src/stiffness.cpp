/// Linear elasticity of one tet: D, shape-function gradients, Ke, and its largest eigenvalue.

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Eigenvalues>

#include "stab/core/error.hpp"
#include "stab/element/element.hpp"

namespace stab::element {
namespace {

struct Lame {
    double lambda;
    double mu;
};

Lame lame(const Material& m) {
    const double e = m.young_modulus, nu = m.poisson_ratio;
    return {e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu))};
}

/// Eigenvalues of a symmetric 3 × 3 matrix by cyclic Jacobi rotations, unsorted. Accurate to
/// rounding (relative to the largest, and better for graded positive definite matrices such as
/// a sliver's S), where Eigen's closed form (computeDirect) loses ~1e-8 on nearly repeated
/// eigenvalues; about as fast as the closed form and 3× faster than Eigen's iterative solver.
Vec3 jacobi_eigenvalues(Mat3 a) {
    for (int sweep = 0; sweep < 8; ++sweep) {
        const double off = a(0, 1) * a(0, 1) + a(0, 2) * a(0, 2) + a(1, 2) * a(1, 2);
        const double diag = a(0, 0) * a(0, 0) + a(1, 1) * a(1, 1) + a(2, 2) * a(2, 2);
        // Weyl: each diagonal entry is within |off-diagonal| of an eigenvalue, so an off-diagonal
        // below 1e-16 of the diagonal leaves only rounding.
        if (!(off > 1e-32 * diag)) break;
        for (int p = 0; p < 2; ++p) {
            for (int q = p + 1; q < 3; ++q) {
                const double apq = a(p, q);
                if (std::abs(apq) <= 1e-18 * (std::abs(a(p, p)) + std::abs(a(q, q)))) continue;
                // Rotation that zeroes a(p,q): t = tan φ, the smaller root of t² + 2θt − 1 = 0.
                const double theta = (a(q, q) - a(p, p)) / (2.0 * apq);
                const double t = (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
                const double c = 1.0 / std::sqrt(t * t + 1.0), sn = t * c;
                const int r = 3 - p - q;  // the third index
                const double arp = a(r, p), arq = a(r, q);
                a(p, p) -= t * apq;
                a(q, q) += t * apq;
                a(p, q) = a(q, p) = 0.0;
                a(r, p) = a(p, r) = c * arp - sn * arq;
                a(r, q) = a(q, r) = sn * arp + c * arq;
            }
        }
    }
    return a.diagonal();
}

}  // namespace

Eigen::Matrix<double, 6, 6> elasticity_matrix(const Material& material) {
    const auto [l, mu] = lame(material);
    Eigen::Matrix<double, 6, 6> d = Eigen::Matrix<double, 6, 6>::Zero();
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) d(i, j) = l;
        d(i, i) = l + 2.0 * mu;
        d(3 + i, 3 + i) = mu;  // engineering shear strain: σyz = μ γyz
    }
    return d;
}

Eigen::Matrix<double, 4, 3> shape_gradients(const Corners& x) {
    // X = [a b c] (edges from corner 0); the rows of X⁻¹ are (b×c, c×a, a×b) / det X.
    const Vec3 a = x.col(1) - x.col(0);
    const Vec3 b = x.col(2) - x.col(0);
    const Vec3 c = x.col(3) - x.col(0);
    const Vec3 bc = b.cross(c), ca = c.cross(a), ab = a.cross(b);
    const double det = a.dot(bc);
    if (!(std::abs(det) > 0) || !std::isfinite(det))
    {
        char msg[200];
        std::snprintf(msg, sizeof msg,
                      "element: degenerate tetrahedron (volume %.3g m³): shape gradients are "
                      "undefined; remove or repair the element", det / 6.0);
        throw Error(msg);
    }
    Eigen::Matrix<double, 4, 3> g;
    g.row(1) = bc.transpose() / det;
    g.row(2) = ca.transpose() / det;
    g.row(3) = ab.transpose() / det;
    g.row(0) = -(g.row(1) + g.row(2) + g.row(3));
    return g;
}

Mat12 stiffness(const Corners& x, const Material& material) {
    // Ve Beᵀ D Be written block by block: the 3 × 3 block of corners i, j is
    // Ve (λ gi gjᵀ + μ gj giᵀ + μ (gi·gj) I), with gi = ∇Ni. Same matrix as the Voigt product
    // (tests/element/test_stiffness.cpp builds that one), without multiplying Be's zeros.
    const Eigen::Matrix<double, 4, 3> g = shape_gradients(x);
    const double v = std::abs(signed_volume(x));
    const auto [l, mu] = lame(material);
    Mat12 k;
    for (int i = 0; i < 4; ++i) {
        const Vec3 gi = g.row(i).transpose();
        for (int j = i; j < 4; ++j) {
            const Vec3 gj = g.row(j).transpose();
            Mat3 b = (v * l) * (gi * gj.transpose()) + (v * mu) * (gj * gi.transpose());
            b.diagonal().array() += v * mu * gi.dot(gj);
            if (i == j) b = 0.5 * (b + b.transpose()).eval();  // rounding order differs across the diagonal
            k.block<3, 3>(3 * i, 3 * j) = b;
            k.block<3, 3>(3 * j, 3 * i) = b.transpose();  // exactly symmetric
        }
    }
    return k;
}

double lambda_max(const Mat12& k) {
    Eigen::SelfAdjointEigenSolver<Mat12> es(k, Eigen::EigenvaluesOnly);
    return es.eigenvalues()(11);
}

double stiffness_lambda_max(const Corners& x, const Material& material) {
    const Eigen::Matrix<double, 4, 3> g = shape_gradients(x);
    const double v = std::abs(signed_volume(x));
    const auto [l, mu] = lame(material);

    // Be Beᵀ is a linear function of S = Σ ∇Ni ∇Niᵀ; in S's eigenbasis (a rotation, which leaves
    // the spectrum of an isotropic Ke alone) it is diag(s1, s2, s3, s2+s3, s1+s3, s1+s2), and
    // Ke's non-zero spectrum is that of Ve D^½ Be Beᵀ D^½.
    const Mat3 s = g.transpose() * g;
    Vec3 sv = jacobi_eigenvalues(s).cwiseMax(0.0);  // S is PSD: drop rounding below 0
    std::sort(sv.data(), sv.data() + 3);
    const double shear = mu * (sv(1) + sv(2));

    const Vec3 w = sv.cwiseSqrt();
    Mat3 n = l * (w * w.transpose());
    n.diagonal() += 2.0 * mu * sv;
    return v * std::max(shear, jacobi_eigenvalues(n).maxCoeff());
}

double omega2_bound(const Corners& x, const Material& material) {
    return stiffness_lambda_max(x, material) /
           corner_mass(std::abs(signed_volume(x)), material.density);
}

}  // namespace stab::element
