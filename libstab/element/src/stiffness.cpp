// SPDX-License-Identifier: MIT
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

/// One Jacobi rotation in the (p, q) plane of a symmetric 3 × 3 matrix held as scalars: zeroes
/// apq and mixes the two entries (rp, rq) that couple p and q to the third index r.
inline void jacobi_rotate(double& app, double& aqq, double& apq, double& arp, double& arq) {
    if (apq == 0.0)
        return;
    // t = tan φ, the smaller root of t² + 2θt − 1 = 0, θ = cot 2φ.
    const double theta = (aqq - app) / (2.0 * apq);
    const double t = std::copysign(1.0, theta) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
    const double c = 1.0 / std::sqrt(t * t + 1.0), sn = t * c;
    app -= t * apq;
    aqq += t * apq;
    apq = 0.0;
    const double rp = arp, rq = arq;
    arp = c * rp - sn * rq;
    arq = sn * rp + c * rq;
}

/// Eigenvalues of a symmetric 3 × 3 matrix by cyclic Jacobi rotations, unsorted. Accurate to
/// rounding (relative to the largest, and better for graded positive definite matrices such as
/// a sliver's S), where Eigen's closed form (computeDirect) loses ~1e-8 on nearly repeated
/// eigenvalues. Two or three sweeps of three rotations, on scalars kept in registers.
Vec3 jacobi_eigenvalues(const Mat3& m) {
    double a00 = m(0, 0), a11 = m(1, 1), a22 = m(2, 2);
    double a01 = m(0, 1), a02 = m(0, 2), a12 = m(1, 2);
    for (int sweep = 0; sweep < 8; ++sweep) {
        const double off = a01 * a01 + a02 * a02 + a12 * a12;
        const double diag = a00 * a00 + a11 * a11 + a22 * a22;
        // Each diagonal entry is within |off| of an eigenvalue (Weyl), and within |off|²/gap when
        // the diagonal entries are separated by gap > 2|off|: stop once either bound is at the
        // rounding level of the matrix (1e-16 of its norm).
        if (!(off > 1e-32 * diag))
            break;
        const double gap = std::min({std::abs(a00 - a11), std::abs(a00 - a22), std::abs(a11 - a22)});
        if (gap * gap > 4.0 * off && off < 1e-16 * gap * std::sqrt(diag))
            break;
        jacobi_rotate(a00, a11, a01, a02, a12);  // (0,1); third index 2
        jacobi_rotate(a00, a22, a02, a01, a12);  // (0,2); third index 1
        jacobi_rotate(a11, a22, a12, a01, a02);  // (1,2); third index 0
    }
    return {a00, a11, a22};
}

}  // namespace

Eigen::Matrix<double, 6, 6> elasticity_matrix(const Material& material) {
    const auto [l, mu] = lame(material);
    Eigen::Matrix<double, 6, 6> d = Eigen::Matrix<double, 6, 6>::Zero();
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j)
            d(i, j) = l;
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
    if (!(std::abs(det) > 0) || !std::isfinite(det)) {
        char msg[200];
        std::snprintf(msg, sizeof msg,
                      "element: degenerate tetrahedron (volume %.3g m³): shape gradients are "
                      "undefined; remove or repair the element",
                      det / 6.0);
        throw Exception(msg);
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
            if (i == j)
                b = 0.5 * (b + b.transpose()).eval();  // rounding order differs across the diagonal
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
    return stiffness_lambda_max(x, material) / corner_mass(std::abs(signed_volume(x)), material.density);
}

}  // namespace stab::element
