// SPDX-License-Identifier: MIT
#include "cut.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <unordered_map>
#include <unordered_set>

#include "stab/element/predicates.hpp"
#include "stab/element/split.hpp"

#include "element_store.hpp"

namespace stab::runtime::detail {
namespace {

using P3 = std::array<double, 3>;

P3 rest_point(const Model& m, std::int32_t i) {
    const auto k = 3 * static_cast<std::size_t>(i);
    return {m.rest_positions[k], m.rest_positions[k + 1], m.rest_positions[k + 2]};
}

double dot(const P3& a, const P3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
P3 sub(const P3& a, const P3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
P3 cross(const P3& a, const P3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

std::uint64_t edge_key(std::int32_t a, std::int32_t b) {
    if (a > b)
        std::swap(a, b);
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) | static_cast<std::uint32_t>(b);
}

using FaceKey = std::array<std::int32_t, 3>;
struct FaceHash {
    std::size_t operator()(const FaceKey& f) const noexcept {
        std::uint64_t h = 1469598103934665603ull;
        for (auto v : f)
            h = (h ^ static_cast<std::uint32_t>(v)) * 1099511628211ull;
        return static_cast<std::size_t>(h);
    }
};
FaceKey face_key(std::int32_t a, std::int32_t b, std::int32_t c) {
    FaceKey f{a, b, c};
    std::sort(f.begin(), f.end());
    return f;
}

const std::int32_t* tet_of(const Model& m, std::int32_t t) {
    return &m.tets[4 * static_cast<std::size_t>(t)];
}
bool has_node(const Model& m, std::int32_t t, std::int32_t v) {
    const auto* c = tet_of(m, t);
    return c[0] == v || c[1] == v || c[2] == v || c[3] == v;
}

// Signed distance (m) of a rest point to the surface's plane, and the exact side.
double plane_distance(const CutSurface& s, const P3& x) {
    const double len = std::sqrt(dot(s.normal, s.normal));
    if (s.kind == CutSurface::Kind::triangle)
        return dot(sub(x, s.triangle[0]), s.normal) / len;
    return (dot(s.normal, x) - s.offset) / len;
}
int exact_side(const CutSurface& s, const P3& x) {
    if (s.kind == CutSurface::Kind::triangle)
        return element::orient3d(s.triangle[0], s.triangle[1], s.triangle[2], x);
    return element::plane_side(s.normal, s.offset, x);
}

// Does the convex hull of `pts` (points on the surface's plane, rest coordinates) meet the
// surface's patch? Unbounded plane: always; bounded: the points' box meets the box (with the
// snap as slack); triangle: a 2-D separating-axis test in the plane (the axes of all point
// pairs contain the hull's edges).
bool meets_patch(const CutSurface& s, const std::vector<P3>& pts, double slack) {
    if (pts.empty())
        return false;
    if (s.kind == CutSurface::Kind::plane)
        return true;
    if (s.kind == CutSurface::Kind::bounded_plane) {
        for (int a = 0; a < 3; ++a) {
            double lo = pts[0][static_cast<std::size_t>(a)], hi = lo;
            for (const auto& p : pts) {
                lo = std::min(lo, p[static_cast<std::size_t>(a)]);
                hi = std::max(hi, p[static_cast<std::size_t>(a)]);
            }
            if (hi < s.box_min[static_cast<std::size_t>(a)] - slack ||
                lo > s.box_max[static_cast<std::size_t>(a)] + slack)
                return false;
        }
        return true;
    }
    const P3& o = s.triangle[0];
    const P3 u = sub(s.triangle[1], o);
    const P3 w = cross(s.normal, u);
    const double lu = std::sqrt(dot(u, u)), lw = std::sqrt(dot(w, w));
    auto to2 = [&](const P3& p) {
        const P3 d = sub(p, o);
        return std::array<double, 2>{dot(d, u) / lu, dot(d, w) / lw};
    };
    std::vector<std::array<double, 2>> a, b;
    for (const auto& p : pts)
        a.push_back(to2(p));
    for (const auto& p : s.triangle)
        b.push_back(to2(p));
    auto separated_along = [&](const std::array<double, 2>& p, const std::array<double, 2>& q) {
        const double nx = -(q[1] - p[1]), ny = q[0] - p[0];
        const double len = std::hypot(nx, ny);
        if (!(len > 0))
            return false;
        double alo = 1e300, ahi = -1e300, blo = 1e300, bhi = -1e300;
        for (const auto& r : a) {
            const double t = (r[0] * nx + r[1] * ny) / len;
            alo = std::min(alo, t);
            ahi = std::max(ahi, t);
        }
        for (const auto& r : b) {
            const double t = (r[0] * nx + r[1] * ny) / len;
            blo = std::min(blo, t);
            bhi = std::max(bhi, t);
        }
        return ahi < blo - slack || bhi < alo - slack;
    };
    for (std::size_t i = 0; i < a.size(); ++i)
        for (std::size_t j = i + 1; j < a.size(); ++j)
            if (separated_along(a[i], a[j]))
                return false;
    for (std::size_t i = 0; i < 3; ++i)
        if (separated_along(b[i], b[(i + 1) % 3]))
            return false;
    return true;
}

}  // namespace

Cutter::Cutter(const Model& model) {
    const std::size_t n = model.node_count(), nt = model.tet_count();
    m_star.resize(n);
    for (std::size_t t = 0; t < nt; ++t)
        for (std::size_t k = 0; k < 4; ++k)
            m_star[static_cast<std::size_t>(model.tets[4 * t + k])].push_back(static_cast<std::int32_t>(t));
    P3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], model.rest_positions[3 * i + a]);
            hi[a] = std::max(hi[a], model.rest_positions[3 * i + a]);
        }
    // About eight tets per cell, at most 256 cells per axis.
    const P3 span{hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
    const double volume = std::max(span[0], 1e-300) * std::max(span[1], 1e-300) * std::max(span[2], 1e-300);
    m_cell = std::cbrt(volume / std::max<double>(1.0, static_cast<double>(nt) / 8.0));
    for (std::size_t a = 0; a < 3; ++a)
        m_cell = std::max(m_cell, span[a] / 256.0);
    if (!(m_cell > 0))
        m_cell = 1;
    for (std::size_t a = 0; a < 3; ++a)
        m_dims[a] = std::max(1, static_cast<int>(std::ceil(span[a] / m_cell)));
    m_origin = lo;
    m_cells.resize(static_cast<std::size_t>(m_dims[0]) * static_cast<std::size_t>(m_dims[1]) *
                   static_cast<std::size_t>(m_dims[2]));
    for (std::size_t t = 0; t < nt; ++t)
        add_to_grid(model, static_cast<std::int32_t>(t));
}

void Cutter::add_to_grid(const Model& model, std::int32_t t) {
    std::array<int, 3> c0{}, c1{};
    for (std::size_t a = 0; a < 3; ++a) {
        double lo = 1e300, hi = -1e300;
        for (std::size_t k = 0; k < 4; ++k) {
            const double x = model.rest_positions[3 * static_cast<std::size_t>(tet_of(model, t)[k]) + a];
            lo = std::min(lo, x);
            hi = std::max(hi, x);
        }
        c0[a] = std::clamp(static_cast<int>(std::floor((lo - m_origin[a]) / m_cell)), 0, m_dims[a] - 1);
        c1[a] = std::clamp(static_cast<int>(std::floor((hi - m_origin[a]) / m_cell)), 0, m_dims[a] - 1);
    }
    for (int k = c0[2]; k <= c1[2]; ++k)
        for (int j = c0[1]; j <= c1[1]; ++j)
            for (int i = c0[0]; i <= c1[0]; ++i)
                m_cells[(static_cast<std::size_t>(k) * static_cast<std::size_t>(m_dims[1]) +
                         static_cast<std::size_t>(j)) *
                            static_cast<std::size_t>(m_dims[0]) +
                        static_cast<std::size_t>(i)]
                    .push_back(t);
}

// Candidate tets of a cut: those listed in the grid cells that the plane passes through (within
// the patch's box), each once (the tet stamps), ascending.
std::vector<std::int32_t> Cutter::candidate_tets(const CutSurface& s, double snap) {
    std::array<int, 3> c0{0, 0, 0}, c1{m_dims[0] - 1, m_dims[1] - 1, m_dims[2] - 1};
    auto clamp_range = [&](const P3& lo, const P3& hi) {
        for (std::size_t a = 0; a < 3; ++a) {
            c0[a] = std::max(c0[a], static_cast<int>(std::floor((lo[a] - snap - m_origin[a]) / m_cell)));
            c1[a] = std::min(c1[a], static_cast<int>(std::floor((hi[a] + snap - m_origin[a]) / m_cell)));
        }
    };
    if (s.kind == CutSurface::Kind::bounded_plane)
        clamp_range(s.box_min, s.box_max);
    if (s.kind == CutSurface::Kind::triangle) {
        P3 lo = s.triangle[0], hi = s.triangle[0];
        for (const auto& p : s.triangle)
            for (std::size_t a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], p[a]);
                hi[a] = std::max(hi[a], p[a]);
            }
        clamp_range(lo, hi);
    }
    std::vector<std::int32_t> candidates;
    for (int k = std::max(0, c0[2]); k <= c1[2]; ++k)
        for (int j = std::max(0, c0[1]); j <= c1[1]; ++j)
            for (int i = std::max(0, c0[0]); i <= c1[0]; ++i) {
                double dlo = 1e300, dhi = -1e300;
                for (int corner = 0; corner < 8; ++corner) {
                    const P3 p{m_origin[0] + (i + (corner & 1)) * m_cell,
                               m_origin[1] + (j + ((corner >> 1) & 1)) * m_cell,
                               m_origin[2] + (k + ((corner >> 2) & 1)) * m_cell};
                    const double d = plane_distance(s, p);
                    dlo = std::min(dlo, d);
                    dhi = std::max(dhi, d);
                }
                // Tets may stick out of their cells by up to a cell: widen by one cell.
                if (dlo > snap + m_cell * 1.75 || dhi < -snap - m_cell * 1.75)
                    continue;
                for (std::int32_t t :
                     m_cells[(static_cast<std::size_t>(k) * static_cast<std::size_t>(m_dims[1]) +
                              static_cast<std::size_t>(j)) *
                                 static_cast<std::size_t>(m_dims[0]) +
                             static_cast<std::size_t>(i)]) {
                    if (m_tet_stamp[static_cast<std::size_t>(t)] == m_stamp)
                        continue;
                    m_tet_stamp[static_cast<std::size_t>(t)] = m_stamp;
                    candidates.push_back(t);
                }
            }
    std::sort(candidates.begin(), candidates.end());
    return candidates;
}

