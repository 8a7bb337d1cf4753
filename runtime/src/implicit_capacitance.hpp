// SPDX-License-Identifier: MIT
#pragma once
// The capacitance preconditioner of the implicit treatment's CG (docs/accuracy.md, "The
// capacitance preconditioner"): the exact inverse of a step's system A = M + U Uᵀ by the Woodbury
// identity, A⁻¹ = M⁻¹ − M⁻¹U C⁻¹ UᵀM⁻¹ with the capacitance matrix C = I + UᵀM⁻¹U, one row and
// column per removed mode. Owned by ImplicitRemovedStiffness (implicit.cpp), built and applied in
// implicit_capacitance.cpp.

#include <cstdint>
#include <vector>

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>

namespace stab::runtime::detail {

struct ImplicitCapacitance {
    // Per local node i, the columns that reach it: entries node_ofs[i] .. node_ofs[i + 1] of
    // node_column (the column's index) and node_corner (its corner in the column's element).
    std::vector<std::uint32_t> node_ofs, node_column;
    std::vector<std::uint8_t> node_corner;
    // Per local node, a value slot of C for every pair (p ≤ q) of its entries, row-major over
    // the pairs: C's upper triangle gets (1/mᵢ) uₚᵢ · u_qᵢ there.
    std::vector<std::uint32_t> pair_ofs;
    std::vector<std::int32_t> pair_slot;
    std::vector<std::uint32_t> order;     // per column: its row of C (an AMD order, fixed at setup)
    std::vector<std::int32_t> diag_slot;  // per row of C: its diagonal's slot (the identity)
    Eigen::SparseMatrix<double> c;        // the upper triangle; values refilled at each factorisation
    Eigen::SimplicialLLT<Eigen::SparseMatrix<double>, Eigen::Upper, Eigen::NaturalOrdering<int>> llt;
    bool ok = false;               // a factor is at hand (of the columns in u)
    bool stale = true;             // refactorise before the next solve
    double dt = -1;                // the Δt of the factor's columns
    std::vector<double> u;         // the columns of the factor's step (12 per column), which P applies
    mutable Eigen::VectorXd t, s;  // per column: Uᵀ M⁻¹ r, and C⁻¹ of it
};

}  // namespace stab::runtime::detail
