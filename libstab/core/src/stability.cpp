// SPDX-License-Identifier: MIT
#include "stab/core/stability.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace stab {
namespace {

// Spectral radius of one step of the scheme for the mode ẍ = −s²x − d ẋ with h = 1.
double amplification(Integrator integ, double s, double d) {
    auto step = [&](double x, double v, double& xo, double& vo) {
        if (integ == Integrator::symplectic_euler) {
            vo = v + (-s * s * x - d * v);
            xo = x + vo;
        } else if (integ == Integrator::fourth_order) {
            // Damping by the exact decay e^(−d/2) before and after; the kicks use the modified
            // acceleration â = −s²(1 − s²/12) x, damping left out (as the runtime does).
            const double decay = std::exp(-0.5 * d), k = s * s * (1.0 - s * s / 12.0);
            const double vh = decay * v + 0.5 * (-k * x);
            xo = x + vh;
            vo = decay * (vh + 0.5 * (-k * xo));
        } else {
            const double vh = v + 0.5 * (-s * s * x - d * v);
            xo = x + vh;
            vo = vh + 0.5 * (-s * s * xo - d * vh);
        }
    };
    double a, c, b, e;
    step(1, 0, a, c);  // column for x = 1: (x', v') = (a, c)
    step(0, 1, b, e);  // column for v = 1: (b, e)
    const double tr = a + e, det = a * e - b * c;
    const double disc = 0.25 * tr * tr - det;
    if (disc >= 0) {
        const double r = std::sqrt(disc);
        return std::max(std::abs(0.5 * tr + r), std::abs(0.5 * tr - r));
    }
    return std::sqrt(std::max(det, 0.0));
}

}  // namespace

double stability_radius(Integrator integrator, double damping, double dt) noexcept {
    // Implicit Euler's amplification 1/|1 + iωΔt + …| is below 1 at every ωΔt (A-stable).
    if (integrator == Integrator::backward_euler)
        return std::numeric_limits<double>::infinity();
    const double d = damping * dt;
    auto stable = [&](double s) { return amplification(integrator, s, d) <= 1.0 + 1e-12; };
    if (!(d >= 0) || !stable(1e-6))
        return 0;
    double lo = 0, hi = 0;
    for (double s = 1e-3; s <= 4.0; s += 1e-3) {
        if (!stable(s)) {
            hi = s;
            break;
        }
        lo = s;
    }
    if (hi == 0)
        return lo;
    for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        (stable(mid) ? lo : hi) = mid;
    }
    return lo;
}

double certified_omega2(const Model& model) noexcept {
    if (model.info.selection == FilterSelection::certified)
        return model.info.certified_lambda;
    double bound = 0;
    std::size_t next = 0;  // `filtered` is ascending
    for (std::size_t e = 0; e < model.omega2.size(); ++e) {
        if (next < model.filtered.size() && static_cast<std::size_t>(model.filtered[next]) == e) {
            ++next;
            continue;
        }
        bound = std::max(bound, model.omega2[e]);
    }
    if (!model.filtered.empty())
        bound = std::max(bound, model.info.omega2_limit);
    return bound;
}

bool step_is_stable(Integrator integrator, double damping, double omega2, double dt) noexcept {
    return std::sqrt(omega2) * dt <= stability_radius(integrator, damping, dt);
}

double largest_stable_dt(Integrator integrator, double damping, double omega2, double safety) noexcept {
    if (integrator == Integrator::backward_euler || !(omega2 > 0))
        return std::numeric_limits<double>::infinity();
    const double omega = std::sqrt(omega2);
    double h = 2.0 / omega;
    for (int i = 0; i < 50; ++i)
        h = safety * stability_radius(integrator, damping, h) / omega;
    return h;
}

}  // namespace stab