// Lumped masses ρV/4 of the nodes whose star changed, summed afresh over the star; the old
// nodes among them are reported as reweighed.
void Cutter::reweigh(Model& m, const std::vector<std::int32_t>& touched, TopologyChange& ch) const {
    const double rho = m.info.material.density;
    for (std::int32_t v : touched) {
        double mass = 0;
        for (std::int32_t t : m_star[static_cast<std::size_t>(v)])
            mass += element::corner_mass(element::signed_volume(rest_corners(m, static_cast<std::size_t>(t))),
                                         rho);
        m.node_mass[static_cast<std::size_t>(v)] = mass;
        if (static_cast<std::size_t>(v) < ch.old_nodes)
            ch.reweighed.push_back(v);
    }
    std::sort(ch.reweighed.begin(), ch.reweighed.end());
    ch.reweighed.erase(std::unique(ch.reweighed.begin(), ch.reweighed.end()), ch.reweighed.end());
}

// What the passes of one cut hand each other.
struct Cutter::Work {
    const CutSurface& surface;
    double snap;
    std::unordered_map<std::uint64_t, std::int32_t> edge_point;  // crossed edge → its new node
    std::vector<std::int32_t> selected;      // tets the surface crosses or lies on a face of
    std::vector<std::int32_t> to_split;      // tets with a crossed edge, ascending
    std::vector<std::int32_t> split_pieces;  // every piece of the split tets
    std::unordered_set<FaceKey, FaceHash> cut_faces;
    std::vector<std::int32_t> cut_nodes;  // corners of the cut faces, ascending
    struct Copy {
        std::int32_t node;
        std::vector<std::int32_t> tets;  // the tets that take the copy
    };
    std::vector<Copy> copies;
    std::vector<std::int32_t> renamed;  // tets whose corners were renamed to a copy, ascending
};

