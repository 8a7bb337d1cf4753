// SPDX-License-Identifier: MIT
#pragma once
/// Cutting a running simulation (docs/cutting.md): the cut surfaces, their settings and what a
/// cut reports. Plain data, standard library only.
///
/// Cuts are given in rest coordinates (the body's material frame, where the mesh was baked):
/// the split is decided on the rest mesh, and the new nodes take the current positions and
/// velocities interpolated along their edges, so the deformed body is cut where its material
/// is. The time step never changes: the elements a cut creates are bounded, filtered and
/// constrained against the same clamp limit as the baked ones.

#include <array>
#include <cstddef>
#include <vector>

#include "stab/core/types.hpp"

namespace stab::runtime {

/// A plane n·X = offset (rest coordinates), optionally bounded by a box: then only the tets
/// whose section by the plane meets the box are cut, and the parts separate only there.
struct CutPlane {
    Vec3d normal{0, 0, 1};   ///< any length, not zero
    double offset = 0;       ///< m·|n|: the plane is normal·X = offset
    bool bounded = false;    ///< true: restrict the cut to [box_min, box_max]
    Vec3d box_min{0, 0, 0};  ///< m
    Vec3d box_max{0, 0, 0};  ///< m
};

/// A triangle of a swept blade (rest coordinates): the tets whose section by the triangle's
/// plane meets the triangle are cut.
struct CutTriangle {
    Vec3d a{0, 0, 0};  ///< m
    Vec3d b{0, 0, 0};  ///< m
    Vec3d c{0, 0, 0};  ///< m
};

/// How a cut is made.
struct CutSettings {
    /// Snap distance relative to the model's typical edge: a node closer to the cut plane than
    /// snap × typical edge is taken to lie on it (the cut goes through it, it does not move),
    /// so no new node comes closer than that to an existing one along an edge and no element of
    /// zero volume is made. Typical 1e-3 (slivers of relative height ≥ 1e-3); 0..0.1.
    double snap = 1e-3;
    /// Filter and constrain new elements above the clamp limit (the paper's method). false: the
    /// new elements stay unfiltered and the step may need lowering (Simulation::set_dt), as the
    /// reference of stab-bench does.
    bool filter = true;
};

/// What one cut did.
struct CutReport {
    std::size_t crossed_elements = 0;  ///< elements split (crossed by the surface or at its front)
    std::size_t new_elements = 0;  ///< pieces appended (the first piece of a split element keeps its index)
    std::size_t edge_nodes = 0;    ///< new nodes on crossed edges
    std::size_t duplicated_nodes = 0;   ///< copies made so that the parts separate
    std::size_t separated_faces = 0;    ///< faces on the cut whose two sides were separated
    std::size_t rebaked_elements = 0;   ///< elements whose kernels ran again (new and changed)
    std::size_t newly_filtered = 0;     ///< of those, filtered
    std::size_t filtered_elements = 0;  ///< filtered elements after the cut
    std::size_t constraints = 0;        ///< constraints after the cut
    bool treatment_rebuilt = false;     ///< the filtered treatment (projection) was rebuilt
    double omega2_max_unfiltered = 0;  ///< 1/s², largest bound of the re-baked elements left unfiltered (≤
                                       ///< the clamp limit when filtering)
    double seconds_topology = 0;       ///< s: search, split, separation, masses
    double seconds_kernels =
        0;  ///< s: element kernels of the new and changed elements, and the element stores
    double seconds_treatment = 0;  ///< s: rebuilding the filtered treatment (constraints, CHOLMOD analysis)
};

}  // namespace stab::runtime
