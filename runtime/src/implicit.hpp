// SPDX-License-Identifier: MIT
#pragma once
// The implicit treatment of the removed stiffness (docs/accuracy.md).
//
// Why: the filter splits each filtered element's stiffness into Ke = K'e + ΔKe with
// ΔKe = Φ(Λ − Λ')Φᵀ ⪰ 0. The paper replaces ΔKe by rigid constraints, which over-stiffens;
// here the force pass keeps the full Ke (so equilibrium, and the static answer, are exact) and
// only ΔK is taken linearly implicitly: after the kick v* = v + Δt M⁻¹(f(xₙ) + f_ext − damping),
//     (M + Δt² ΔK_rot) v⁺ = M v*,   x⁺ = xₙ + Δt v⁺,
// with ΔK_rot = Σe Re ΔKe Reᵀ over the filtered elements (rotations of the force pass at xₙ).
// The system lives on the filtered elements' free nodes only. With frozen rotations the scheme
// is central differences with mass M + ½Δt²ΔK and a dissipative Δt ΔK term, stable when
// λmax(M⁻¹(K' − ΔK)) ≤ (2/Δt)² (docs/accuracy.md derives it).
//
// Two solvers: CHOLMOD (pattern analysed once, numeric refactorisation per step) and a
// warm-started conjugate gradient (implicit_cg.cpp) with a block-Jacobi (3×3 per node) preconditioner,
// matrix-free over the filtered elements, on ΔKe in low-rank form We Weᵀ. Both solve for the
// increment v⁺ − v₋; CG checks its true residual, and the automatic solver goes to CHOLMOD
// when CG fails (docs/accuracy.md, "Robustness of the solve"). Besides block-Jacobi, the CG can
// be preconditioned by the rest-frame factor or by the capacitance factor, the exact inverse of
// a step's system through I + UᵀM⁻¹U (implicit_capacitance.cpp).

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "stab/core/model.hpp"
#include "stab/runtime/scene.hpp"
#include "treatment.hpp"

namespace stab::runtime::detail {

struct ImplicitCapacitance;

class ImplicitRemovedStiffness final : public FilteredTreatment {
public:
    /// `removed` holds ΔKe (count × 144, rest frame, row-major) of the filtered elements of
    /// `filtered` (same order). `inv_mass` (#nodes) marks fixed nodes with 0. Returns the object,
    /// or nullptr and sets `error`.
    static std::unique_ptr<ImplicitRemovedStiffness> create(const FilteredElements& filtered,
                                                            std::vector<double> removed,
                                                            std::span<const double> mass,
                                                            std::span<const double> inv_mass,
                                                            const ImplicitSettings& settings,
                                                            double stability_radius, std::string& error);
    ~ImplicitRemovedStiffness() override;

    void before_kick(StepState& s) noexcept override;
    void state_changed() noexcept override {
        m_have_old = m_have_correction = m_have_acc_correction = m_factor_current = m_folded_current = false;
        capacitance_stale();
    }
    void after_kick(StepState& s, ProjectionReport& r) noexcept override;
    /// (M + σΔt²ΔK_rot) y = M acc on the filtered elements' free nodes (fixed corners 0); acc ← y.
    bool solve_added_mass(StepState& s, std::span<double> acc, ProjectionReport& r) noexcept override;
    double added_kinetic_energy(std::span<const double> v, double dt,
                                bool after_step) const noexcept override;

    /// Free nodes in the implicit system.
    std::size_t node_count() const noexcept { return m_nodes.size(); }
    bool uses_cholmod() const noexcept { return m_cholmod != nullptr; }
    /// Times the automatic solver went from CG to CHOLMOD (0 or 1: it stays there).
    int fallbacks() const noexcept { return m_fallbacks; }

private:
    ImplicitRemovedStiffness() = default;
    bool solve_cholmod(StepState& s) noexcept;        // refactorises unless m_factor_current
    bool setup_cholmod(std::string& error) noexcept;  // the pattern, its analysis, the workspace
    // m_vstar − m_vminus (+ the kept correction) is the start; `velocity`: the step's solve for v⁺
    // (keeps m_correction), else the fourth-order integrator's acceleration solve (m_acc_correction).
    bool solve_cg(StepState& s, int& iterations, bool velocity = true) noexcept;
    // The pieces of solve_cg: y = (M + σΔt² ΔK_rot) x over the free local nodes; m_prec ← the
    // inverse 3×3 diagonal blocks; z = P r by the rest-frame factor or the blocks; the scale the
    // residual is stopped against.
    void apply_system(const std::vector<double>& x, std::vector<double>& y) const noexcept;
    void factor_block_jacobi() noexcept;
    // `factored`: the rest-frame or capacitance factor of this solve (else the blocks).
    void precondition(bool factored, const std::vector<double>& r, std::vector<double>& z) const noexcept;
    double cg_stop_scale(bool factored, bool velocity) noexcept;
    bool nodes_met(double factor) const noexcept;  // every light node's r_iᵀz_i ≤ factor × its stop
    void find_light_nodes() noexcept;  // m_light and m_total_mass, from m_mass (once, at creation)
    bool solve(StepState& s, ProjectionReport& rep,
               bool velocity) noexcept;               // CG or CHOLMOD, with the fallback
    void rotated_modes(const StepState& s) noexcept;  // m_u ← √σ Δt Re We per element

