// SPDX-License-Identifier: MIT
/// Rotation extraction of Müller, Bender, Chentanez, Macklin (2016): maximise tr(Rᵀ F) over
/// rotations by repeated small rotations along the torque Σ ri × fi, warm-started from the last
/// step's rotation. It needs no SVD or polar decomposition, so it never fails on a flat or
/// inverted F. Two additions: a Newton step near the maximum (quadratic instead of linear
/// convergence), and a second-order check, before and after the ascent, that jumps off the
/// saddle points a cold start can sit on.

#include <cmath>
#include <numbers>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "stab/element/element.hpp"

namespace stab::element {
namespace {

/// Ascent iterations on f(R) = tr(Rᵀ F) from q, each taken from `budget`. With A = F Rᵀ the
/// gradient of f along a world rotation exp([θ]) R is the torque τ = Σ ri × fi and the Hessian
/// is −(tr A·I − sym A). Müller et al. step by θ = τ / |tr A| (the Hessian with sym A dropped):
/// linear convergence, at a rate near max(si)/Σsi for stretches si. Where tr A·I − sym A is safely
/// positive definite, i.e. near the maximum, the full Newton step θ = (tr A·I − sym A)⁻¹ τ is taken
/// instead, which converges quadratically: a warm start needs one or two iterations.
void ascent_iterations(const Mat3& f, Eigen::Quaterniond& q, int& budget, double scale) {
    while (budget > 0) {
        --budget;
        const Mat3 r = q.toRotationMatrix();
        const Vec3 torque = r.col(0).cross(f.col(0)) + r.col(1).cross(f.col(1)) + r.col(2).cross(f.col(2));
        const Mat3 a = f * r.transpose();
        const double tr = a.trace();
        Vec3 omega = torque / (std::abs(tr) + 1e-9 * scale);
        if (tr > 0) {
            Mat3 h = -0.5 * (a + a.transpose());
            h.diagonal().array() += tr;
            const Eigen::LLT<Mat3> llt(h);
            const bool safe =
                llt.info() == Eigen::Success && llt.matrixLLT().diagonal().minCoeff() > 1e-4 * std::sqrt(tr);
            if (safe) {
                const Vec3 newton = llt.solve(torque);
                if (newton.norm() < 0.5)
                    omega = newton;  // trust region: Newton only near the top
            }
        }
        const double angle = omega.norm();
        if (!(angle > 1e-15))
            break;
        q = Eigen::Quaterniond(Eigen::AngleAxisd(angle, omega / angle)) * q;
        q.normalize();
        if (angle < 1e-13)
            break;  // converged: the next step would be below rounding
    }
}

/// At a stationary point S = Rᵀ F is symmetric; it is the maximum of tr(Rᵀ F) exactly when
/// tr(S)·I − S is positive semi-definite (the second variation along every rotation axis).
bool is_maximum(const Mat3& s_raw, double scale) {
    const Mat3 s = 0.5 * (s_raw + s_raw.transpose());
    Mat3 m = -s;
    m.diagonal().array() += s.trace();
    const double tol = 1e-10 * scale;
    for (int i = 0; i < 3; ++i)
        if (m(i, i) < -tol)
            return false;
    for (int i = 0; i < 3; ++i)
        for (int j = i + 1; j < 3; ++j)
            if (m(i, i) * m(j, j) - m(i, j) * m(i, j) < -tol * tol)
                return false;
    return m.determinant() >= -tol * tol * tol;
}

}  // namespace

void extract_rotation(const Mat3& f, Eigen::Quaterniond& q, int max_iterations) {
    const double qn = q.norm();
    if (!(qn > 0) || !std::isfinite(qn))
        q = Eigen::Quaterniond::Identity();
    else
        q.coeffs() /= qn;
    if (!f.allFinite())
        return;  // nothing to extract; keep the last rotation
    const double scale = f.norm();
    if (!(scale > 0))
        return;

    // A start on the far side (a cold start, or F a half-turn away from q) can sit on or near a
    // saddle, where the torque vanishes or the ascent crawls. There tr(S)·I − S, S = sym(Rᵀ F),
    // is not positive semi-definite; the half-turn about the eigenvector of S's largest
    // eigenvalue λk then raises tr(Rᵀ F) from tr S to 2λk − tr S. Checked before and after the
    // ascent; a warm start passes the check at once.
    int budget = max_iterations;  // ascent iterations over all passes
    for (int pass = 0; pass < 3; ++pass) {
        const Mat3 r = q.toRotationMatrix();
        const Mat3 s = r.transpose() * f;
        if (!is_maximum(s, scale)) {
            const Eigen::SelfAdjointEigenSolver<Mat3> es(0.5 * (s + s.transpose()));
            q = q * Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi, es.eigenvectors().col(2)));
            q.normalize();
        } else if (pass > 0) {
            break;
        }
        ascent_iterations(f, q, budget, scale);
    }
}

}  // namespace stab::element
