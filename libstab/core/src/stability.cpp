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
    if (integrator == Integrator::backward_euler) return std::numeric_limits<double>::infinity();
    const double d = damping * dt;
    auto stable = [&](double s) { return amplification(integrator, s, d) <= 1.0 + 1e-12; };
    if (!(d >= 0) || !stable(1e-6)) return 0;
    double lo = 0, hi = 0;
    for (double s = 1e-3; s <= 4.0; s += 1e-3) {
        if (!stable(s)) {
            hi = s;
            break;
        }
        lo = s;
    }
    if (hi == 0) return lo;
    for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        (stable(mid) ? lo : hi) = mid;
    }
    return lo;
}

}  // namespace stab