// Side of a node: the exact predicate, snapped within `snap`; computed once per cut (stamps).
int Cutter::side(const Model& m, const Work& w, std::int32_t v) {
    const auto i = static_cast<std::size_t>(v);
    if (m_node_stamp[i] != m_stamp) {
        m_node_stamp[i] = m_stamp;
        const P3 x = rest_point(m, v);
        m_distance[i] = plane_distance(w.surface, x);
        m_side[i] =
            static_cast<signed char>(std::abs(m_distance[i]) <= w.snap ? 0 : exact_side(w.surface, x));
    }
    return m_side[i];
}

void Cutter::star_remove(std::int32_t v, std::int32_t t) {
    auto& st = m_star[static_cast<std::size_t>(v)];
    st.erase(std::find(st.begin(), st.end(), t));
}

// A new stamp for the node sides and tet candidates of this cut, and room for the model's size.
void Cutter::start(const Model& m) {
    if (++m_stamp == 0) {  // wrapped: restart the stamps
        std::fill(m_tet_stamp.begin(), m_tet_stamp.end(), 0u);
        std::fill(m_node_stamp.begin(), m_node_stamp.end(), 0u);
        m_stamp = 1;
    }
    m_tet_stamp.resize(m.tet_count(), 0u);
    m_node_stamp.resize(m.node_count(), 0u);
    m_side.resize(m.node_count(), 0);
    m_distance.resize(m.node_count(), 0.0);
}

