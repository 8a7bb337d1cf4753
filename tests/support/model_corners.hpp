// SPDX-License-Identifier: MIT
#pragma once
// The rest corners of one element of a baked model, for tests that rebuild Ke from the model.

#include <cstddef>

#include "stab/core/model.hpp"
#include "stab/element/element.hpp"

namespace stab::test {

/// Corner k of element e in column k (m), from the model's rest positions.
inline element::Corners corners(const stab::Model& m, std::size_t e) {
    element::Corners c;
    for (std::size_t k = 0; k < 4; ++k)
        for (std::size_t a = 0; a < 3; ++a)
            c(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(k)) =
                m.rest_positions[3 * static_cast<std::size_t>(m.tets[4 * e + k]) + a];
    return c;
}

}  // namespace stab::test
