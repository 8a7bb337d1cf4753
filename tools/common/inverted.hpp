// SPDX-License-Identifier: MIT
#pragma once
// Inverted elements at given positions: the tools' one count of them (stab-bench's "inverted"
// column, stab-run's note on a run that failed while elements were inverted). A corotated
// linear model has no stable explicit step on inverting elements (docs/stability.md,
// "Inverted elements"), so the count tells a run that failed for that from one whose step was
// too large.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace stab::tools {

/// Per element, 1 when its signed volume at `positions` (#nodes × 3) is ≤ 0 or not a number;
/// ORed into `flags` (resized to #tets; tets: #tets × 4).
void mark_inverted(std::span<const double> positions, std::span<const std::int32_t> tets,
                   std::vector<std::uint8_t>& flags);

/// The number of elements whose signed volume at `positions` is ≤ 0 or not a number.
std::size_t count_inverted(std::span<const double> positions, std::span<const std::int32_t> tets);

}  // namespace stab::tools