// Selected tets: of the candidates, those crossed (corners strictly on both sides) or with a
// face on the plane whose section meets the patch. Their crossed edges get a new node each.
void Cutter::select_crossed(Model& m, const std::vector<std::int32_t>& candidates, Work& w,
                            TopologyChange& ch) {
    std::vector<P3> section;
    for (std::int32_t t : candidates) {
        const auto* c = tet_of(m, t);
        int pos = 0, neg = 0, zero = 0;
        for (int k = 0; k < 4; ++k) {
            const int sd = side(m, w, c[k]);
            (sd > 0 ? pos : sd < 0 ? neg : zero)++;
        }
        if (!((pos > 0 && neg > 0) || zero >= 3))
            continue;
        section.clear();
        for (int k = 0; k < 4; ++k)
            if (side(m, w, c[k]) == 0)
                section.push_back(rest_point(m, c[k]));
        for (const auto& e : element::edge_nodes) {
            const auto a = c[e[0]], b = c[e[1]];
            if (side(m, w, a) * side(m, w, b) < 0) {
                const double da = m_distance[static_cast<std::size_t>(a)],
                             db = m_distance[static_cast<std::size_t>(b)];
                const double f = da / (da - db);
                const P3 pa = rest_point(m, a), pb = rest_point(m, b);
                section.push_back(
                    {pa[0] + f * (pb[0] - pa[0]), pa[1] + f * (pb[1] - pa[1]), pa[2] + f * (pb[2] - pa[2])});
            }
        }
        if (!meets_patch(w.surface, section, w.snap))
            continue;
        w.selected.push_back(t);
        for (const auto& e : element::edge_nodes) {
            const auto a = c[e[0]], b = c[e[1]];
            if (side(m, w, a) * side(m, w, b) >= 0)
                continue;
            const auto [it, added] =
                w.edge_point.try_emplace(edge_key(a, b), static_cast<std::int32_t>(m.node_count()));
            if (!added)
                continue;
            const auto lo = std::min(a, b), hi = std::max(a, b);
            const double dl = m_distance[static_cast<std::size_t>(lo)],
                         dh = m_distance[static_cast<std::size_t>(hi)];
            const double f = dl / (dl - dh);  // in [snap/|edge|, 1 − snap/|edge|]
            const P3 pl = rest_point(m, lo), ph = rest_point(m, hi);
            for (std::size_t q = 0; q < 3; ++q)
                m.rest_positions.push_back(pl[q] + f * (ph[q] - pl[q]));
            m.node_mass.push_back(0.0);
            if (!m.fixed.empty())
                m.fixed.push_back(
                    m.fixed[static_cast<std::size_t>(lo)] && m.fixed[static_cast<std::size_t>(hi)] ? 1 : 0);
            m_star.emplace_back();
            ch.new_nodes.push_back({lo, hi, f});
        }
    }
    ch.edge_nodes = ch.new_nodes.size();
    m_node_stamp.resize(m.node_count(), m_stamp);  // new nodes lie on the plane
    m_side.resize(m.node_count(), 0);
    m_distance.resize(m.node_count(), 0.0);
}

