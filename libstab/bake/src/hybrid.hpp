// SPDX-License-Identifier: MIT
#pragma once
// The hybrid treatment's per-element choice (docs/accuracy.md, "Hybrid").
//
// Why a second pass after the certified selection: the selection finds the fewest elements that
// must be treated; only then is it known which of them are worth the implicit solve. Each
// selected element whose μe is above the accepted limit can instead have its corners' masses
// raised by the factor se = μe / accepted, which brings its own μe to the limit; its cost is the
// relative mass added, se − 1. The cost model gives an element mass when se − 1 ≤ the setting
// `hybrid_mass_limit`. The element's own μe does not see its neighbours, so the whole model's
// Lanczos estimate decides: while it is above the limit, every mass element's factor is raised
// by their ratio and those pushed past the cost limit go back to the implicit treatment.

#include <cstdint>
#include <span>
#include <vector>

#include "stab/bake/spectrum.hpp"

namespace stab::bake::detail {

/// What the hybrid pass decided.
struct HybridChoice {
    std::vector<std::uint8_t> mass;  ///< per selected candidate: 1 = mass added, 0 = implicit
    std::vector<double> factor;      ///< #nodes: node mass multiplier F ≥ 1 (1: nothing added)
    double certified_lambda = 0;     ///< 1/s², the accepted estimate of the final model
    int lanczos_runs = 0;
    std::size_t mass_elements = 0;
};

/// `op`: the certificate operator over the physical masses, with no correction set;
/// `tets`: #tets × 4; `selected`: the selected candidates' element indices in ranking order;
/// `mu`: their μe (1/s²); `corrections`: their −ΔKe; `lambda_selected`: the accepted estimate
/// with all of them implicit; `accept`: (1 − margin)·ω²_limit; `mass_limit`: the cost model's
/// bound on se − 1. Leaves `op` with the chosen corrections and masses.
HybridChoice choose_hybrid(ScaledStiffness& op, std::span<const std::int32_t> tets, std::size_t nodes,
                           std::span<const std::int32_t> selected, std::span<const double> mu,
                           const std::vector<element::Mat12>& corrections, double lambda_selected,
                           double accept, double mass_limit, const LanczosSettings& lanczos);

/// What the element-bound hybrid decided (docs/accuracy.md, "Hybrid on the element bound").
struct ElementBoundChoice {
    std::vector<std::uint8_t> mass;  ///< per candidate: 1 = mass added, 0 = implicit
    std::vector<double> added;       ///< #nodes, kg added at each node (fixed ones too)
    std::size_t mass_elements = 0;
};

/// The element-bound hybrid: each candidate e (ω²e above `limit`, ω²e its bound over its own
/// corner mass me) can have its element mass scaled by se = ω²e / limit, i.e. (se − 1)·me added
/// at each corner, which brings its own bound to the limit; the element bound then
/// certifies the whole model with no estimate. Candidates are taken by increasing relative
/// cost (added mass over the lightest free corner's physical mass) and get mass while no free
/// node's added mass passes `mass_limit` × its physical mass (a fixed node's mass costs nothing
/// and has no budget); the rest get the implicit
/// treatment. `tets`: #tets × 4; `node_mass`: the physical lumped masses; `fixed`: empty or
/// #nodes; `candidates`, `omega2`, `corner_mass`: per candidate.
ElementBoundChoice choose_element_bound_hybrid(
    std::span<const std::int32_t> tets, std::span<const double> node_mass,
    std::span<const std::uint8_t> fixed, std::span<const std::int32_t> candidates,
    std::span<const double> omega2, std::span<const double> corner_mass, double limit, double mass_limit);

}  // namespace stab::bake::detail
