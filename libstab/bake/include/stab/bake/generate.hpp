// SPDX-License-Identifier: MIT
#pragma once
/// Mesh generators for samples, tests and benchmarks: meshes whose shape we know exactly.
/// Every generated tet is positively oriented.

#include <array>

#include "stab/core/types.hpp"

namespace stab::bake {

/// A box [0, size]³ split into n × n × n cubes of six tets each (Kuhn / Freudenthal
/// subdivision: all tets congruent, dihedral angles 45°, 60°, 90°). 6 n³ tets, (n+1)³ nodes.
/// `size` in metres.
TetMesh cube_mesh(int n, double size = 1.0);

/// A box with nx × ny × nz cells of edge `cell` (m), same subdivision as cube_mesh.
TetMesh box_mesh(int nx, int ny, int nz, double cell);

/// The default plane of cut_cube_mesh for a unit cube: n·x = d with n = (0.061, 0.037, 1),
/// d = 0.5607 (= 0.5 + 0.049, the tilt's drop at the centre, + 0.0117): slightly tilted, through
/// the cube's middle, about a hundredth of a metre above the node layer z = 0.5 at the centre, so
/// that it passes close to many nodes (the closest at 0.0003 m). Scale d by the size for another.
inline constexpr std::array<double, 4> default_cut_plane{0.061, 0.037, 1.0, 0.5607};

/// cube_mesh(n, size) carrying the elements a cut produces, without separating anything:
/// every tet that the plane n·x = d (plane = {nx, ny, nz, d}, n need not be unit) crosses is
/// split along it. The plane's intersections with the crossed edges become new nodes, one per
/// edge (shared by every tet around the edge, so the mesh stays conforming); each crossed tet
/// is split by successive bisection at its edges' points (stab/element/split.hpp, the scheme
/// of the runtime's cut): a tet with one vertex on one side becomes 4 tets, one with two on
/// each side 6, one with vertices on the plane 3 or 2; neighbouring faces match. Sides come
/// from the exact predicate element::plane_side. Snap: a node within 1e-9·size of the
/// plane is taken to lie on it (its edges are not cut), so no new node comes within 1e-9·size
/// of an existing one. Pieces flatter than validate accepts (|V| ≤ 1e-13 · longest edge³,
/// possible only for a plane that passes just beyond the snap distance of a node) are dropped.
/// Every tet is positively oriented. Nodes 0 .. (n+1)³-1 are cube_mesh's, then the new ones.
TetMesh cut_cube_mesh(int n = 6, double size = 1.0, std::array<double, 4> plane = default_cut_plane);

/// The stack of wedges of the paper's section 6.1: six wedge tets around one short vertical
/// edge (length `edge / edge_ratio`, centred at the origin), their five other edges about
/// `edge` long, encompassed on every side by 24 well-shaped tets: a hexagonal bipyramid (apexes
/// at height ±edge) covers the wedges' faces, and one near-regular tet stands on each of the
/// bipyramid's twelve outer faces. Every face of a wedge is shared. 30 tets, 22 nodes.
/// Nodes 0 and 1 are the short edge's ends (bottom, top), 2..7 the ring, 8 and 9 the top and
/// bottom apex, 10..21 the outer points.
TetMesh wedge_stack(double edge_ratio = 19.0, double edge = 1.0);

}  // namespace stab::bake