// Split every tet that has a crossed edge with a new node: the selected ones and, at the front
// of a partial cut, their neighbours around those edges (bisected at those points only, so the
// mesh stays conforming). The first piece keeps the tet's index; the others are appended.
void Cutter::split_crossed(Model& m, Work& w, TopologyChange& ch) {
    for (const auto& [key, point] : w.edge_point) {
        const auto a = static_cast<std::int32_t>(key >> 32), b = static_cast<std::int32_t>(key & 0xffffffffu);
        for (std::int32_t t : m_star[static_cast<std::size_t>(a)])
            if (has_node(m, t, b))
                w.to_split.push_back(t);
    }
    std::sort(w.to_split.begin(), w.to_split.end());
    w.to_split.erase(std::unique(w.to_split.begin(), w.to_split.end()), w.to_split.end());
    ch.crossed = w.to_split.size();
    std::vector<element::EdgePoint> points;
    std::vector<element::TetNodes> pieces;
    for (std::int32_t t : w.to_split) {
        const element::TetNodes tet{tet_of(m, t)[0], tet_of(m, t)[1], tet_of(m, t)[2], tet_of(m, t)[3]};
        points.clear();
        for (const auto& e : element::edge_nodes) {
            const auto a = tet[static_cast<std::size_t>(e[0])], b = tet[static_cast<std::size_t>(e[1])];
            if (auto it = w.edge_point.find(edge_key(a, b)); it != w.edge_point.end())
                points.push_back({a, b, it->second});
        }
        pieces.clear();
        element::split_tet(tet, points, pieces);
        for (auto v : tet)
            star_remove(v, t);
        for (std::size_t p = 0; p < pieces.size(); ++p) {
            std::int32_t id = t;
            if (p > 0) {
                id = static_cast<std::int32_t>(m.tet_count());
                m.tets.insert(m.tets.end(), pieces[p].begin(), pieces[p].end());
                ch.parent.push_back(t);
            } else {
                std::copy(pieces[p].begin(), pieces[p].end(),
                          m.tets.begin() + 4 * static_cast<std::ptrdiff_t>(t));
            }
            for (auto v : pieces[p])
                m_star[static_cast<std::size_t>(v)].push_back(id);
            if (p > 0)
                add_to_grid(m, id);
            w.split_pieces.push_back(id);
        }
        ch.changed.push_back(t);
    }
}

