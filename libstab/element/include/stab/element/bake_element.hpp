#pragma once
/// What the bake computes for one element, as one call: shared by the mesh bake
/// (stab::bake::bake) and by the runtime, which re-bakes the elements a cut creates or changes.
///
/// Why two steps: the bake measures and bounds every element (step 1), then filters only those
/// above the clamp limit (step 2), and the set of filtered elements decides the constraint set,
/// which the caller builds from every filtered element's constraints with
/// `build_constraint_set` (shared edges stored once).

#include <cstdint>
#include <span>
#include <vector>

#include "stab/element/element.hpp"

namespace stab::element {

/// Step 1: geometry, shape class, corner mass and modal bound of one element.
struct ElementBound {
    Geometry geometry;
    ShapeClass shape_class = ShapeClass::well_shaped;
    double corner_mass = 0;  ///< kg, ρVe/4 with the signed volume (negative for an inverted tet)
    double omega2 = 0;       ///< 1/s², λmax(Ke)/me; non-finite or ≤ 0 only for a degenerate tet
};

/// Measure, classify (against `typical_edge`, m) and bound the tet with corners `x`.
/// Throws stab::Error for a tet of zero volume (from the stiffness kernel).
ElementBound bound_element(const Corners& x, const Material& material, double typical_edge,
                           const ClassifyThresholds& thresholds);

/// The constraints one filtered element contributes, with their rest values.
struct ElementConstraints {
    LocalConstraints local;   ///< local edges, or the cap's apex, or the whole element
    double height_squared = 0;///< h0² of the apex (shortest_height), m²
    double six_volume = 0;    ///< 6 V0 (volume), m³
};

/// Step 2: the filtered stiffness and the constraint choice of an element above the limit.
struct ElementFilter {
    Mat12 stiffness;              ///< K'e, N/m, rest frame
    int clamped_modes = 0;        ///< ≥ 1 (an element is filtered because its bound is above the limit)
    ElementConstraints constraints;  ///< kind none when `constraints` is false
};

/// Clamp Ke's modes above me·omega2_limit (omega2_limit in 1/s²) and choose the constraints
/// (the paper's class rule) when `constraints` is true.
ElementFilter filter_element(const Corners& x, const ElementBound& bound, const Material& material,
                             double omega2_limit, bool constraints);

/// The constraints of a filtered element of kind `kind` (as baked), from its corners: what
/// filter_element chose for it.
ElementConstraints element_constraints(const Corners& x, ConstraintKind kind);

/// A constraint set in the layout of the baked model (stab::cache::Model).
struct ConstraintSet {
    std::vector<std::int32_t> edge_nodes;    ///< #edges × 2, a < b, ascending pairs
    std::vector<double> edge_rest;           ///< #edges, l0², m²
    std::vector<std::int32_t> height_nodes;  ///< #heights × 4: face x, y, z, then apex w
    std::vector<double> height_rest;         ///< #heights, h0², m²
    std::vector<std::int32_t> volume_nodes;  ///< #volumes × 4
    std::vector<double> volume_rest;         ///< #volumes, 6 V0, m³
};

/// The constraint set of the filtered elements `tets` (node indices) with their constraints
/// `constraints` (same length): edge constraints shared by several elements are stored once,
/// sorted by node pair; heights and volumes in element order. `rest_positions`: #nodes × 3, m.
ConstraintSet build_constraint_set(std::span<const std::array<std::int32_t, 4>> tets,
                                   std::span<const ElementConstraints> constraints,
                                   std::span<const double> rest_positions);

}  // namespace stab::element
