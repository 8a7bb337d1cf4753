// SPDX-License-Identifier: MIT
#include "stab/bake/validate.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <tuple>
#include <utility>

#include "stab/config.hpp"
#include "stab/core/error.hpp"

#if STAB_WITH_CGAL
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#endif

namespace stab::bake {
namespace {

constexpr std::size_t max_listed = 5;
#if STAB_WITH_CGAL
constexpr const char* flat_words = "flat (exact orientation test: zero)";
#else
constexpr const char* flat_words = "flat within rounding (orientation undecidable in floating point)";
#endif

/// Collects the problems of one kind and throws them together.
class Problems {
public:
    Problems(const TetMesh& mesh, std::string what) : m_mesh(mesh), m_what(std::move(what)) {}
    void add(const std::string& line) {
        if (m_count++ < max_listed)
            m_lines.push_back(line);
    }
    void throw_if_any() const {
        if (m_count == 0)
            return;
        std::ostringstream os;
        os << (m_mesh.source.empty() ? "mesh" : m_mesh.source) << ": " << m_count << ' ' << m_what;
        for (const auto& l : m_lines)
            os << "\n  " << l;
        if (m_count > m_lines.size())
            os << "\n  ... and " << (m_count - m_lines.size()) << " more";
        throw Exception(os.str());
    }

private:
    const TetMesh& m_mesh;
    std::string m_what;
    std::vector<std::string> m_lines;
    std::size_t m_count = 0;
};

std::string tet_string(std::size_t t, const std::array<std::int32_t, 4>& v) {
    std::ostringstream os;
    os << "tet " << t << " (nodes " << v[0] << ' ' << v[1] << ' ' << v[2] << ' ' << v[3] << ")";
    return os.str();
}

/// Sign of det[b-a, c-a, d-a]: +1, -1, or 0 when exactly (CGAL) or possibly (no CGAL) flat.
int orientation_sign(const std::array<double, 3>& a, const std::array<double, 3>& b,
                     const std::array<double, 3>& c, const std::array<double, 3>& d) {
#if STAB_WITH_CGAL
    using K = CGAL::Exact_predicates_inexact_constructions_kernel;
    const K::Point_3 p(a[0], a[1], a[2]), q(b[0], b[1], b[2]), r(c[0], c[1], c[2]), s(d[0], d[1], d[2]);
    const auto o = CGAL::orientation(p, q, r, s);
    return o == CGAL::POSITIVE ? 1 : (o == CGAL::NEGATIVE ? -1 : 0);
#else
    // Shewchuk's orient3d with its static forward error bound: a result within the bound is
    // reported as undecided (0) rather than guessed.
    const double adx = a[0] - d[0], ady = a[1] - d[1], adz = a[2] - d[2];
    const double bdx = b[0] - d[0], bdy = b[1] - d[1], bdz = b[2] - d[2];
    const double cdx = c[0] - d[0], cdy = c[1] - d[1], cdz = c[2] - d[2];
    const double bc = bdx * cdy - cdx * bdy, ca = cdx * ady - adx * cdy, ab = adx * bdy - bdx * ady;
    const double det = adz * bc + bdz * ca + cdz * ab;
    const double permanent = (std::abs(bdx * cdy) + std::abs(cdx * bdy)) * std::abs(adz) +
                             (std::abs(cdx * ady) + std::abs(adx * cdy)) * std::abs(bdz) +
                             (std::abs(adx * bdy) + std::abs(bdx * ady)) * std::abs(cdz);
    constexpr double eps = 1.1102230246251565e-16;
    const double bound = (7.0 + 56.0 * eps) * eps * permanent;
    // orient3d(a,b,c,d) is positive when d lies below the plane abc, i.e. det[b-a,c-a,d-a] < 0.
    if (det > bound)
        return -1;
    if (det < -bound)
        return 1;
    return 0;
#endif
}

/// Folds and overlaps, once every tet is known to be positively oriented. A positively oriented
/// tet lies on the positive side of each of its faces taken in the order below; two tets that
/// share a face lie on opposite sides of it exactly when they take the face in opposite orders.
/// So the test is combinatorial, and as exact as the orientation test before it: a face shared
/// by two tets in the same order is a fold (both tets on one side, overlapping), and a face
/// shared by more than two tets is an overlap.
/// A tet that shares no face with the others but touches them at a vertex or an edge turns about
/// it freely: a mechanism (docs/stability.md, "Tets that hang by a node"). A warning: a mesher
/// does not make such tets, but the mesh is valid.
void warn_hanging(const TetMesh& mesh, const std::vector<std::uint8_t>& shared, const std::string& src,
                  ValidateReport& report) {
    std::vector<std::uint32_t> uses(mesh.points.size(), 0);
    for (const auto& t : mesh.tets)
        for (const auto v : t)
            ++uses[static_cast<std::size_t>(v)];
    std::size_t count = 0;
    std::ostringstream listed;
    for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
        if (shared[t] != 0)
            continue;
        const auto& v = mesh.tets[t];
        if (std::none_of(v.begin(), v.end(),
                         [&](std::int32_t n) { return uses[static_cast<std::size_t>(n)] > 1; }))
            continue;  // a body of its own
        if (count++ < max_listed)
            listed << (count == 1 ? "" : ", ") << tet_string(t, v);
    }
    if (count == 0)
        return;
    std::ostringstream os;
    os << src << ": " << count
       << " tetrahedra share no face with the rest of the mesh but touch it at a vertex or an edge, and turn "
          "about it freely ("
       << listed.str() << (count > max_listed ? ", ..." : "")
       << "); under corotation such a tet, spun fast, can make the filtered treatments diverge "
          "(docs/stability.md)";
    report.warnings.push_back(os.str());
}

void check_faces(const TetMesh& mesh, const std::string& src, ValidateReport& report) {
    // The face opposite corner i, ordered so that corner i is on its positive side.
    constexpr int face_of[4][3] = {{1, 3, 2}, {0, 2, 3}, {0, 3, 1}, {0, 1, 2}};
    struct Face {
        std::int32_t mid, high;  // the face's two larger nodes (the smallest is the bucket)
        std::int32_t tet;
        std::uint8_t parity;  // 0: the sorted order is the face's own orientation
        std::uint8_t corner;  // the corner of `tet` opposite the face
    };
    const std::size_t nn = mesh.points.size(), nt = mesh.tets.size();
    // Bucket the 4·#tets faces by their smallest node (a counting sort), then sort each bucket.
    std::vector<std::size_t> start(nn + 1, 0);
    auto sorted_face = [&](std::size_t t, int i, std::array<std::int32_t, 3>& f) {
        const auto& v = mesh.tets[t];
        f = {v[face_of[i][0]], v[face_of[i][1]], v[face_of[i][2]]};
        std::uint8_t parity = 0;  // bubble sort of three: each swap flips the orientation
        if (f[0] > f[1])
            std::swap(f[0], f[1]), parity ^= 1;
        if (f[1] > f[2])
            std::swap(f[1], f[2]), parity ^= 1;
        if (f[0] > f[1])
            std::swap(f[0], f[1]), parity ^= 1;
        return parity;
    };
    std::array<std::int32_t, 3> f{};
    for (std::size_t t = 0; t < nt; ++t)
        for (int i = 0; i < 4; ++i) {
            (void)sorted_face(t, i, f);
            ++start[static_cast<std::size_t>(f[0]) + 1];
        }
    for (std::size_t i = 0; i < nn; ++i)
        start[i + 1] += start[i];
    std::vector<Face> faces(4 * nt);
    {
        std::vector<std::size_t> next(start.begin(), start.end() - 1);
        for (std::size_t t = 0; t < nt; ++t)
            for (int i = 0; i < 4; ++i) {
                const std::uint8_t parity = sorted_face(t, i, f);
                faces[next[static_cast<std::size_t>(f[0])]++] = {f[1], f[2], static_cast<std::int32_t>(t),
                                                                 parity, static_cast<std::uint8_t>(i)};
            }
    }
    Problems folds(mesh,
                   "interior faces whose two tetrahedra lie on the same side (the mesh folds over itself "
                   "there: the tetrahedra overlap)");
    Problems crowded(mesh, "faces shared by more than two tetrahedra (the mesh overlaps itself there)");
    std::vector<std::uint8_t> shared(nt, 0);  // faces each tet shares with another
    for (std::size_t low = 0; low < nn; ++low) {
        const auto b = faces.begin() + static_cast<std::ptrdiff_t>(start[low]);
        const auto e = faces.begin() + static_cast<std::ptrdiff_t>(start[low + 1]);
        std::sort(b, e, [](const Face& x, const Face& y) {
            return std::tie(x.mid, x.high, x.tet) < std::tie(y.mid, y.high, y.tet);
        });
        for (auto i = b; i != e;) {
            auto j = i + 1;
            while (j != e && j->mid == i->mid && j->high == i->high)
                ++j;
            const auto n = j - i;
            if (n == 2) {
                ++shared[static_cast<std::size_t>(i->tet)];
                ++shared[static_cast<std::size_t>((i + 1)->tet)];
            }
            if (n > 2 || (n == 2 && i->parity == (i + 1)->parity)) {
                std::ostringstream os;
                os << "face (nodes " << low << ' ' << i->mid << ' ' << i->high << ") of ";
                for (auto k = i; k != j; ++k)
                    os << (k == i ? "" : (k + 1 == j ? " and " : ", "))
                       << tet_string(static_cast<std::size_t>(k->tet),
                                     mesh.tets[static_cast<std::size_t>(k->tet)]);
                if (n > 2) {
                    crowded.add(os.str());
                } else {
                    os << ": their corners " << mesh.tets[static_cast<std::size_t>(i->tet)][i->corner]
                       << " and " << mesh.tets[static_cast<std::size_t>((i + 1)->tet)][(i + 1)->corner]
                       << " are on the same side";
                    folds.add(os.str());
                }
            }
            i = j;
        }
    }
    crowded.throw_if_any();
    folds.throw_if_any();
    warn_hanging(mesh, shared, src, report);
}

/// The mesh's checks, cheapest first; each throws with every problem of its kind listed.

void check_sizes(const TetMesh& mesh, const std::string& src) {
    if (mesh.tets.empty() || mesh.points.empty())
        throw Exception(src + ": the mesh is empty (" + std::to_string(mesh.points.size()) + " points, " +
                        std::to_string(mesh.tets.size()) + " tetrahedra): nothing to simulate");
    if (!mesh.fixed.empty() && mesh.fixed.size() != mesh.points.size())
        throw Exception(src + ": the 'fixed' point array has " + std::to_string(mesh.fixed.size()) +
                        " values for " + std::to_string(mesh.points.size()) + " points");
}

void check_finite_points(const TetMesh& mesh) {
    Problems p(mesh, "points with a non-finite coordinate (NaN or infinity)");
    for (std::size_t i = 0; i < mesh.points.size(); ++i) {
        const auto& x = mesh.points[i];
        if (!std::isfinite(x[0]) || !std::isfinite(x[1]) || !std::isfinite(x[2])) {
            std::ostringstream os;
            os << "point " << i << " = (" << x[0] << ", " << x[1] << ", " << x[2] << ")";
            p.add(os.str());
        }
    }
    p.throw_if_any();
}

void check_indices(const TetMesh& mesh) {
    const auto n = static_cast<std::int64_t>(mesh.points.size());
    {
        Problems p(mesh, "tetrahedra with a node index out of range [0, " + std::to_string(n) + ")");
        for (std::size_t t = 0; t < mesh.tets.size(); ++t)
            for (auto v : mesh.tets[t])
                if (v < 0 || v >= n) {
                    p.add(tet_string(t, mesh.tets[t]));
                    break;
                }
        p.throw_if_any();
    }
    Problems p(mesh, "tetrahedra that repeat a vertex");
    for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
        auto v = mesh.tets[t];
        std::sort(v.begin(), v.end());
        if (std::adjacent_find(v.begin(), v.end()) != v.end())
            p.add(tet_string(t, mesh.tets[t]));
    }
    p.throw_if_any();
}

