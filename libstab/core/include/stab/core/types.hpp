// SPDX-License-Identifier: MIT
#pragma once
/// Core vocabulary shared by every stab module: meshes, materials, shape classes and
/// constraint kinds. Standard library only, so that the cache format and the runtime can use
/// it without pulling in Eigen, VTK or CGAL.

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace stab {

/// The one 3-vector of plain-data APIs: x, y, z, in the unit of the field that holds it. The
/// core, the formats, the runtime's public headers and the tools' scenes all spell a point, a
/// velocity or a normal so, and so do the arrays that cross into Python. Why a plain array and
/// not Eigen's Vector3d: these headers are standard library only, so that an embedder of the
/// runtime or a reader of a mesh file never compiles Eigen. Eigen's Vector3d (stab::element::Vec3,
/// stab/element/element.hpp) is the element kernels' math type only and stays inside their
/// code; it never appears in a plain-data API.
using Vec3d = std::array<double, 3>;

/// A tetrahedral mesh as read from a file. Rest positions in metres; a tet (i,j,k,l) is
/// positively oriented when (xj-xi)·((xk-xi)×(xl-xi)) > 0.
struct TetMesh {
    std::vector<Vec3d> points;                      ///< #points × 3, metres
    std::vector<std::array<std::int32_t, 4>> tets;  ///< #tets × 4, indices into points
    std::vector<std::uint8_t> fixed;                ///< #points or empty: 1 where the file marks a node fixed
    std::string source;                             ///< file the mesh came from (for messages)
};

/// Isotropic linear elastic material.
struct Material {
    double young_modulus = 1.0e4;  ///< E, Pa; soft tissue ~1e4, rubber ~1e6, steel ~2e11
    double poisson_ratio = 0.3;    ///< ν, dimensionless, in (-1, 0.5)
    double density = 1000.0;       ///< ρ, kg/m³; water 1000
};

/// Geometric shape class of a tetrahedron (Bern, Chew, Eppstein, Ruppert 1995).
/// The numeric codes are stored in caches and in the `shape_class` cell array: never renumber.
enum class ShapeClass : std::uint8_t {
    well_shaped = 0,  ///< no short edge, no tiny height, dihedral angles away from 0° and 180°
    small = 1,        ///< well-shaped but small against the mesh's typical element
    needle = 2,       ///< three vertices close together: one short face
    wedge = 3,        ///< one short edge
    spindle = 4,      ///< one short edge and a vertex near the opposite edge's line
    sliver = 5,       ///< four nearly coplanar vertices, two crossing edges
    cap = 6,          ///< one vertex near the interior of the opposite face
};
inline constexpr int shape_class_count = 7;

/// Name of a shape class as written in `shape_class_names` and in summaries.
constexpr std::string_view shape_class_name(ShapeClass c) {
    constexpr std::string_view names[] = {"well_shaped", "small",  "needle", "wedge",
                                          "spindle",     "sliver", "cap"};
    const auto i = static_cast<unsigned>(c);
    return i < shape_class_count ? names[i] : std::string_view{"unknown"};
}

/// Which constraints rigidify a filtered element (docs/shape-classes.md).
/// The numeric codes are stored in caches and in the `constraint_kind` cell array: never renumber.
enum class ConstraintKind : std::uint8_t {
    none = 0,             ///< unfiltered, or filtered with constraints switched off
    shortest_edge = 1,    ///< wedge: one edge constraint on the shortest edge
    three_edges = 2,      ///< needle: the three edges of the short face
    whole_element = 3,    ///< small, spindle, sliver, or several filtered modes: all six edges
    shortest_height = 4,  ///< cap: the height from the apex to its opposite face
    volume = 5,           ///< one volume constraint (optional rule)
    modal = 6,            ///< one constraint per clamped mode (beyond the paper)
};
inline constexpr int constraint_kind_count = 7;

constexpr std::string_view constraint_kind_name(ConstraintKind k) {
    constexpr std::string_view names[] = {
        "none", "shortest_edge", "three_edges", "whole_element", "shortest_height", "volume", "modal"};
    const auto i = static_cast<unsigned>(k);
    return i < constraint_kind_count ? names[i] : std::string_view{"unknown"};
}

/// What replaces the stiffness that the filter removed from the filtered elements
/// (ΔKe = Ke − K'e, docs/accuracy.md). Stored in caches: never renumber.
enum class Treatment : std::uint8_t {
    class_constraints = 0,  ///< the paper: constraints chosen by shape class, fast projection
    modal_constraints = 1,  ///< one constraint per clamped mode, fast projection (beyond the paper)
    implicit = 2,           ///< ΔK integrated linearly implicitly (beyond the paper)
    none = 3,               ///< nothing: the filter alone (the ablation)
    /// per element, mass added to its corners or the implicit treatment, by a cost model, and
    /// certified as a whole (docs/accuracy.md, "Hybrid"); the runtime steps it as `implicit`
    hybrid = 4,
};
inline constexpr int treatment_count = 5;

constexpr std::string_view treatment_name(Treatment t) {
    constexpr std::string_view names[] = {"class-constraints", "modal-constraints", "implicit", "none",
                                          "hybrid"};
    const auto i = static_cast<unsigned>(t);
    return i < treatment_count ? names[i] : std::string_view{"unknown"};
}

/// Which elements are filtered. Stored in caches: never renumber.
enum class FilterSelection : std::uint8_t {
    element_bound = 0,  ///< the paper: every element whose own bound ω²e exceeds the limit
    certified =
        1,  ///< the fewest, in decreasing global cost μe, for which a global Lanczos estimate certifies Δt
};
inline constexpr int selection_count = 2;

constexpr std::string_view selection_name(FilterSelection s) {
    constexpr std::string_view names[] = {"element-bound", "certified"};
    const auto i = static_cast<unsigned>(s);
    return i < selection_count ? names[i] : std::string_view{"unknown"};
}

/// Per-element geometric measures the classified mesh shows (docs/mesh-formats.md), computed by
/// the bake from the rest positions. Every vector is #tets long, in the mesh's element order.
struct ElementMeasures {
    std::vector<double> volume;            ///< m³, positive for a positively oriented tet
    std::vector<double> min_dihedral_deg;  ///< smallest of the six dihedral angles, degrees
    std::vector<double> max_dihedral_deg;  ///< largest of the six dihedral angles, degrees
    std::vector<double> edge_ratio;  ///< longest / shortest edge, >= 1 (Verdict's and ParaView's edge ratio)
};

/// Explicit integrators of the runtime. The first two have stability radius c = 2 when
/// undamped; the fourth-order one c = √12 at two stiffness products a step.
enum class Integrator : std::uint8_t {
    symplectic_euler = 0,  ///< v += Δt M⁻¹f(x); x += Δt v
    stormer_verlet = 1,    ///< velocity Verlet (kick-drift-kick)
    /// Velocity Verlet on the modified acceleration â = a − (Δt²/12) M⁻¹K a (the modified-
    /// equation correction of central differences, Dablain 1986): fourth order for undamped
    /// linear motion, c = √12; mass damping by exact decay factors around the step
    /// (docs/accuracy.md, "Fourth-order integrator").
    fourth_order = 2,
    /// Linearly implicit backward Euler: one Newton step of implicit Euler a step on the
    /// warped-stiffness tangent R K Rᵀ at the step's start, (M(1 + αΔt) + Δt²K_rot) Δv =
    /// Δt (f − Δt K_rot v − αM v + M g), solved by a warm-started, Jacobi-preconditioned CG;
    /// what SOFA's EulerImplicitSolver and Vega FEM's ImplicitBackwardEuler do. Stable at any
    /// step (c = ∞) and dissipative: first order, its damping shows as error (docs/stab-bench.md).
    backward_euler = 3,
};

}  // namespace stab
