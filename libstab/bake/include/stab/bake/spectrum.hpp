// SPDX-License-Identifier: MIT
#pragma once
/// The global spectrum of a mesh: λmax(M⁻¹K) by Lanczos (Spectra), for the certified selection
/// of the bake (docs/accuracy.md) and for stab-bench's global critical step.
///
/// Why global: the element bound max ω²e is rigorous but can be far above the true λmax(M⁻¹K)
/// (a tiny sliver whose nodes carry the mass of big neighbours); the certified selection filters
/// only as many elements as the true spectrum needs. Why a mutable operator: the selection
/// bisects on how many candidates are filtered, and each trial only switches per-element 12×12
/// corrections on or off against one assembled base, so nothing is re-assembled.
///
/// The operator is A = M^-1/2 (K + Σ active Ce) M^-1/2 over the free DOFs (fixed nodes are
/// removed: Dirichlet conditions), symmetric, with the spectrum of M⁻¹(K + Σ Ce). Spectra's
/// SymEigsSolver returns its largest algebraic eigenvalue: a Ritz value, never above the true
/// one, converged to a relative residual `tolerance`.

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Sparse>

#include "stab/element/element.hpp"

namespace stab::bake {

/// Lanczos settings (Spectra's SymEigsSolver, one wanted eigenvalue).
struct LanczosSettings {
    double tolerance = 1e-10;  ///< relative residual of the Ritz pair; 1e-10 gives λ to ~1e-12 or better
    int subspace = 30;         ///< Krylov subspace size (Spectra's ncv); capped at the free DOF count
    int max_restarts = 1000;   ///< Spectra's maxit
};

/// Result of a global estimate.
struct LambdaMax {
    double lambda_max = 0;      ///< 1/s², largest eigenvalue of the operator
    std::size_t free_dofs = 0;  ///< 3 × free nodes
    int restarts = 0;           ///< Spectra's iterations (0 for the dense route)
    bool converged = true;      ///< false: Spectra stopped at max_restarts (the value is then the dense one)
};

/// A = M^-1/2 (K + Σ active corrections) M^-1/2 over the free DOFs.
class ScaledStiffness {
public:
    /// `element_matrix(e)` gives element e's 12×12 stiffness of the base K (N/m); masses are
    /// lumped node masses (kg, > 0); `fixed` (#nodes, or empty) removes nodes. Throws
    /// stab::Exception when no node is free or the sizes disagree.
    ScaledStiffness(std::span<const std::int32_t> tets, std::span<const double> node_mass,
                    std::span<const std::uint8_t> fixed,
                    const std::function<element::Mat12(std::size_t)>& element_matrix);

    /// Per-element corrections Ce (12×12, N/m) of elements `elements`; the first `active()` of
    /// them are added to K. Replaces earlier corrections and activates none.
    void set_corrections(std::vector<std::int32_t> elements, std::vector<element::Mat12> matrices);
    /// Activate the first k corrections (k ≤ their count).
    void set_active(std::size_t k);
    std::size_t active() const noexcept { return m_active; }
    /// Masses raised to `node_mass[i] / scale[i]²` (scale: #nodes, in (0, 1]; empty: the masses
    /// given at construction): the operator becomes S A S with S = diag(scale) over the free DOFs,
    /// which is M'^-1/2 (K + Σ Ce) M'^-1/2 for the raised masses M'. Nothing is re-assembled.
    void set_mass_scale(std::vector<double> scale);

    /// Threads of apply() (0: all; 1 by default). The product is the same to the bit for every
    /// count: each row's sum runs in one thread, in one order.
    void set_threads(int threads) noexcept { m_threads = threads; }

    Eigen::Index size() const noexcept { return 3 * (static_cast<Eigen::Index>(m_block_start.size()) - 1); }
    /// #nodes: the node's first free DOF divided by 3 (its DOFs are 3d, 3d+1, 3d+2), −1 if fixed.
    std::span<const std::int64_t> node_dofs() const noexcept { return m_dof; }
    /// y = A x over the free DOFs.
    void apply(const double* x, double* y) const;
    /// A as a dense matrix (tests and tiny meshes only).
    Eigen::MatrixXd dense() const;

private:
    // The scaled base over the free DOFs in compressed block rows: free node d's 3×3 blocks
    // are m_block_start[d] .. m_block_start[d + 1], one per free neighbour (itself included) in
    // increasing order, each 9 values row by row. Assembled in place from the elements, so that
    // no 144-entries-per-element triplet list is ever held.
    std::vector<std::int64_t> m_block_start;  // free nodes + 1
    std::vector<std::int32_t> m_block_col;    // per block: the neighbour's free DOF / 3
    std::vector<double> m_values;             // 9 per block
    int m_threads = 1;
    std::vector<std::int32_t> m_tets;      // #tets × 4
    std::vector<std::int64_t> m_dof;       // #nodes: first free DOF / 3, or -1
    std::vector<double> m_inv_sqrt_mass;   // #nodes
    std::vector<std::int32_t> m_elements;  // corrections
    std::vector<element::Mat12> m_matrices;
    std::size_t m_active = 0;
    Eigen::VectorXd m_scale;  // free DOFs: S of set_mass_scale; empty: none
    mutable Eigen::VectorXd m_scaled_x;
};

/// λmax of the operator. `vector` (size(), optional) is a start vector on entry when its norm
/// is positive (a warm start; a little noise is added so that no direction is missing) and the
/// Ritz vector on exit. Below 3 DOFs, or when Lanczos fails on a small operator (≤ 6000 DOFs),
/// the dense route; throws stab::Exception when Lanczos fails on a large one.
LambdaMax lambda_max(const ScaledStiffness& a, const LanczosSettings& settings = {},
                     Eigen::VectorXd* vector = nullptr);

}  // namespace stab::bake
