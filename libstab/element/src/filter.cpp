// SPDX-License-Identifier: MIT
/// Modal filter (paper eq. 10): clamp the element's stiff modes to the limit the step allows.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include "stab/core/error.hpp"
#include "stab/element/element.hpp"

namespace stab::element {

Filtered filter_stiffness(const Mat12& k, double lambda_limit) {
    if (!(lambda_limit > 0) || !std::isfinite(lambda_limit)) {
        char msg[160];
        std::snprintf(msg, sizeof msg,
                      "element: filter limit %g N/m must be positive and finite (it is me·(c/Δt)²)",
                      lambda_limit);
        throw Exception(msg);
    }
    Eigen::SelfAdjointEigenSolver<Mat12> es(k, Eigen::ComputeEigenvectors);
    Filtered f;
    f.eigenvalues = es.eigenvalues();
    f.eigenvectors = es.eigenvectors();

    // K' = Φ Λ' Φᵀ written as K − Σclamped (λi − limit) φi φiᵀ: the same matrix, but every
    // unclamped eigenpair (the rigid modes included) keeps Ke's own rounding instead of picking
    // up reconstruction error of size ε·λmax, and an unfiltered element returns a symmetric Ke
    // bit for bit.
    f.stiffness = k;
    // The six smallest are the rigid modes of a Ke: zero up to rounding, and never clamped, even
    // for a limit below the rounding noise.
    for (int i = 11; i >= 6 && f.eigenvalues(i) > lambda_limit; --i) {
        const auto phi = f.eigenvectors.col(i);
        f.stiffness.noalias() -= (f.eigenvalues(i) - lambda_limit) * (phi * phi.transpose());
        ++f.clamped_modes;
    }
    f.stiffness = 0.5 * (f.stiffness + f.stiffness.transpose()).eval();
    return f;
}

Filtered filter_stiffness(const Mat12& k, double lambda_limit, const Corners& rest) {
    Filtered f = filter_stiffness(k, lambda_limit);
    // The clamp leaves rounding of size ε·λmax(Ke) in every direction of K' (the subtracted
    // stiff part is that large). Where it is not small against the limit, the retained modes
    // are rounding noise and can stand far above the limit: a 10⁻¹² L³ sliver filtered at a
    // step 10¹⁰ times its own has λmax(Ke) ≈ 10²¹ × limit, so noise of ~10⁵ × limit. Then the
    // exact rigid motions of the rest shape are projected out and the spectrum clamped again,
    // on a K' now small enough for its own rounding to be negligible.
    const double noise = 64 * std::numeric_limits<double>::epsilon() * std::abs(f.eigenvalues(11));
    if (!(noise > 1e-3 * lambda_limit))
        return f;  // the usual case: bit for bit the plain filter
    f.reclamped = true;

    const Vec3 c = rest.rowwise().mean();
    Eigen::Matrix<double, 12, 6> r = Eigen::Matrix<double, 12, 6>::Zero();
    for (int i = 0; i < 4; ++i) {
        r.block<3, 3>(3 * i, 0).setIdentity();
        const Vec3 p = rest.col(i) - c;
        for (int a = 0; a < 3; ++a)
            r.block<3, 1>(3 * i, 3 + a) = Vec3::Unit(a).cross(p);
    }
    const Eigen::HouseholderQR<Eigen::Matrix<double, 12, 6>> qr(r);
    const Eigen::Matrix<double, 12, 6> q = qr.householderQ() * Eigen::Matrix<double, 12, 6>::Identity();
    const Mat12 projector = Mat12::Identity() - q * q.transpose();

    const Mat12 kp = projector * f.stiffness * projector;
    Eigen::SelfAdjointEigenSolver<Mat12> es(0.5 * (kp + kp.transpose()), Eigen::ComputeEigenvectors);
    Mat12 clamped = Mat12::Zero();
    for (int i = 6; i < 12; ++i) {  // the six smallest are the projected-out rigid motions
        const double lambda = std::min(std::max(es.eigenvalues()(i), 0.0), lambda_limit);
        const auto phi = es.eigenvectors().col(i);
        clamped.noalias() += lambda * (phi * phi.transpose());
    }
    f.stiffness = projector * clamped * projector;
    f.stiffness = 0.5 * (f.stiffness + f.stiffness.transpose()).eval();
    return f;
}

}  // namespace stab::element
