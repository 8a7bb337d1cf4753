// SPDX-License-Identifier: MIT
/// Shape classes after Bern, Chew, Eppstein, Ruppert (1995) and the paper's constraint rule.
/// The rule (docs/shape-classes.md) uses only permutation-invariant quantities: the set of short
/// edges and the clusters of corners they join, the dihedral angles, the heights and whether the
/// foot of the shortest height falls inside its face. It never compares corner indices, so a
/// relabelled tet gets the same class; every threshold is a ratio or an angle, so a rotated or
/// uniformly scaled tet does too.

#include <algorithm>
#include <cmath>
#include <numbers>

#include "stab/element/element.hpp"

namespace stab::element {
namespace {

constexpr double deg = std::numbers::pi / 180.0;

/// Size of the largest group of corners joined by short edges.
int largest_cluster(const std::array<bool, 6>& is_short) {
    std::array<int, 4> parent{0, 1, 2, 3};
    const auto root = [&](int i) {
        while (parent[i] != i)
            i = parent[i];
        return i;
    };
    for (int e = 0; e < 6; ++e)
        if (is_short[e])
            parent[root(edge_nodes[e][0])] = root(edge_nodes[e][1]);
    std::array<int, 4> size{};
    for (int i = 0; i < 4; ++i)
        ++size[root(i)];
    return *std::max_element(size.begin(), size.end());
}

/// Whether the foot of corner i's height lies inside its opposite face: exactly when the three
/// dihedral angles at that face's edges are acute.
bool foot_inside(const Geometry& g, int i) {
    for (int k = 0; k < 3; ++k)
        if (!(g.dihedral[face_edges[i][k]] < 0.5 * std::numbers::pi))
            return false;
    return true;
}

/// Corner of the shortest height; among (numerically) tied corners the one whose foot falls
/// inside its face, so that the choice does not depend on the corners' order.
int shortest_height_corner(const Geometry& g) {
    const double hmin = *std::min_element(g.height.begin(), g.height.end());
    int best = -1;
    for (int i = 0; i < 4; ++i) {
        if (g.height[i] > hmin * (1.0 + 1e-9))
            continue;
        if (best < 0 || (foot_inside(g, i) && !foot_inside(g, best)))
            best = i;
    }
    return best;
}

/// The face whose longest edge is shortest ("three vertices close together"); ties by perimeter.
int short_face(const Geometry& g) {
    int best = 0;
    double best_max = INFINITY, best_sum = INFINITY;
    for (int i = 0; i < 4; ++i) {
        double m = 0, s = 0;
        for (int k = 0; k < 3; ++k) {
            m = std::max(m, g.edge_length[face_edges[i][k]]);
            s += g.edge_length[face_edges[i][k]];
        }
        if (m < best_max || (m == best_max && s < best_sum)) {
            best = i;
            best_max = m;
            best_sum = s;
        }
    }
    return best;
}

}  // namespace

ShapeClass classify(const Geometry& g, double typical_edge, const ClassifyThresholds& t) {
    const double lmax = *std::max_element(g.edge_length.begin(), g.edge_length.end());
    if (!(lmax > 0))
        return ShapeClass::needle;  // all corners in one point: one cluster

    // 1. Short edges and the clusters of corners they join.
    std::array<bool, 6> is_short{};
    bool any_short = false;
    for (int e = 0; e < 6; ++e) {
        is_short[e] = g.edge_length[e] < t.short_edge_ratio * lmax;
        any_short = any_short || is_short[e];
    }
    if (largest_cluster(is_short) >= 3)
        return ShapeClass::needle;
    if (any_short) {
        // A short edge (a,b) whose corners both lie near the line of the opposite edge (c,d)
        // makes a spindle (c and d are the two tips); otherwise a wedge. The distance of a to
        // line cd is 2·area(a,c,d)/|cd|, and face (a,c,d) is the face opposite b.
        const double near = t.short_edge_ratio * lmax;
        for (int e = 0; e < 6; ++e) {
            if (!is_short[e])
                continue;
            const double lo = g.edge_length[opposite_edge[e]];
            const int a = edge_nodes[e][0], b = edge_nodes[e][1];
            if (2.0 * g.face_area[b] < near * lo && 2.0 * g.face_area[a] < near * lo)
                return ShapeClass::spindle;
        }
        return ShapeClass::wedge;
    }

    // 2. No short edge: bad only through a dihedral near 0° or 180°, i.e. the tet is flat.
    const bool sharp = g.min_dihedral < t.sharp_dihedral_deg * deg;
    const bool flat = g.max_dihedral > t.flat_dihedral_deg * deg;
    if (sharp || flat) {
        // Four nearly coplanar corners: one inside the triangle of the others (cap), or a convex
        // quadrilateral whose diagonals cross (sliver). The foot of the shortest height tells.
        return foot_inside(g, shortest_height_corner(g)) ? ShapeClass::cap : ShapeClass::sliver;
    }

    // 3. Well-shaped; small against the mesh's typical edge.
    if (typical_edge > 0 && lmax < t.small_size_ratio * typical_edge)
        return ShapeClass::small;
    return ShapeClass::well_shaped;
}

ConstraintKind constraint_kind_for(ShapeClass c, int clamped_modes) {
    if (clamped_modes <= 0)
        return ConstraintKind::none;
    if (clamped_modes > 1)
        return ConstraintKind::whole_element;  // several filtered directions
    switch (c) {
        case ShapeClass::needle:
            return ConstraintKind::three_edges;
        case ShapeClass::wedge:
            return ConstraintKind::shortest_edge;
        case ShapeClass::cap:
            return ConstraintKind::shortest_height;
        case ShapeClass::well_shaped:
        case ShapeClass::small:
        case ShapeClass::spindle:
        case ShapeClass::sliver:
            return ConstraintKind::whole_element;
    }
    return ConstraintKind::whole_element;
}

LocalConstraints local_constraints(ConstraintKind k, const Geometry& g) {
    LocalConstraints lc;
    lc.kind = k;
    switch (k) {
        case ConstraintKind::none:
        case ConstraintKind::volume:
        case ConstraintKind::modal:
            break;  // no edge or height: volume uses the corners, modal the modes
        case ConstraintKind::shortest_edge:
            lc.edges[0] = static_cast<int>(std::min_element(g.edge_length.begin(), g.edge_length.end()) -
                                           g.edge_length.begin());
            lc.edge_count = 1;
            break;
        case ConstraintKind::three_edges: {
            const int f = short_face(g);
            for (int i = 0; i < 3; ++i)
                lc.edges[i] = face_edges[f][i];
            lc.edge_count = 3;
            break;
        }
        case ConstraintKind::whole_element:
            for (int e = 0; e < 6; ++e)
                lc.edges[e] = e;
            lc.edge_count = 6;
            break;
        case ConstraintKind::shortest_height:
            lc.apex = shortest_height_corner(g);
            break;
    }
    return lc;
}

}  // namespace stab::element
