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
/// `edge` long, encompassed on every side by 36 well-shaped tets (a top and a bottom apex at
/// height ±edge, and an outer ring), so that every face of a wedge is shared. 42 tets, 16 nodes.
/// Node 0 and 1 are the short edge's ends (bottom, top), 2..7 the inner ring, 8..13 the outer
/// ring, 14 the top apex, 15 the bottom apex.
TetMesh wedge_stack(double edge_ratio = 19.0, double edge = 1.0);

}  // namespace stab::bake
