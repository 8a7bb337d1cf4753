// SPDX-License-Identifier: MIT
#include "stab/element/predicates.hpp"

#include <cmath>
#include <vector>

namespace stab::element {
namespace {

// Error-free transformations (Shewchuk 1997, with FMA for the product's error term).
// An expansion is a vector of doubles in increasing magnitude, non-overlapping, whose exact
// sum is the value; its sign is the sign of its last (largest) non-zero component.
using Expansion = std::vector<double>;

inline void two_sum(double a, double b, double& s, double& e) {
    s = a + b;
    const double bv = s - a;
    const double av = s - bv;
    e = (a - av) + (b - bv);
}

inline void two_product(double a, double b, double& p, double& e) {
    p = a * b;
    e = std::fma(a, b, -p);
}

// h = e + f, zero components eliminated (Shewchuk's expansion_sum, linear-time enough here).
Expansion sum(const Expansion& e, const Expansion& f) {
    Expansion h = e;
    for (double b : f) {
        Expansion g;
        g.reserve(h.size() + 1);
        double q = b;
        for (double a : h) {
            double s, err;
            two_sum(q, a, s, err);
            if (err != 0)
                g.push_back(err);
            q = s;
        }
        if (q != 0)
            g.push_back(q);
        h = std::move(g);
    }
    return h;
}

// h = e · b exactly.
Expansion scale(const Expansion& e, double b) {
    Expansion h;
    for (double a : e) {
        double p, err;
        two_product(a, b, p, err);
        Expansion term;
        if (err != 0)
            term.push_back(err);
        if (p != 0)
            term.push_back(p);
        h = sum(h, term);
    }
    return h;
}

Expansion product(const Expansion& e, const Expansion& f) {
    Expansion h;
    for (double b : f)
        h = sum(h, scale(e, b));
    return h;
}

Expansion difference(double a, double b) {
    double s, err;
    two_sum(a, -b, s, err);
    Expansion h;
    if (err != 0)
        h.push_back(err);
    if (s != 0)
        h.push_back(s);
    return h;
}

Expansion negate(Expansion e) {
    for (double& x : e)
        x = -x;
    return e;
}

int sign(const Expansion& e) {
    for (auto it = e.rbegin(); it != e.rend(); ++it)
        if (*it != 0)
            return *it > 0 ? 1 : -1;
    return 0;
}

constexpr double epsilon = 0x1p-53;  // half an ulp of 1
// Shewchuk's stage-A bounds: |computed − exact| ≤ bound · (sum of the terms' magnitudes).
constexpr double orient3d_bound = (7.0 + 56.0 * epsilon) * epsilon;
constexpr double plane_bound = (5.0 + 64.0 * epsilon) * epsilon;  // 6 roundings, with margin

}  // namespace

int orient3d(const std::array<double, 3>& a, const std::array<double, 3>& b, const std::array<double, 3>& c,
             const std::array<double, 3>& d) noexcept {
    // Filter: det of the rows b−a, c−a, d−a.
    const double bx = b[0] - a[0], by = b[1] - a[1], bz = b[2] - a[2];
    const double cx = c[0] - a[0], cy = c[1] - a[1], cz = c[2] - a[2];
    const double dx = d[0] - a[0], dy = d[1] - a[1], dz = d[2] - a[2];
    const double m1 = cy * dz - cz * dy, m2 = cz * dx - cx * dz, m3 = cx * dy - cy * dx;
    const double det = bx * m1 + by * m2 + bz * m3;
    const double permanent = std::abs(bx) * (std::abs(cy * dz) + std::abs(cz * dy)) +
                             std::abs(by) * (std::abs(cz * dx) + std::abs(cx * dz)) +
                             std::abs(bz) * (std::abs(cx * dy) + std::abs(cy * dx));
    if (std::abs(det) > orient3d_bound * permanent)
        return det > 0 ? 1 : -1;
    // Exact: every difference is a two-component expansion, the determinant a sum of products.
    try {
        const Expansion ex[3] = {difference(b[0], a[0]), difference(b[1], a[1]), difference(b[2], a[2])};
        const Expansion fx[3] = {difference(c[0], a[0]), difference(c[1], a[1]), difference(c[2], a[2])};
        const Expansion gx[3] = {difference(d[0], a[0]), difference(d[1], a[1]), difference(d[2], a[2])};
        auto minor = [&](int i, int j) { return sum(product(fx[i], gx[j]), negate(product(fx[j], gx[i]))); };
        const Expansion r =
            sum(sum(product(ex[0], minor(1, 2)), product(ex[1], minor(2, 0))), product(ex[2], minor(0, 1)));
        return sign(r);
    } catch (...) {
        return det > 0 ? 1 : det < 0 ? -1 : 0;  // out of memory: the filtered value is the best left
    }
}

int plane_side(const std::array<double, 3>& n, double offset, const std::array<double, 3>& x) noexcept {
    const double v = n[0] * x[0] + n[1] * x[1] + n[2] * x[2] - offset;
    const double magnitude =
        std::abs(n[0] * x[0]) + std::abs(n[1] * x[1]) + std::abs(n[2] * x[2]) + std::abs(offset);
    if (std::abs(v) > plane_bound * magnitude)
        return v > 0 ? 1 : -1;
    try {
        Expansion r = {-offset};
        if (offset == 0)
            r.clear();
        for (int k = 0; k < 3; ++k)
            r = sum(r, scale({x[k]}, n[k]));
        return sign(r);
    } catch (...) {
        return v > 0 ? 1 : v < 0 ? -1 : 0;
    }
}

}  // namespace stab::element
