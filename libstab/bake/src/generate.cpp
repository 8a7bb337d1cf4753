// SPDX-License-Identifier: MIT
#include "stab/bake/generate.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <utility>
#include <vector>

#include "stab/core/error.hpp"
#include "stab/element/element.hpp"
#include "stab/element/predicates.hpp"
#include "stab/element/split.hpp"

namespace stab::bake {
namespace {

double orient(const TetMesh& m, const std::array<std::int32_t, 4>& t) {
    const auto& a = m.points[t[0]];
    const auto& b = m.points[t[1]];
    const auto& c = m.points[t[2]];
    const auto& d = m.points[t[3]];
    const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double w[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
    return u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) +
           u[2] * (v[0] * w[1] - v[1] * w[0]);
}

void add_oriented(TetMesh& m, std::array<std::int32_t, 4> t) {
    if (orient(m, t) < 0)
        std::swap(t[2], t[3]);
    m.tets.push_back(t);
}

}  // namespace

TetMesh box_mesh(int nx, int ny, int nz, double cell) {
    if (nx < 1 || ny < 1 || nz < 1 || !(cell > 0))
        throw Exception("box_mesh: need at least one cell per axis and a positive cell size");
    TetMesh m;
    m.source = "generated box";
    auto id = [&](int i, int j, int k) {
        return static_cast<std::int32_t>((k * (ny + 1) + j) * (nx + 1) + i);
    };
    m.points.reserve(static_cast<std::size_t>(nx + 1) * (ny + 1) * (nz + 1));
    for (int k = 0; k <= nz; ++k)
        for (int j = 0; j <= ny; ++j)
            for (int i = 0; i <= nx; ++i)
                m.points.push_back({i * cell, j * cell, k * cell});
    // Kuhn subdivision: the six tets of a cube share its main diagonal (corner 0 -> corner 7);
    // each follows one monotone path 0 -> 7 along the axes, so neighbouring cubes match.
    constexpr int paths[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    m.tets.reserve(static_cast<std::size_t>(6) * nx * ny * nz);
    for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i)
                for (const auto& p : paths) {
                    int c[3] = {i, j, k};
                    std::array<std::int32_t, 4> t{};
                    t[0] = id(c[0], c[1], c[2]);
                    for (int s = 0; s < 3; ++s) {
                        ++c[p[s]];
                        t[s + 1] = id(c[0], c[1], c[2]);
                    }
                    add_oriented(m, t);
                }
    return m;
}

TetMesh cube_mesh(int n, double size) { return box_mesh(n, n, n, size / n); }

TetMesh cut_cube_mesh(int n, double size, std::array<double, 4> plane) {
    TetMesh m = cube_mesh(n, size);  // checks n and size
    m.source = "generated cut cube";
    for (double c : plane)
        if (!std::isfinite(c))
            throw Exception("cut_cube_mesh: the plane's coefficients must be finite numbers");
    const double norm = std::sqrt(plane[0] * plane[0] + plane[1] * plane[1] + plane[2] * plane[2]);
    if (!(norm > 0))
        throw Exception("cut_cube_mesh: the plane needs a non-zero normal");
    // Signed distance of each original node to the plane; within the snap distance it is on it.
    const double snap = 1e-9 * size;
    const std::size_t original = m.points.size();
    std::vector<double> dist(original);
    std::vector<int> side(original);
    for (std::size_t i = 0; i < original; ++i) {
        const auto& x = m.points[i];
        dist[i] = (plane[0] * x[0] + plane[1] * x[1] + plane[2] * x[2] - plane[3]) / norm;
        side[i] =
            std::abs(dist[i]) <= snap ? 0 : element::plane_side({plane[0], plane[1], plane[2]}, plane[3], x);
    }
    // One new node per crossed edge, keyed by the edge's node pair.
    std::map<std::pair<std::int32_t, std::int32_t>, std::int32_t> edge_node;
    auto cut = [&](std::int32_t a, std::int32_t b) {
        if (a > b)
            std::swap(a, b);
        const auto [it, added] = edge_node.try_emplace({a, b}, static_cast<std::int32_t>(m.points.size()));
        if (added) {
            const double t = dist[static_cast<std::size_t>(a)] /
                             (dist[static_cast<std::size_t>(a)] - dist[static_cast<std::size_t>(b)]);
            const auto pa = m.points[static_cast<std::size_t>(a)];
            const auto pb = m.points[static_cast<std::size_t>(b)];
            m.points.push_back(
                {pa[0] + t * (pb[0] - pa[0]), pa[1] + t * (pb[1] - pa[1]), pa[2] + t * (pb[2] - pa[2])});
        }
        return it->second;
    };
    // Each crossed tet is split by successive bisection at its edges' points (the scheme the
    // runtime's cut uses, stab/element/split.hpp): neighbours stay conforming, pieces keep the
    // tet's orientation.
    std::vector<std::array<std::int32_t, 4>> out, pieces;
    out.reserve(m.tets.size() * 2);
    std::vector<element::EdgePoint> points;
    for (const auto& t : m.tets) {
        points.clear();
        for (const auto& e : element::edge_nodes) {
            const auto a = t[static_cast<std::size_t>(e[0])], b = t[static_cast<std::size_t>(e[1])];
            if (side[static_cast<std::size_t>(a)] * side[static_cast<std::size_t>(b)] < 0)
                points.push_back({a, b, cut(a, b)});
        }
        pieces.clear();
        element::split_tet(t, points, pieces);
        // A piece flatter than validate accepts (possible only for a plane just beyond the
        // snap distance of a node) is dropped.
        for (const auto& piece : pieces) {
            const double v6 = orient(m, piece);
            double longest = 0;
            for (int i = 0; i < 4; ++i)
                for (int j = i + 1; j < 4; ++j) {
                    const auto& p = m.points[static_cast<std::size_t>(piece[static_cast<std::size_t>(i)])];
                    const auto& q = m.points[static_cast<std::size_t>(piece[static_cast<std::size_t>(j)])];
                    longest = std::max(longest, std::hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2]));
                }
            if (std::abs(v6) > 6e-13 * longest * longest * longest)
                out.push_back(piece);
        }
    }
    m.tets = std::move(out);
    return m;
}

