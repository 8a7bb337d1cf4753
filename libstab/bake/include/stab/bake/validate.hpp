// SPDX-License-Identifier: MIT
#pragma once
/// Validation of a tetrahedral mesh before any work (docs/stab-prep.md). Every problem is reported with
/// the file, the cell or point index and what is wrong. Orientation and degeneracy are decided
/// with CGAL's exact predicates when STAB_WITH_CGAL is on; without CGAL, a floating-point
/// orientation test with a forward error bound is used and a tet it cannot decide is an error.
/// Folds (two tets on the same side of the face they share) and faces of more than two tets are
/// errors too, found combinatorially from the faces of the positively oriented tets.

#include <string>
#include <vector>

#include "stab/core/types.hpp"

namespace stab::bake {

struct ValidateOptions {
    double min_relative_volume =
        1e-13;              ///< |V| / (longest edge)³ below this is near-zero volume: an error
                            ///< (a regular tet has 0.118; double precision keeps ~3 digits at 1e-13)
    bool reorient = false;  ///< swap two corners of inverted tets instead of failing
};

/// Findings that are not errors.
struct ValidateReport {
    std::vector<std::string> warnings;  ///< unreferenced points, duplicate points that do not crack the mesh,
                                        ///< tets that touch the rest only at a vertex or an edge
    std::size_t reoriented = 0;         ///< tets whose orientation was flipped (reorient option)
};

/// Check `mesh` (and reorient it in place when asked). Throws stab::Exception naming mesh.source,
/// the index and the problem on the first error; lists the first few of each kind.
ValidateReport validate(TetMesh& mesh, const ValidateOptions& options = {});

}  // namespace stab::bake