/// Coincident points: sort by coordinates and compare neighbours exactly. Two in use crack the
/// mesh (an error); a duplicate no tet uses is a warning. Then the points no tet uses (a warning).
void check_points_in_use(const TetMesh& mesh, const std::string& src, ValidateReport& report) {
    std::vector<std::uint8_t> used(mesh.points.size(), 0);
    for (const auto& t : mesh.tets)
        for (auto v : t)
            used[static_cast<std::size_t>(v)] = 1;
    {
        std::vector<std::int32_t> order(mesh.points.size());
        std::iota(order.begin(), order.end(), 0);
        std::sort(order.begin(), order.end(),
                  [&](auto a, auto b) { return mesh.points[a] < mesh.points[b]; });
        Problems cracks(mesh,
                        "groups of coincident points used by different tetrahedra: the mesh is cracked there "
                        "(merge the points before baking)");
        std::size_t warned = 0;
        for (std::size_t i = 0; i < order.size();) {
            std::size_t j = i + 1;
            while (j < order.size() && mesh.points[order[j]] == mesh.points[order[i]])
                ++j;
            if (j - i > 1) {
                std::size_t in_use = 0;
                std::ostringstream os;
                os << "points";
                for (std::size_t k = i; k < j; ++k) {
                    in_use += used[order[k]];
                    os << ' ' << order[k];
                }
                const auto& x = mesh.points[order[i]];
                os << " at (" << x[0] << ", " << x[1] << ", " << x[2] << ")";
                if (in_use > 1)
                    cracks.add(os.str());
                else if (warned++ < max_listed)
                    report.warnings.push_back(src + ": duplicate " + os.str() +
                                              ": only one is used by tetrahedra, so the mesh is not cracked");
            }
            i = j;
        }
        cracks.throw_if_any();
    }
    std::size_t unused = 0;
    std::int32_t first = -1;
    for (std::size_t i = 0; i < used.size(); ++i)
        if (!used[i]) {
            if (first < 0)
                first = static_cast<std::int32_t>(i);
            ++unused;
        }
    if (unused > 0)
        report.warnings.push_back(src + ": " + std::to_string(unused) +
                                  " points are used by no tetrahedron (first: point " +
                                  std::to_string(first) + "); they get no mass and stay where they are");
}