TetMesh wedge_stack(double edge_ratio, double edge) {
    if (!(edge_ratio >= 1) || !(edge > 0))
        throw Exception("wedge_stack: need edge_ratio >= 1 and a positive edge length");
    TetMesh m;
    m.source = "generated wedge stack";
    const double h = edge / edge_ratio;
    const double pi = std::numbers::pi;
    m.points.push_back({0, 0, -0.5 * h});  // 0: bottom of the short edge
    m.points.push_back({0, 0, 0.5 * h});   // 1: top of the short edge
    for (int i = 0; i < 6; ++i)            // 2..7: the ring, side `edge`
        m.points.push_back({edge * std::cos(i * pi / 3), edge * std::sin(i * pi / 3), 0});
    m.points.push_back({0, 0, edge});   // 8: top apex
    m.points.push_back({0, 0, -edge});  // 9: bottom apex
    // 10..15 and 16..21: one point over each outer face of the bipyramid, at the height that
    // makes the tet on that face close to regular (the face has sides edge, √2 edge, √2 edge).
    for (int apex : {8, 9}) {
        for (int i = 0; i < 6; ++i) {
            const auto& p = m.points[static_cast<std::size_t>(2 + i)];
            const auto& q = m.points[static_cast<std::size_t>(2 + (i + 1) % 6)];
            const auto& a = m.points[static_cast<std::size_t>(apex)];
            double c[3], u[3], v[3];
            for (int k = 0; k < 3; ++k) {
                c[k] = (p[k] + q[k] + a[k]) / 3;
                u[k] = q[k] - p[k];
                v[k] = a[k] - p[k];
            }
            double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
            const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            const double outward = (n[0] * c[0] + n[1] * c[1]) >= 0 ? 1.0 : -1.0;  // away from the axis
            const double height = 0.9 * edge;
            m.points.push_back({c[0] + outward * height * n[0] / len, c[1] + outward * height * n[1] / len,
                                c[2] + outward * height * n[2] / len});
        }
    }
    for (int i = 0; i < 6; ++i) {
        const std::int32_t p = 2 + i, pn = 2 + (i + 1) % 6;
        add_oriented(m, {0, 1, p, pn});  // the wedge: short edge 0-1
        add_oriented(m, {1, p, pn, 8});
        add_oriented(m, {0, p, pn, 9});
        add_oriented(m, {p, pn, 8, 10 + i});
        add_oriented(m, {p, pn, 9, 16 + i});
    }
    return m;
}

}  // namespace stab::bake
