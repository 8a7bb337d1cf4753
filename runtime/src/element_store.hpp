// SPDX-License-Identifier: MIT
#pragma once
// Writing one element into the force loop's stores (SIMD lanes for unfiltered elements, the
// scalar list for filtered ones): used at creation and again for the elements a cut changes.

#include <cstddef>

#include "stab/core/model.hpp"
#include "stab/element/element.hpp"

#include "forces.hpp"

namespace stab::runtime::detail {

/// Rest corners of element e of the model (3 × 4, m).
element::Corners rest_corners(const Model& model, std::size_t e);

/// Write element e into lane `slot` (block slot / lanes, lane slot % lanes): corners, ∇N1..3,
/// volume. The quaternion is left alone. False (nothing written) for a non-positive rest volume.
bool fill_lane(ElementBlocks& blocks, std::size_t slot, const Model& model, std::size_t e);

/// Make lane `slot` a padding lane (zero volume and gradients, node 0, identity rotation).
void clear_lane(ElementBlocks& blocks, std::size_t slot);

/// Write element e as filtered element i: corners, ∇N1..3, rest corners (not K'e, not the rotation).
void fill_filtered(FilteredElements& filtered, std::size_t i, const Model& model, std::size_t e);

/// Replace each stored stiffness K by ½(K + Kᵀ), symmetric to the bit. A baked or assembled
/// 12 × 12 stiffness is symmetric only to rounding; the energy ½ uᵀ K u has the gradient
/// ½(K + Kᵀ) u, and the kernels take a row of K for its column (forces.cpp).
void symmetrize_stiffness(FilteredElements& filtered);

/// Make every filtered element's rotation come from its patch (FilteredElements::patch_offset):
/// the corners of the model's elements that share a node with it (within the node's fan: the
/// elements around it reached through shared faces), weighted by nodal mass. Called again after
/// a cut changes the elements.
void build_rotation_patches(FilteredElements& filtered, const Model& model);

/// Make every filtered element a group of its own whose patch is its four corners
/// (FilteredRotation::corners). Called again after a cut changes the elements.
void build_corner_patches(FilteredElements& filtered, const Model& model);

}  // namespace stab::runtime::detail