/// Volumes and orientation by the exact predicate: out of double range, flat or inverted (the
/// inverted ones swapped back when `options.reorient`).
void check_volumes(TetMesh& mesh, const ValidateOptions& options, ValidateReport& report) {
    Problems flat(
        mesh, "tetrahedra of zero or near-zero volume (|V| / longest edge³ < " + [&] {
            std::ostringstream os;
            os << options.min_relative_volume;
            return os.str();
        }() + ")");
    Problems inverted(mesh,
                      "inverted tetrahedra (negative orientation; stab-prep --reorient swaps two "
                      "vertices of each)");
    Problems out_of_range(mesh,
                          "tetrahedra too large or too small for double precision (the volume or the "
                          "longest edge cubed overflows or underflows: rescale the mesh, e.g. to metres)");
    for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
        auto& v = mesh.tets[t];
        const auto& a = mesh.points[v[0]];
        const auto& b = mesh.points[v[1]];
        const auto& c = mesh.points[v[2]];
        const auto& d = mesh.points[v[3]];
        const int sign = orientation_sign(a, b, c, d);
        double longest2 = 0;
        const std::array<double, 3>* pts[4] = {&a, &b, &c, &d};
        for (int i = 0; i < 4; ++i)
            for (int j = i + 1; j < 4; ++j) {
                double l2 = 0;
                for (int k = 0; k < 3; ++k)
                    l2 += ((*pts[j])[k] - (*pts[i])[k]) * ((*pts[j])[k] - (*pts[i])[k]);
                longest2 = std::max(longest2, l2);
            }
        const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        const double w1[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        const double w2[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
        const double six_v = u[0] * (w1[1] * w2[2] - w1[2] * w2[1]) - u[1] * (w1[0] * w2[2] - w1[2] * w2[0]) +
                             u[2] * (w1[0] * w2[1] - w1[1] * w2[0]);
        const double longest3 = longest2 * std::sqrt(longest2);
        const double rel = std::abs(six_v) / 6.0 / longest3;
        if (sign != 0 && (!std::isnormal(longest3) || !std::isfinite(six_v) || !std::isfinite(longest2))) {
            std::ostringstream os;
            os << tet_string(t, v) << ": longest edge³ = " << longest3 << " m³, 6V = " << six_v << " m³";
            out_of_range.add(os.str());
        } else if (sign == 0 || !(rel >= options.min_relative_volume)) {
            std::ostringstream os;
            os << tet_string(t, v) << ": " << (sign == 0 ? flat_words : "V / longest edge³ = ");
            if (sign != 0)
                os << rel;
            flat.add(os.str());
        } else if (sign < 0) {
            if (options.reorient) {
                std::swap(v[2], v[3]);
                ++report.reoriented;
            } else {
                inverted.add(tet_string(t, v));
            }
        }
    }
    out_of_range.throw_if_any();
    flat.throw_if_any();
    inverted.throw_if_any();
}

}  // namespace

// sizes → finite points → indices → points in use → volumes and orientation → faces
ValidateReport validate(TetMesh& mesh, const ValidateOptions& options) {
    ValidateReport report;
    const std::string src = mesh.source.empty() ? "mesh" : mesh.source;
    check_sizes(mesh, src);
    check_finite_points(mesh);
    check_indices(mesh);
    check_points_in_use(mesh, src, report);
    check_volumes(mesh, options, report);
    check_faces(mesh, src, report);
    return report;
}

}  // namespace stab::bake