    // The patch rotation's derivative (implicit_columns.cpp). With rotation groups, Ue's column m
    // is the derivative of Weᵀ ue, ue = Rᵀ xe − Xe, in every node R depends on: besides Re W at
    // the corners, R (pm × g̃n) at each free patch node n of e's group, pm = B⁻¹ Σc wc × uc.
    void setup_patch() noexcept;                                    // the maps below, after the numbering
    void patch_levers(const StepState& s) noexcept;                 // m_lever_w, m_lever at the step's xₙ
    void patch_product(const double* x, double* y) const noexcept;  // y (3 × local) += Σ Ue Ueᵀ x
    // Ω = Σn g̃n × (Rᵀ xn) over group k's free patch nodes (x local; null: 0), and its adjoint:
    // y (free patch nodes) += R (P × g̃n).
    void patch_omega(std::size_t k, const double* x, double omega[3]) const noexcept;
    void patch_spread(std::size_t k, const double big_p[3], double* y) const noexcept;
    void patch_block_jacobi() noexcept;  // m_prec's blocks, before inversion
    // The dense column m of element e over its group's patch (3 per patch node, all of them).
    void patch_column(std::size_t k, std::size_t e, std::uint32_t m, std::vector<double>& col) const noexcept;
    double patch_added_energy(std::span<const double> v) const noexcept;  // Σ (Weᵀ ue(v))², no σΔt²
    bool m_patch = false;
    // Every group is one element whose patch is its own corners (FilteredRotation::corners, or
    // patch rotations where every group hangs by a node): a column's patch part then lies on its
    // element's corners, and the hot products run the plain kernels on the folded columns
    // m_uf = Ue + the lever's share R (pm × g̃c) at each corner c.
    bool m_folded = false;
    std::vector<double> m_uf;
    void fold_levers(const StepState& s) noexcept;
    // m_uf was folded by this step's velocity solve at Δt = m_folded_dt, with the positions and
    // rotations the state still has (cleared by before_kick and state_changed): then the added
    // kinetic energy is Σ (m_ufᵀ v)² and needs no lever of its own (added_kinetic_energy).
    bool m_folded_current = false;
    double m_folded_dt = 0;
    std::vector<std::int32_t> m_patch_local;   // per patch entry: local free node, or -1
    std::vector<std::int32_t> m_corner_patch;  // count × 4: the corner's patch entry in its group
    std::vector<double> m_lever_w, m_lever;    // 3 per column: B⁻¹ τm, and √σΔt times it
    mutable std::vector<double> m_column;      // a dense patch column
    mutable std::vector<double> m_dots;        // per column: Ue,mᵀ x of one patch product
    std::vector<double> m_vfree_old;           // 3 × local: v₋ of the free nodes
    std::vector<double> m_prescribed;  // 12 × count: velocities on prescribed corners, 0 on free ones
    std::vector<double> m_modal;       // per column: Ue,mᵀ of the prescribed corners' values
    // out[m] = Ue,mᵀ z with z the local x (null: 0) plus, per element, w's 12 corner values;
    // y (3 × local) += Σm coef[m] Ue,m on the free nodes.
    void column_dots(const double* x, const double* w, double* out) const noexcept;
    void column_scatter(const double* coef, double* y) const noexcept;
    std::vector<std::int32_t> m_patch_slot;     // per group, (3 np)² CHOLMOD slots (upper), or -1
    std::vector<std::size_t> m_patch_slot_ofs;  // groups + 1

