#pragma once
/// Mesh generators for samples, tests and benchmarks: meshes whose shape we know exactly.
/// Every generated tet is positively oriented.

#include "stab/core/types.hpp"

namespace stab::bake {

/// A box [0, size]³ split into n × n × n cubes of six tets each (Kuhn / Freudenthal
/// subdivision: all tets congruent, dihedral angles 45°, 60°, 90°). 6 n³ tets, (n+1)³ nodes.
/// `size` in metres.
TetMesh cube_mesh(int n, double size = 1.0);

/// A box with nx × ny × nz cells of edge `cell` (m), same subdivision as cube_mesh.
TetMesh box_mesh(int nx, int ny, int nz, double cell);

/// The stack of wedges of the paper's section 6.1: six wedge tets around one short vertical
/// edge (length `edge / edge_ratio`, centred at the origin), their five other edges about
/// `edge` long, encompassed on every side by 24 well-shaped tets: a hexagonal bipyramid (apexes
/// at height ±edge) covers the wedges' faces, and one near-regular tet stands on each of the
/// bipyramid's twelve outer faces. Every face of a wedge is shared. 30 tets, 22 nodes.
/// Nodes 0 and 1 are the short edge's ends (bottom, top), 2..7 the ring, 8 and 9 the top and
/// bottom apex, 10..21 the outer points.
TetMesh wedge_stack(double edge_ratio = 19.0, double edge = 1.0);

}  // namespace stab::bake
