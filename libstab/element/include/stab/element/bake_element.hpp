// SPDX-License-Identifier: MIT
#pragma once
/// What the bake computes for one element, as one call: shared by the mesh bake
/// (stab::bake::bake) and by the runtime, which re-bakes the elements a cut creates or changes.
///
/// Why separate steps: the bake measures and bounds every element (step 1), filters those above
/// the clamp limit (step 2), selects which of them to keep filtered, and only then chooses their
/// constraints (step 3, for the class treatment); the constraint set follows from every filtered
/// element's constraints with `build_constraint_set` (shared edges stored once).

#include <algorithm>
#include <array>
#include <cstdint>
#include <utility>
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
/// Throws stab::Exception for a tet of zero volume (from the stiffness kernel).
ElementBound bound_element(const Corners& x, const Material& material, double typical_edge,
                           const ClassifyThresholds& thresholds);

/// The constraints one filtered element contributes, with their rest values.
struct ElementConstraints {
    LocalConstraints local;     ///< local edges, or the cap's apex, or the whole element
    double height_squared = 0;  ///< h0² of the apex (shortest_height), m²
    double six_volume = 0;      ///< 6 V0 (volume), m³
};

/// Step 2: clamp Ke's modes above me·omega2_limit (omega2_limit in 1/s²): K'e with Ke's
/// eigenpairs (what the treatments build on: ΔKe, modal constraint vectors).
Filtered filter_element(const Corners& x, const ElementBound& bound, const Material& material,
                        double omega2_limit);

/// Step 3 of the class treatment (the paper's rule): the constraints of a filtered element of
/// class `shape_class` with `clamped_modes` (≥ 1) clamped modes, from its geometry.
ElementConstraints class_constraints(const Geometry& geometry, ShapeClass shape_class, int clamped_modes);

/// The constraints of a filtered element of kind `kind` (as baked), from its corners: what
/// filter_element chose for it.
ElementConstraints element_constraints(const Corners& x, ConstraintKind kind);

/// The constraint set of the filtered elements `tets` (node indices) with their constraints
/// `constraints` (same length), written into `out`'s arrays edge_nodes (#edges × 2, a < b),
/// edge_rest (l0², m²), height_nodes (#heights × 4: face x, y, z, then apex w), height_rest
/// (h0², m²), volume_nodes (#volumes × 4), volume_rest (6 V0, m³) — the layout of the baked
/// model (stab::Model), which is what both callers pass. Edge constraints shared by
/// several elements are stored once, sorted by node pair; heights and volumes in element order.
/// `rest_positions`: #nodes × 3, m.
template <class ConstraintArrays>
void build_constraint_set(std::span<const std::array<std::int32_t, 4>> tets,
                          std::span<const ElementConstraints> constraints,
                          std::span<const double> rest_positions, ConstraintArrays& out) {
    out.edge_nodes.clear();
    out.edge_rest.clear();
    out.height_nodes.clear();
    out.height_rest.clear();
    out.volume_nodes.clear();
    out.volume_rest.clear();
    std::vector<std::pair<std::int32_t, std::int32_t>> edges;
    for (std::size_t f = 0; f < tets.size(); ++f) {
        const auto& v = tets[f];
        const auto& lc = constraints[f].local;
        for (int k = 0; k < lc.edge_count; ++k) {
            const auto a = v[static_cast<std::size_t>(edge_nodes[lc.edges[static_cast<std::size_t>(k)]][0])];
            const auto b = v[static_cast<std::size_t>(edge_nodes[lc.edges[static_cast<std::size_t>(k)]][1])];
            edges.emplace_back(std::min(a, b), std::max(a, b));
        }
        if (lc.kind == ConstraintKind::shortest_height) {
            for (int i = 0; i < 4; ++i)
                if (i != lc.apex)
                    out.height_nodes.push_back(v[static_cast<std::size_t>(i)]);
            out.height_nodes.push_back(v[static_cast<std::size_t>(lc.apex)]);
            out.height_rest.push_back(constraints[f].height_squared);
        } else if (lc.kind == ConstraintKind::volume) {
            out.volume_nodes.insert(out.volume_nodes.end(), v.begin(), v.end());
            out.volume_rest.push_back(constraints[f].six_volume);
        }
    }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    for (const auto& [a, b] : edges) {
        out.edge_nodes.push_back(a);
        out.edge_nodes.push_back(b);
        double l2 = 0;
        for (std::size_t k = 0; k < 3; ++k) {
            const double d = rest_positions[3 * static_cast<std::size_t>(b) + k] -
                             rest_positions[3 * static_cast<std::size_t>(a) + k];
            l2 += d * d;
        }
        out.edge_rest.push_back(l2);
    }
}

}  // namespace stab::element