// Faces to separate: faces with all corners on the plane between two tets whose other corners
// lie strictly on opposite sides, where the face meets the patch.
void Cutter::find_cut_faces(const Model& m, Work& w, TopologyChange& ch) {
    std::vector<std::int32_t> face_tets = w.split_pieces;
    for (std::int32_t t : w.selected)
        if (!std::binary_search(w.to_split.begin(), w.to_split.end(), t))
            face_tets.push_back(t);
    auto tet_side = [&](std::int32_t t) {
        int pos = 0, neg = 0;
        double sum = 0;
        for (int k = 0; k < 4; ++k) {
            const auto v = tet_of(m, t)[k];
            const int sd = side(m, w, v);
            pos += sd > 0;
            neg += sd < 0;
            sum += m_distance[static_cast<std::size_t>(v)];
        }
        if (pos > 0 && neg > 0)
            return 0;  // spans the plane (front of a partial cut): never separated
        if (pos > 0)
            return 1;
        if (neg > 0)
            return -1;
        return sum < 0 ? -1 : 1;  // a sliver lying in the plane goes with its thicker side
    };
    for (std::int32_t t : face_tets) {
        const auto* c = tet_of(m, t);
        for (const auto& f : element::face_corners) {
            const auto a = c[f[0]], b = c[f[1]], d = c[f[2]];
            if (side(m, w, a) != 0 || side(m, w, b) != 0 || side(m, w, d) != 0)
                continue;
            const FaceKey key = face_key(a, b, d);
            if (w.cut_faces.count(key))
                continue;
            std::int32_t other = -1;
            for (std::int32_t u : m_star[static_cast<std::size_t>(a)])
                if (u != t && has_node(m, u, b) && has_node(m, u, d))
                    other = u;
            if (other < 0)
                continue;
            const int st = tet_side(t), so = tet_side(other);
            if (st == 0 || so == 0 || st == so)
                continue;
            if (!meets_patch(w.surface, {rest_point(m, a), rest_point(m, b), rest_point(m, d)}, 0.0))
                continue;
            w.cut_faces.insert(key);
            w.cut_nodes.insert(w.cut_nodes.end(), {a, b, d});
        }
    }
    ch.separated_faces = w.cut_faces.size();
    std::sort(w.cut_nodes.begin(), w.cut_nodes.end());
    w.cut_nodes.erase(std::unique(w.cut_nodes.begin(), w.cut_nodes.end()), w.cut_nodes.end());
}

// Around each node on a cut face, the tets connected through faces that are not cut form one
// component each; every component but the one with the smallest tet gets a copy of the node.
void Cutter::find_copies(const Model& m, Work& w) const {
    for (std::int32_t v : w.cut_nodes) {
        const auto& st = m_star[static_cast<std::size_t>(v)];
        std::vector<std::int32_t> root(st.size());
        std::iota(root.begin(), root.end(), 0);
        auto find = [&](std::int32_t i) {
            while (root[static_cast<std::size_t>(i)] != i)
                i = root[static_cast<std::size_t>(i)] =
                    root[static_cast<std::size_t>(root[static_cast<std::size_t>(i)])];
            return i;
        };
        std::vector<std::pair<FaceKey, std::int32_t>> faces;
        for (std::size_t i = 0; i < st.size(); ++i) {
            const auto* c = tet_of(m, st[i]);
            for (const auto& f : element::face_corners) {
                const auto a = c[f[0]], b = c[f[1]], d = c[f[2]];
                if (a != v && b != v && d != v)
                    continue;
                faces.emplace_back(face_key(a, b, d), static_cast<std::int32_t>(i));
            }
        }
        std::sort(faces.begin(), faces.end());
        for (std::size_t i = 1; i < faces.size(); ++i)
            if (faces[i].first == faces[i - 1].first && !w.cut_faces.count(faces[i].first)) {
                const auto ra = find(faces[i].second), rb = find(faces[i - 1].second);
                if (ra != rb)
                    root[static_cast<std::size_t>(std::max(ra, rb))] = std::min(ra, rb);
            }
        std::unordered_map<std::int32_t, std::vector<std::int32_t>> groups;
        for (std::size_t i = 0; i < st.size(); ++i)
            groups[find(static_cast<std::int32_t>(i))].push_back(st[i]);
        if (groups.size() < 2)
            continue;
        std::vector<std::vector<std::int32_t>> comps;
        for (auto& [r, g] : groups) {
            std::sort(g.begin(), g.end());
            comps.push_back(std::move(g));
        }
        std::sort(comps.begin(), comps.end());  // by smallest tet: the first keeps the node
        for (std::size_t k = 1; k < comps.size(); ++k)
            w.copies.push_back({v, std::move(comps[k])});
    }
}

