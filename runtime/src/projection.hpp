// SPDX-License-Identifier: MIT
#pragma once
// Fast projection (Goldenthal et al. 2007) of positions onto the constraint manifold.
//
// Why this shape: J M⁻¹ Jᵀ has one row per constraint and a nonzero wherever two constraints
// share a node, a pattern fixed for the life of a model. So the pattern, CHOLMOD's symbolic
// analysis (AMD ordering) and a scatter map from (constraint, corner) pairs to the matrix's
// value slots are all built once at creation; an iteration only evaluates the constraints and
// gradients, scatters Σ w_n ∇C_k·∇C_l into the fixed slots, refactorises numerically and
// solves; while the last factor still makes the violation fall fast, it is reused (chord
// iterations, across steps too), since J M⁻¹ Jᵀ only changes with the constrained elements'
// deformation, not with their rigid motion. A few dozen constraints are factorised densely
// (Eigen LLᵀ): CHOLMOD's per-call overhead dominates there. Redundant constraints (a tet's six
// edges plus its volume, a constraint whose nodes are all fixed) make the matrix singular: a
// small diagonal shift relative to each diagonal keeps it positive definite, and a constraint
// that no free node can change is left out of the convergence test and counted as inactive.

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "stab/core/model.hpp"
#include "stab/runtime/scene.hpp"

namespace stab::runtime::detail {

struct FilteredElements;

struct ProjectionReport {
    int iterations = 0;      ///< solves (Newton or chord iterations)
    int factorizations = 0;  ///< numeric factorisations (≤ iterations)
    bool converged = true;
    bool failed = false;       ///< CHOLMOD failed (positions left as they were after the last good iteration)
    double max_violation = 0;  ///< after the projection, over active constraints
};

class FastProjection {
public:
    FastProjection();
    ~FastProjection();
    FastProjection(const FastProjection&) = delete;
    FastProjection& operator=(const FastProjection&) = delete;

    /// Build constraints, pattern and the symbolic factorisation. Returns an empty string on
    /// success, else a message. `inv_mass` (#nodes) is kept by reference; so is `filtered`, whose
    /// rotations (of the last force pass) the modal constraints read, frozen during a projection:
    /// C = φᵀ(Rᵀxe − x0e) is then linear in x and one solve meets it.
    std::string build(const Model& model, std::span<const double> inv_mass, const ProjectionSettings& s,
                      const FilteredElements* filtered = nullptr);

    /// Project x (#nodes × 3) in place.
    ProjectionReport project(std::span<double> x) noexcept;

    /// |Ck| / scale_k for every constraint at x (#constraints).
    void violations(std::span<const double> x, std::span<double> out) const noexcept;

    /// Largest relative violation over active constraints at x.
    double max_violation(std::span<const double> x) const noexcept;

    std::size_t constraint_count() const noexcept { return m_kind.size(); }
    std::size_t inactive_count() const noexcept { return m_inactive; }
    /// Corner nodes of constraint k (2 for an edge, 4 otherwise; -1 padded), and its kind
    /// (0 edge, 1 height, 2 volume, 3 modal).
    const std::int32_t* nodes(std::size_t k) const noexcept { return &m_nodes[4 * k]; }
    std::uint8_t kind(std::size_t k) const noexcept { return m_kind[k]; }
    /// Nodes touched by some constraint, ascending.
    std::span<const std::int32_t> constrained_nodes() const noexcept { return m_constrained_nodes; }
    /// Whether the factorisation is dense (Eigen), else CHOLMOD; and CHOLMOD's supernodal choice.
    bool dense() const noexcept { return m_dense != nullptr; }
    bool supernodal() const noexcept { return m_supernodal; }

private:
    // build() gathers the constraints, then:
    void build_pattern(std::size_t nodes, std::vector<int>& colp, std::vector<int>& rows);
    std::string setup_factorization(const std::vector<int>& colp, const std::vector<int>& rows);
    double evaluate(std::span<const double> x, bool gradients) const noexcept;

    bool factorize(const double* values) noexcept;
    bool solve() noexcept;
    bool m_factored = false;
    int m_chord_failures = 0;  // consecutive failed reuses
    int m_chord_skip = 0;      // projections left before reuse is tried again

    struct Cholmod;
    struct Dense;
    std::unique_ptr<Cholmod> m_cholmod;
    std::unique_ptr<Dense> m_dense;
    std::vector<double> m_values;  // nonzeros of the upper triangle (dense path)
    std::vector<double> m_lambda;  // δλ
    std::vector<double> m_saved;   // constrained nodes' positions before a chord step
    std::span<const double> m_inv_mass;
    ProjectionSettings m_settings;

    std::vector<std::uint8_t> m_kind;   // #constraints
    std::vector<std::int32_t> m_nodes;  // #constraints × 4
    std::vector<double> m_rest;         // #constraints (l0², h0², 6V0; modal: the element's longest edge)
    std::vector<double> m_phi;          // #modal × 12: φ of modal constraint j (rest frame)
    std::vector<std::int32_t> m_modal_slot;      // #constraints: modal j, or -1
    std::vector<std::int32_t> m_modal_filtered;  // #modal: position of its element in FilteredElements
    const FilteredElements* m_filtered = nullptr;
    std::vector<double> m_inv_scale;     // #constraints
    std::vector<std::uint8_t> m_active;  // #constraints: some free node can change it
    std::size_t m_inactive = 0;
    mutable std::vector<double> m_value;  // #constraints: C(x), scratch
    mutable std::vector<double> m_grad;   // #constraints × 4 × 3
    // Scatter map: A.x[m_slot[i]] += w(node of m_pair_a[i]) * grad[m_pair_a[i]] · grad[m_pair_b[i]]
    std::vector<std::int32_t> m_pair_a, m_pair_b, m_slot;
    std::vector<std::int32_t> m_diag_slot;  // #constraints
    std::vector<std::int32_t> m_constrained_nodes;
    bool m_supernodal = false;
};

}  // namespace stab::runtime::detail