    struct Cholmod;
    std::unique_ptr<Cholmod> m_cholmod;
    ImplicitSettings m_settings;
    const FilteredElements* m_filtered = nullptr;
    // ΔKe = We Weᵀ: the columns of We (12 each, rest frame) of element e are m_wofs[e] .. m_wofs[e + 1].
    std::vector<double> m_w;
    std::vector<std::uint32_t> m_wofs;  // count + 1
    std::vector<double> m_u;            // like m_w: Ue = √σ Δt Re We, so σΔt² Re ΔKe Reᵀ = Ue Ueᵀ
    double m_sigma = 0.25;              // σ of the scheme
    double m_theta = 1;  // θ of the scheme: the share of v₋ it keeps (1 conservative, 0 backward)
    // count × 12: corner velocities v_{n-1/2}, the corrected velocity of the last step (for
    // symplectic Euler that is vₙ; for Störmer-Verlet the half-step one, before the closing
    // explicit half kick). After creation or a state change: the velocity at the step's start.
    std::vector<double> m_vold;
    bool m_have_old = false;
    int m_fallbacks = 0;
    std::vector<std::int32_t> m_local;   // count × 4: local free node, or -1 (fixed)
    std::vector<std::int32_t> m_nodes;   // local → global node
    std::vector<double> m_mass;          // local, kg
    std::vector<std::uint32_t> m_light;  // local nodes under a millionth of the mean mass (find_light_nodes)
    double m_total_mass = 0;             // kg, Σ m_mass (find_light_nodes)
    std::vector<double> m_node_stop;     // per light node: its CG stop on r_iᵀz_i (J), cg_stop_scale
    std::vector<double> m_block_norm;  // per light node × 2: |D_i|_F and |D_i⁻¹|_F of its diagonal block
    std::vector<std::int32_t> m_slot;  // count × 144: CHOLMOD value slot (upper triangle), or -1
    std::vector<std::int32_t> m_diag_slot;                         // 3 × local
    std::vector<double> m_rhs, m_sol, m_r, m_z, m_p, m_q, m_prec;  // 3 × local
    std::vector<double> m_vstar,
        m_correction;  // 3 × local: this step's v*, the last step's v⁺ − v* (CG's warm start)
    std::vector<double>
        m_vminus;  // 3 × local: θ v₋ (0 for the backward scheme); the solve's unknown is v⁺ − θ v₋
    bool m_have_correction = false;
    std::vector<double> m_acc_correction;  // 3 × local: the last acceleration solve's y − acc
    bool m_have_acc_correction = false;
    bool m_factor_current = false;  // CHOLMOD's factor is that of this force pass's rotations
    // The rest-frame preconditioner: the factor of M + σΔt²ΔK (rest frame) at m_rest_dt, and each
    // local node's frame (the filtered element whose rotation it takes).
    struct RestFrame;
    std::unique_ptr<RestFrame> m_rest;
    std::vector<std::int32_t> m_node_element;    // local: a filtered element that has the node
    std::vector<double> m_z0;                    // 3 × local: P b of the current solve
    bool factor_rest_frame(double dt) noexcept;  // (re)factorise at this Δt; false if it failed
    void precondition_rest_frame(const std::vector<double>& r, std::vector<double>& z) const noexcept;
    // The capacitance preconditioner (implicit_capacitance.cpp): the exact inverse of this
    // solve's system by the Woodbury identity, from a factor of C = I + UᵀM⁻¹U.
    std::unique_ptr<ImplicitCapacitance> m_cap;
    // C's pattern, its slots and its analysis, once (none on a system with light nodes).
    bool setup_capacitance(std::string& error) noexcept;
    bool factor_capacitance(double dt) noexcept;  // C of the current columns when fresh; false if it failed
    bool capacitance_fresh(double dt) const noexcept;  // the next factor_capacitance refactorises
    void capacitance_stale() noexcept;                 // the next solve refactorises (a state change)
    // CG iterations a solve may take before the factor is remade: on the 10⁵-tet liver at 7.8 × its
    // global step, 1 gives 2.0 iterations a step and a treatment phase 9 % shorter than a factor
    // every solve (1.0 a step); 2, 4 and 8 give 2.8, 3.9 and 5.1 iterations and longer phases.
    static constexpr int m_cap_refactor_after = 1;
    // solve_cg: the CG itself, once, with the preconditioner at hand.
    bool solve_cg_once(StepState& s, int& iterations, bool velocity) noexcept;
    void precondition_capacitance(const std::vector<double>& r, std::vector<double>& z) const noexcept;
};

}  // namespace stab::runtime::detail