// Separate: append each copy (same rest position and fixed flag) and rename the node in the
// tets of its component. Tets renamed but not split are reported as renumbered.
void Cutter::separate(Model& m, Work& w, TopologyChange& ch) {
    for (auto& cp : w.copies) {
        const auto id = static_cast<std::int32_t>(m.node_count());
        const P3 x = rest_point(m, cp.node);
        m.rest_positions.insert(m.rest_positions.end(), x.begin(), x.end());
        m.node_mass.push_back(0.0);
        if (!m.fixed.empty())
            m.fixed.push_back(m.fixed[static_cast<std::size_t>(cp.node)]);
        m_star.emplace_back();
        ch.new_nodes.push_back({cp.node, cp.node, 0.0});
        for (std::int32_t t : cp.tets) {
            auto* c = &m.tets[4 * static_cast<std::size_t>(t)];
            for (int k = 0; k < 4; ++k)
                if (c[k] == cp.node)
                    c[k] = id;
            star_remove(cp.node, t);
            m_star[static_cast<std::size_t>(id)].push_back(t);
            w.renamed.push_back(t);
        }
        ch.reweighed.push_back(cp.node);
    }
    std::sort(w.renamed.begin(), w.renamed.end());
    w.renamed.erase(std::unique(w.renamed.begin(), w.renamed.end()), w.renamed.end());
    for (std::int32_t t : w.renamed)
        if (static_cast<std::size_t>(t) < ch.old_tets &&
            !std::binary_search(ch.changed.begin(), ch.changed.end(), t))
            ch.renumbered.push_back(t);
}

// The nodes whose star changed: the corners of the pieces and of the renamed tets, and the
// nodes that gave a copy away.
std::vector<std::int32_t> Cutter::touched_nodes(const Model& m, const Work& w) {
    std::vector<std::int32_t> touched;
    auto touch_tet = [&](std::int32_t t) {
        for (int k = 0; k < 4; ++k)
            touched.push_back(tet_of(m, t)[k]);
    };
    for (std::int32_t t : w.split_pieces)
        touch_tet(t);
    for (std::int32_t t : w.renamed)
        touch_tet(t);
    for (const auto& cp : w.copies)
        touched.push_back(cp.node);
    std::sort(touched.begin(), touched.end());
    touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
    return touched;
}

// candidates → sides and selection (new edge nodes) → split → cut faces → copies → separate →
// masses. The order matters: each pass reads the stars and the sides the previous ones left.
TopologyChange Cutter::cut(Model& m, const CutSurface& s, double snap) {
    TopologyChange ch;
    ch.old_nodes = m.node_count();
    ch.old_tets = m.tet_count();
    start(m);
    Work w{s, snap, {}, {}, {}, {}, {}, {}, {}, {}};
    select_crossed(m, candidate_tets(s, snap), w, ch);
    split_crossed(m, w, ch);
    find_cut_faces(m, w, ch);
    find_copies(m, w);
    separate(m, w, ch);
    reweigh(m, touched_nodes(m, w), ch);

    const std::size_t nt = m.tet_count();
    m.omega2.resize(nt, 0.0);
    m.shape_class.resize(nt, 0);
    m.filtered_modes.resize(nt, 0);
    m.constraint_kind.resize(nt, 0);
    return ch;
}

}  // namespace stab::runtime::detail
