// SPDX-License-Identifier: MIT
#include "stab/element/split.hpp"

#include <algorithm>

namespace stab::element {

void split_tet(const TetNodes& tet, std::vector<EdgePoint> points, std::vector<TetNodes>& out) {
    std::sort(points.begin(), points.end(),
              [](const EdgePoint& p, const EdgePoint& q) { return p.point < q.point; });
    const std::size_t first = out.size();
    out.push_back(tet);
    for (const EdgePoint& p : points) {
        const std::size_t end = out.size();
        for (std::size_t k = first; k < end; ++k) {
            int ia = -1, ib = -1;
            for (int i = 0; i < 4; ++i) {
                if (out[k][static_cast<std::size_t>(i)] == p.a)
                    ia = i;
                if (out[k][static_cast<std::size_t>(i)] == p.b)
                    ib = i;
            }
            if (ia < 0 || ib < 0)
                continue;
            TetNodes other = out[k];
            other[static_cast<std::size_t>(ib)] = p.point;   // the half at a
            out[k][static_cast<std::size_t>(ia)] = p.point;  // the half at b
            out.push_back(other);
        }
    }
}

}  // namespace stab::element
