// SPDX-License-Identifier: MIT
#include "inverted.hpp"

#include "stab/element/element.hpp"

namespace stab::tools {

namespace {

bool inverted_at(std::span<const double> x, std::span<const std::int32_t> tets, std::size_t e) {
    element::Corners c;
    for (int j = 0; j < 4; ++j) {
        const auto i = static_cast<std::size_t>(tets[4 * e + static_cast<std::size_t>(j)]);
        c.col(j) = element::Vec3(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
    }
    return !(element::signed_volume(c) > 0);
}

}  // namespace

void mark_inverted(std::span<const double> x, std::span<const std::int32_t> tets,
                   std::vector<std::uint8_t>& flags) {
    const std::size_t t = tets.size() / 4;
    flags.resize(t, 0);
    for (std::size_t e = 0; e < t; ++e)
        if (inverted_at(x, tets, e))
            flags[e] = 1;
}

std::size_t count_inverted(std::span<const double> x, std::span<const std::int32_t> tets) {
    std::size_t n = 0;
    for (std::size_t e = 0; e < tets.size() / 4; ++e)
        n += inverted_at(x, tets, e) ? 1 : 0;
    return n;
}

}  // namespace stab::tools
