// SPDX-License-Identifier: MIT
// The capacitance preconditioner of the implicit treatment's CG (docs/accuracy.md, "The
// capacitance preconditioner").
//
// Why: the system A = M + U Uᵀ is a diagonal mass plus one low-rank term per filtered element,
// U's columns √σΔt Re We (plus the corners' rotation levers) each on its element's four corners.
// Block-Jacobi takes 13 iterations on the 10⁵-tet liver at 7.8 × the global step and 27 at
// 15.6 ×, and the rest-frame factor is exact only where a piece shares one rotation. The
// Woodbury identity inverts A exactly with a factor of the capacitance matrix
// C = I + UᵀM⁻¹U instead: one row per removed mode (1.3 per filtered element on the liver, where
// A has 3 per node), entries only between modes whose elements share a node. Its pattern and
// order are made once; its values and factor are remade from the current columns when the last
// solve needed more than one CG iteration (implicit_cg.cpp), and P applies the columns the factor
// was made from, so that P stays the exact inverse of that step's system. A⁻¹ r = M⁻¹r −
// M⁻¹U C⁻¹ UᵀM⁻¹r costs two passes over the columns and a triangular pair, and the CG starts
// from it. The cost of the factor grows with the largest connected piece of filtered elements,
// so it wins where they are scattered and loses where they merge (docs/accuracy.md).
#include <algorithm>
#include <cstddef>
#include <new>
#include <vector>

#include <Eigen/OrderingMethods>

#include "implicit.hpp"
#include "implicit_capacitance.hpp"

namespace stab::runtime::detail {

bool ImplicitRemovedStiffness::setup_capacitance(std::string& error) noexcept {
    if (m_patch && !m_folded) {
        error =
            "implicit treatment: the capacitance preconditioner needs each filtered element's columns "
            "on its own corners (filtered rotations from the corners or each element's own); with "
            "rotations from the patch use block-jacobi or rest-frame";
        return false;
    }
    // A node under a millionth of the mean mass (find_light_nodes, fixed with the masses): the
    // Woodbury identity takes M⁻¹r and subtracts its stiff part, which on such a node, tied to a
    // stiff removed mode, cancels more digits than its velocity has (the 10⁻¹² sliver's lifted
    // corner, 10⁻¹² of the cube's mass: energy_blow_up at the second step). Such a system keeps
    // the blocks: no factor is made.
    if (!m_light.empty())
        return true;
    try {
        auto cap = std::make_unique<ImplicitCapacitance>();
        const FilteredElements& f = *m_filtered;
        const std::size_t nl = m_nodes.size(), columns = m_wofs[f.count];
        // Each local node's (column, corner) entries, by a count and a fill.
        cap->node_ofs.assign(nl + 1, 0);
        for (std::size_t e = 0; e < f.count; ++e)
            for (std::size_t a = 0; a < 4; ++a)
                if (const std::int32_t la = m_local[4 * e + a]; la >= 0)
                    cap->node_ofs[static_cast<std::size_t>(la) + 1] += m_wofs[e + 1] - m_wofs[e];
        for (std::size_t i = 0; i < nl; ++i)
            cap->node_ofs[i + 1] += cap->node_ofs[i];
        cap->node_column.resize(cap->node_ofs[nl]);
        cap->node_corner.resize(cap->node_ofs[nl]);
        std::vector<std::uint32_t> fill(cap->node_ofs.begin(), cap->node_ofs.end() - 1);
        for (std::size_t e = 0; e < f.count; ++e)
            for (std::size_t a = 0; a < 4; ++a)
                if (const std::int32_t la = m_local[4 * e + a]; la >= 0)
                    for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
                        const std::uint32_t j = fill[static_cast<std::size_t>(la)]++;
                        cap->node_column[j] = m;
                        cap->node_corner[j] = static_cast<std::uint8_t>(a);
                    }
        // C's upper triangle: the diagonal and every pair of columns that meet at a node, in the
        // approximate minimum degree order of C's pattern, so that the factorisation of every
        // solve needs no permutation and no copy (cap->order: a column's row of C).
        auto for_each_pair = [&](auto&& visit) {
            for (std::size_t i = 0; i < nl; ++i)
                for (std::uint32_t p = cap->node_ofs[i]; p < cap->node_ofs[i + 1]; ++p)
                    for (std::uint32_t q = p; q < cap->node_ofs[i + 1]; ++q) {
                        const std::uint32_t mp = cap->order[cap->node_column[p]];
                        const std::uint32_t mq = cap->order[cap->node_column[q]];
                        visit(static_cast<int>(std::min(mp, mq)), static_cast<int>(std::max(mp, mq)));
                    }
        };
        const auto n = static_cast<Eigen::Index>(columns);
        std::vector<Eigen::Triplet<double, int>> entries;
        auto make_pattern = [&](bool symmetric) {
            entries.clear();
            for (std::size_t m = 0; m < columns; ++m)
                entries.emplace_back(static_cast<int>(m), static_cast<int>(m), 0.0);
            for_each_pair([&](int row, int col) {
                entries.emplace_back(row, col, 0.0);
                if (symmetric && row != col)
                    entries.emplace_back(col, row, 0.0);
            });
            cap->c.resize(n, n);
            cap->c.setFromTriplets(entries.begin(), entries.end());
            cap->c.makeCompressed();
        };
        cap->order.resize(columns);
        for (std::size_t m = 0; m < columns; ++m)
            cap->order[m] = static_cast<std::uint32_t>(m);
        make_pattern(true);
        Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> inverse;
        Eigen::AMDOrdering<int>()(cap->c, inverse);
        const Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> forward = inverse.inverse();
        for (std::size_t m = 0; m < columns; ++m)
            cap->order[m] = static_cast<std::uint32_t>(forward.indices()(static_cast<Eigen::Index>(m)));
        make_pattern(false);
        std::vector<Eigen::Triplet<double, int>>().swap(entries);
        const int* outer = cap->c.outerIndexPtr();
        const int* inner = cap->c.innerIndexPtr();
        auto slot_of = [&](int row, int col) {
            const int* it = std::lower_bound(inner + outer[col], inner + outer[col + 1], row);
            return static_cast<std::int32_t>(it - inner);
        };
        cap->diag_slot.resize(columns);
        for (std::size_t m = 0; m < columns; ++m)
            cap->diag_slot[m] = slot_of(static_cast<int>(m), static_cast<int>(m));
        cap->pair_ofs.assign(nl + 1, 0);
        for (std::size_t i = 0; i < nl; ++i) {
            const std::size_t d = cap->node_ofs[i + 1] - cap->node_ofs[i];
            cap->pair_ofs[i + 1] = cap->pair_ofs[i] + static_cast<std::uint32_t>(d * (d + 1) / 2);
        }
        cap->pair_slot.reserve(cap->pair_ofs[nl]);
        for_each_pair([&](int row, int col) { cap->pair_slot.push_back(slot_of(row, col)); });
        cap->llt.analyzePattern(cap->c);  // the pattern is fixed: its elimination tree, once
        cap->t.resize(n);
        cap->s.resize(n);
        m_cap = std::move(cap);
    } catch (const std::bad_alloc&) {
        error = "implicit treatment: out of memory for the capacitance preconditioner";
        return false;
    }
    return true;
}

