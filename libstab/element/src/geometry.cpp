// SPDX-License-Identifier: MIT
/// Geometric measures of one tet. Every quantity is built from cross products of edges that
/// leave one corner and from one determinant, so that a near-degenerate tet gives small but
/// meaningful numbers instead of cancellation noise (angles via atan2, never acos).

#include <algorithm>
#include <cmath>

#include "stab/element/element.hpp"

namespace stab::element {

double signed_volume(const Corners& x) {
    const Vec3 a = x.col(1) - x.col(0);
    const Vec3 b = x.col(2) - x.col(0);
    const Vec3 c = x.col(3) - x.col(0);
    return a.dot(b.cross(c)) / 6.0;
}

Geometry measure(const Corners& x) {
    Geometry g;
    const double six_v = 6.0 * signed_volume(x);
    g.volume = six_v / 6.0;
    const double abs_six_v = std::abs(six_v);

    for (int e = 0; e < 6; ++e)
        g.edge_length[e] = (x.col(edge_nodes[e][1]) - x.col(edge_nodes[e][0])).norm();

    // Interior dihedral at edge (a,b) with the other corners c,d: the angle between the
    // half-planes towards c and d, i.e. between n1 = e×(c−a) and n2 = e×(d−a).
    for (int e = 0; e < 6; ++e) {
        const int a = edge_nodes[e][0], b = edge_nodes[e][1];
        const int c = edge_nodes[opposite_edge[e]][0], d = edge_nodes[opposite_edge[e]][1];
        const Vec3 t = x.col(b) - x.col(a);
        const Vec3 n1 = t.cross(x.col(c) - x.col(a));
        const Vec3 n2 = t.cross(x.col(d) - x.col(a));
        g.dihedral[e] = std::atan2(n1.cross(n2).norm(), n1.dot(n2));
    }

    // Height of corner i: 3|V| / area(face i) = |6V| / |cross of two edges of face i|.
    for (int i = 0; i < 4; ++i) {
        const Vec3 p = x.col(face_corners[i][0]);
        const Vec3 cr = (x.col(face_corners[i][1]) - p).cross(x.col(face_corners[i][2]) - p);
        const double cn = cr.norm();
        g.face_area[i] = 0.5 * cn;
        g.height[i] = cn > 0 ? abs_six_v / cn : 0.0;
    }

    const auto [dmin, dmax] = std::minmax_element(g.dihedral.begin(), g.dihedral.end());
    g.min_dihedral = *dmin;
    g.max_dihedral = *dmax;
    const auto [lmin, lmax] = std::minmax_element(g.edge_length.begin(), g.edge_length.end());
    g.edge_ratio = *lmax > 0 ? *lmin / *lmax : 0.0;
    return g;
}

}  // namespace stab::element
