// SPDX-License-Identifier: MIT
#pragma once
/// Canonical tetrahedra and random rigid motions shared by the element tests.

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "stab/element/element.hpp"

namespace stab::element::testing {

/// Corners from four points given as rows.
inline Corners corners(const std::array<Vec3, 4>& p) {
    Corners x;
    for (int i = 0; i < 4; ++i)
        x.col(i) = p[i];
    return x;
}

/// Regular tet with edge a, centred at the origin, positively oriented.
inline Corners regular_tet(double a = 1.0) {
    const double s = a / (2.0 * std::sqrt(2.0));
    Corners x = corners({Vec3(1, 1, 1), Vec3(1, -1, -1), Vec3(-1, 1, -1), Vec3(-1, -1, 1)}) * s;
    if (signed_volume(x) < 0)
        x.col(2).swap(x.col(3));
    return x;
}

/// Needle: three corners within 0.05 of each other, the fourth at distance 1.
inline Corners needle() {
    return corners({Vec3(0, 0, 0), Vec3(0.05, 0, 0), Vec3(0.025, 0.043, 0), Vec3(0.02, 0.015, 1.0)});
}

/// Wedge: short edge (length 0.06) far from the line of its long opposite edge.
inline Corners wedge() {
    return corners({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, 0.85, -0.03), Vec3(0.5, 0.85, 0.03)});
}

/// Spindle: short edge crossing the middle of a long edge, close to its line.
inline Corners spindle() {
    return corners({Vec3(-1, 0, 0), Vec3(1, 0, 0), Vec3(0, 0.04, -0.06), Vec3(0.02, -0.02, 0.06)});
}

/// Sliver: a square whose diagonals are lifted slightly apart, no short edge.
inline Corners sliver() {
    return corners({Vec3(1, 0, 0.04), Vec3(0, 1, -0.04), Vec3(-1, 0, 0.04), Vec3(0, -1, -0.04)});
}

/// Cap: apex just above the centroid of an equilateral base.
inline Corners cap() {
    return corners({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, std::sqrt(3.0) / 2, 0),
                    Vec3(0.5, std::sqrt(3.0) / 6, 0.04)});
}

inline Mat3 random_rotation(std::mt19937& rng) {
    std::normal_distribution<double> n(0.0, 1.0);
    Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
    q.normalize();
    return q.toRotationMatrix();
}

/// A well-shaped tet: a regular tet with every corner moved by up to `jitter` × edge.
inline Corners jittered_regular(std::mt19937& rng, double jitter = 0.15) {
    std::uniform_real_distribution<double> u(-jitter, jitter);
    Corners x = regular_tet(1.0);
    for (int i = 0; i < 4; ++i)
        for (int k = 0; k < 3; ++k)
            x(k, i) += u(rng);
    if (signed_volume(x) < 0)
        x.col(2).swap(x.col(3));
    return x;
}

/// Random rigid motion and uniform scaling in [1e-3, 1e3] (log-uniform).
inline Corners random_similarity(const Corners& x, std::mt19937& rng, double* scale_out = nullptr) {
    std::uniform_real_distribution<double> logs(-3.0, 3.0), shift(-10.0, 10.0);
    const double s = std::pow(10.0, logs(rng));
    const Mat3 r = random_rotation(rng);
    const Vec3 t(shift(rng), shift(rng), shift(rng));
    if (scale_out)
        *scale_out = s;
    Corners y = s * (r * x);
    y.colwise() += s * t;
    return y;
}

/// All 24 orderings of the four corners.
inline std::array<std::array<int, 4>, 24> corner_permutations() {
    std::array<std::array<int, 4>, 24> all{};
    std::array<int, 4> p{0, 1, 2, 3};
    int n = 0;
    do
        all[n++] = p;
    while (std::next_permutation(p.begin(), p.end()));
    return all;
}

inline Corners permuted(const Corners& x, const std::array<int, 4>& p) {
    Corners y;
    for (int i = 0; i < 4; ++i)
        y.col(i) = x.col(p[i]);
    return y;
}

}  // namespace stab::element::testing