bool ImplicitRemovedStiffness::capacitance_fresh(double dt) const noexcept {
    const ImplicitCapacitance& cap = *m_cap;
    return !cap.ok || cap.stale || cap.dt != dt;
}

void ImplicitRemovedStiffness::capacitance_stale() noexcept {
    if (m_cap)
        m_cap->stale = true;
}

bool ImplicitRemovedStiffness::factor_capacitance(double dt) noexcept {
    ImplicitCapacitance& cap = *m_cap;
    if (!capacitance_fresh(dt))
        return true;
    cap.ok = false;
    cap.stale = false;
    cap.dt = dt;
    const std::vector<double>& cols = m_folded ? m_uf : m_u;
    cap.u = cols;
    double* value = cap.c.valuePtr();
    std::fill_n(value, cap.c.nonZeros(), 0.0);
    for (const std::int32_t slot : cap.diag_slot)
        value[slot] = 1;
    const std::size_t nl = m_nodes.size();
    for (std::size_t i = 0; i < nl; ++i) {
        const double inv = 1 / m_mass[i];
        const std::int32_t* slot = &cap.pair_slot[cap.pair_ofs[i]];
        for (std::uint32_t p = cap.node_ofs[i]; p < cap.node_ofs[i + 1]; ++p) {
            const double* up =
                &cols[12 * static_cast<std::size_t>(cap.node_column[p]) + 3 * cap.node_corner[p]];
            const double a0 = inv * up[0], a1 = inv * up[1], a2 = inv * up[2];
            for (std::uint32_t q = p; q < cap.node_ofs[i + 1]; ++q) {
                const double* uq =
                    &cols[12 * static_cast<std::size_t>(cap.node_column[q]) + 3 * cap.node_corner[q]];
                value[*slot++] += a0 * uq[0] + a1 * uq[1] + a2 * uq[2];
            }
        }
    }
    try {
        cap.llt.factorize(cap.c);
    } catch (const std::bad_alloc&) {
        return false;
    }
    cap.ok = cap.llt.info() == Eigen::Success;
    return cap.ok;
}

void ImplicitRemovedStiffness::precondition_capacitance(const std::vector<double>& r,
                                                        std::vector<double>& z) const noexcept {
    // z = M⁻¹r − M⁻¹U C⁻¹ Uᵀ M⁻¹r, U the columns of the factor's step.
    const ImplicitCapacitance& cap = *m_cap;
    const std::vector<double>& cols = cap.u;
    const FilteredElements& f = *m_filtered;
    const std::size_t nl = m_nodes.size();
    for (std::size_t i = 0; i < nl; ++i) {
        const double inv = 1 / m_mass[i];
        for (std::size_t a = 0; a < 3; ++a)
            z[3 * i + a] = inv * r[3 * i + a];
    }
    for (std::size_t e = 0; e < f.count; ++e) {
        const std::int32_t* loc = &m_local[4 * e];
        for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
            const double* u = &cols[12 * static_cast<std::size_t>(m)];
            double t = 0;
            for (std::size_t a = 0; a < 4; ++a)
                if (loc[a] >= 0) {
                    const double* za = &z[3 * static_cast<std::size_t>(loc[a])];
                    t += u[3 * a] * za[0] + u[3 * a + 1] * za[1] + u[3 * a + 2] * za[2];
                }
            cap.t(static_cast<Eigen::Index>(cap.order[m])) = t;
        }
    }
    cap.s = cap.llt.solve(cap.t);
    for (std::size_t e = 0; e < f.count; ++e) {
        const std::int32_t* loc = &m_local[4 * e];
        for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
            const double* u = &cols[12 * static_cast<std::size_t>(m)];
            const double s = cap.s(static_cast<Eigen::Index>(cap.order[m]));
            for (std::size_t a = 0; a < 4; ++a)
                if (loc[a] >= 0) {
                    const auto la = static_cast<std::size_t>(loc[a]);
                    const double k = s / m_mass[la];
                    double* za = &z[3 * la];
                    za[0] -= k * u[3 * a];
                    za[1] -= k * u[3 * a + 1];
                    za[2] -= k * u[3 * a + 2];
                }
        }
    }
}

}  // namespace stab::runtime::detail
