// SPDX-License-Identifier: MIT
/// Constraint functions of the fast projection (paper eqs. 11, 12) with analytic gradients.

#include "stab/element/element.hpp"

namespace stab::element {

double edge_constraint(const Vec3& x, const Vec3& y, double l0_squared, Vec3* dx, Vec3* dy) {
    const Vec3 d = y - x;
    if (dx)
        *dx = -2.0 * d;
    if (dy)
        *dy = 2.0 * d;
    return d.squaredNorm() - l0_squared;
}

double height_constraint(const Vec3& x, const Vec3& y, const Vec3& z, const Vec3& w, double h0_squared,
                         std::array<Vec3, 4>* grad) {
    // a = y−x, b = z−x, c = w−x, n = a×b, s = n·c, q = |n|²; C = s²/q − h0².
    const Vec3 a = y - x, b = z - x, c = w - x;
    const Vec3 n = a.cross(b);
    const double q = n.squaredNorm();
    if (!(q > 0)) {
        // Collapsed base: the height is undefined; report it as zero with no direction to move.
        if (grad)
            grad->fill(Vec3::Zero());
        return -h0_squared;
    }
    const double s = n.dot(c);
    if (grad) {
        // ∂s/∂a = b×c, ∂s/∂b = c×a, ∂s/∂c = n; ∂q/∂a = 2 b×n, ∂q/∂b = 2 n×a.
        const double u = 2.0 * s / q, v = 2.0 * s * s / (q * q);
        const Vec3 ga = u * b.cross(c) - v * b.cross(n);
        const Vec3 gb = u * c.cross(a) - v * n.cross(a);
        const Vec3 gc = u * n;
        (*grad)[0] = -(ga + gb + gc);
        (*grad)[1] = ga;
        (*grad)[2] = gb;
        (*grad)[3] = gc;
    }
    return s * s / q - h0_squared;
}

double volume_constraint(const Vec3& x0, const Vec3& x1, const Vec3& x2, const Vec3& x3, double six_v0,
                         std::array<Vec3, 4>* grad) {
    const Vec3 a = x1 - x0, b = x2 - x0, c = x3 - x0;
    const Vec3 bc = b.cross(c);
    if (grad) {
        const Vec3 ca = c.cross(a), ab = a.cross(b);
        (*grad)[0] = -(bc + ca + ab);
        (*grad)[1] = bc;
        (*grad)[2] = ca;
        (*grad)[3] = ab;
    }
    return a.dot(bc) - six_v0;
}

}  // namespace stab::element
