// SPDX-License-Identifier: MIT
#pragma once
// A matrix-free conjugate gradient with a diagonal (Jacobi) preconditioner, shared by the solves
// whose matrix is SPD and only available as a product: selective mass scaling's M + Λ and
// backward Euler's M(1 + αΔt) + Δt²K_rot.
//
// Convergence is measured in the preconditioner's inverse norm, |r|_{D⁻¹} ≤ tolerance ·
// |b|_{D⁻¹}: with D ≈ M that is the residual's kinetic-energy-like norm, independent of units.
// The true residual b − A x is recomputed at the end, so a stagnated iteration is never
// reported as converged.

#include <cmath>
#include <cstddef>
#include <span>
#include <vector>

namespace stab::runtime::detail {

struct PcgResult {
    int iterations = 0;
    bool converged = false;
};

/// Solves A x = b from the start x (warm start). `apply(p, q)` writes q = A p (both of b's
/// size); `inv_diag` is D⁻¹ (> 0 where the unknown is free, 0 where it is held at 0: those
/// entries of b and x must be 0 and stay 0). `work` is scratch (resized here).
template <class Apply>
PcgResult pcg(Apply&& apply, std::span<const double> inv_diag, std::span<const double> b, std::span<double> x,
              double tolerance, int max_iterations, std::vector<double>& work) {
    const std::size_t n = b.size();
    work.resize(4 * n);
    double* r = work.data();
    double* z = r + n;
    double* p = z + n;
    double* q = p + n;
    double bnorm = 0;
    for (std::size_t i = 0; i < n; ++i)
        bnorm += b[i] * b[i] * inv_diag[i];
    PcgResult res;
    if (!(bnorm > 0)) {
        for (std::size_t i = 0; i < n; ++i)
            x[i] = 0;
        res.converged = std::isfinite(bnorm);
        return res;
    }
    const double goal = tolerance * tolerance * bnorm;
    auto residual = [&] {
        apply(x.data(), q);
        double rr = 0;
        for (std::size_t i = 0; i < n; ++i) {
            r[i] = inv_diag[i] > 0 ? b[i] - q[i] : 0.0;
            rr += r[i] * r[i] * inv_diag[i];
        }
        return rr;
    };
    double rr = residual();
    if (rr <= goal) {
        res.converged = true;
        return res;
    }
    double rz = 0;
    for (std::size_t i = 0; i < n; ++i) {
        z[i] = inv_diag[i] * r[i];
        p[i] = z[i];
        rz += r[i] * z[i];
    }
    while (res.iterations < max_iterations) {
        apply(p, q);
        double pq = 0;
        for (std::size_t i = 0; i < n; ++i)
            pq += inv_diag[i] > 0 ? p[i] * q[i] : 0.0;
        if (!(pq > 0))
            break;  // not SPD on this direction, or a non-finite value
        const double a = rz / pq;
        double rz_new = 0;
        rr = 0;
        for (std::size_t i = 0; i < n; ++i) {
            if (!(inv_diag[i] > 0))
                continue;
            x[i] += a * p[i];
            r[i] -= a * q[i];
            z[i] = inv_diag[i] * r[i];
            rz_new += r[i] * z[i];
            rr += r[i] * z[i];
        }
        ++res.iterations;
        if (rr <= goal)
            break;
        const double beta = rz_new / rz;
        rz = rz_new;
        for (std::size_t i = 0; i < n; ++i)
            p[i] = z[i] + beta * p[i];
    }
    rr = residual();  // the true residual decides
    res.converged = rr <= 4 * goal && std::isfinite(rr);
    return res;
}

}  // namespace stab::runtime::detail
