#include "stab/bake/generate.hpp"

#include <cmath>
#include <numbers>
#include <utility>

#include "stab/core/error.hpp"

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
    if (orient(m, t) < 0) std::swap(t[2], t[3]);
    m.tets.push_back(t);
}

}  // namespace

TetMesh box_mesh(int nx, int ny, int nz, double cell) {
    if (nx < 1 || ny < 1 || nz < 1 || !(cell > 0))
        throw Error("box_mesh: need at least one cell per axis and a positive cell size");
    TetMesh m;
    m.source = "generated box";
    auto id = [&](int i, int j, int k) { return static_cast<std::int32_t>((k * (ny + 1) + j) * (nx + 1) + i); };
    m.points.reserve(static_cast<std::size_t>(nx + 1) * (ny + 1) * (nz + 1));
    for (int k = 0; k <= nz; ++k)
        for (int j = 0; j <= ny; ++j)
            for (int i = 0; i <= nx; ++i) m.points.push_back({i * cell, j * cell, k * cell});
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

TetMesh wedge_stack(double edge_ratio, double edge) {
    if (!(edge_ratio >= 1) || !(edge > 0))
        throw Error("wedge_stack: need edge_ratio >= 1 and a positive edge length");
    TetMesh m;
    m.source = "generated wedge stack";
    const double h = edge / edge_ratio;
    const double pi = std::numbers::pi;
    m.points.push_back({0, 0, -0.5 * h});  // 0: bottom of the short edge
    m.points.push_back({0, 0, 0.5 * h});   // 1: top of the short edge
    for (int i = 0; i < 6; ++i)            // 2..7: inner ring, side `edge`
        m.points.push_back({edge * std::cos(i * pi / 3), edge * std::sin(i * pi / 3), 0});
    const double r_out = std::sqrt(3.0) * edge;  // ring edge + outer point form equilateral triangles
    for (int i = 0; i < 6; ++i)                  // 8..13: outer ring
        m.points.push_back({r_out * std::cos((i + 0.5) * pi / 3), r_out * std::sin((i + 0.5) * pi / 3), 0});
    m.points.push_back({0, 0, edge});   // 14: top apex
    m.points.push_back({0, 0, -edge});  // 15: bottom apex
    for (int i = 0; i < 6; ++i) {
        const std::int32_t p = 2 + i, pn = 2 + (i + 1) % 6, q = 8 + i, qn = 8 + (i + 1) % 6;
        add_oriented(m, {0, 1, p, pn});  // the wedge: short edge 0-1
        add_oriented(m, {1, p, pn, 14});
        add_oriented(m, {0, p, pn, 15});
        add_oriented(m, {p, pn, q, 14});
        add_oriented(m, {p, pn, q, 15});
        add_oriented(m, {pn, q, qn, 14});
        add_oriented(m, {pn, q, qn, 15});
    }
    return m;
}

}  // namespace stab::bake
