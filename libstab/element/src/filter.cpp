/// Modal filter (paper eq. 10): clamp the element's stiff modes to the limit the step allows.

#include <cmath>
#include <cstdio>

#include <Eigen/Eigenvalues>

#include "stab/core/error.hpp"
#include "stab/element/element.hpp"

namespace stab::element {

Filtered filter_stiffness(const Mat12& k, double lambda_limit) {
    if (!(lambda_limit > 0) || !std::isfinite(lambda_limit)) {
        char msg[160];
        std::snprintf(msg, sizeof msg,
                      "element: filter limit %g N/m must be positive and finite (it is me·(c/Δt)²)",
                      lambda_limit);
        throw Error(msg);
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

}  // namespace stab::element
