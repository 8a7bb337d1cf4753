// SPDX-License-Identifier: MIT
#pragma once
/// Splitting a tet at points on its edges: the one scheme shared by the offline cut cube
/// (stab::bake::cut_cube_mesh) and the runtime's cut (docs/cutting.md).
///
/// Why successive bisection: a tet whose edges carry new points is cut by bisecting it at one
/// point after the other, in the increasing order of the points' node indices; each bisection
/// at a point p of edge (a, b) replaces every current piece that has both a and b by the two
/// pieces with a, respectively b, replaced by p. This
/// - keeps neighbours conforming without any diagonal rule: a shared face is split by the
///   bisections at the points on its own edges only, in the same global order on both sides;
/// - handles every case with one rule: a plane crossing a tet (1|3: 4 pieces, 2|2: 6 pieces,
///   one corner on the plane: 3, two corners: 2; the same counts as the classical templates)
///   and a tet at the front of a partial cut that carries points on only some of its edges;
/// - never flips a piece: replacing a corner by a point strictly inside an edge from it scales
///   the volume by the point's fraction along the edge, so orientation is kept and the pieces'
///   volumes add up to the tet's.
/// A plane split leaves every piece with corners on one side of the plane (plus the plane's own
/// points): a piece with corners on both sides would contain a crossed edge, and every piece
/// that held one was bisected.

#include <array>
#include <cstdint>
#include <vector>

namespace stab::element {

/// A tet as four node indices.
using TetNodes = std::array<std::int32_t, 4>;

/// A point on a tet edge: the edge's end nodes and the node index of the point.
struct EdgePoint {
    std::int32_t a = 0;
    std::int32_t b = 0;
    std::int32_t point = 0;  ///< node index of the new point; bisections run in increasing order of it
};

/// Pieces of `tet` after bisecting it at `points` (each on one of the tet's six edges, in any
/// order, at most one per edge). Appends the pieces to `out` with the tet's orientation (a
/// positively oriented tet gives positively oriented pieces when every point lies strictly
/// inside its edge). With no points, appends the tet itself.
void split_tet(const TetNodes& tet, std::vector<EdgePoint> points, std::vector<TetNodes>& out);

}  // namespace stab::element
