// SPDX-License-Identifier: MIT
#pragma once
// The replaceable phase that treats the filtered elements' removed stiffness.
//
// Why an interface: the paper rigidifies filtered elements with constraints after the explicit
// update (RigidProjection, a position/velocity filter). The linearly implicit treatment
// of ΔK = K − K' instead corrects the velocity after the kick: (M + Δt²ΔK_rot) v⁺ = M v*.
// Both fit between the integrator's sub-steps without touching it: after_kick sees xₙ and the
// kicked velocity v*, after_drift sees x̃ = xₙ + Δt v*. The integrator calls both hooks every
// step; a treatment overrides the ones it needs.

#include <memory>
#include <span>
#include <vector>

#include "forces.hpp"
#include "projection.hpp"
#include "stab/runtime/scene.hpp"

namespace stab::runtime::detail {

using TreatmentChoice = FilteredTreatmentKind;

/// The treatment a scene runs: its own choice, or the one the model was baked for.
constexpr FilteredTreatmentKind effective_treatment(FilteredTreatmentKind scene, Treatment baked) noexcept {
    if (scene != FilteredTreatmentKind::baked)
        return scene;
    switch (baked) {
        case Treatment::class_constraints:
        case Treatment::modal_constraints:
            return FilteredTreatmentKind::rigid_projection;
        case Treatment::implicit:
        case Treatment::hybrid:  // its filtered elements are the implicit ones; its mass is in the model
            return FilteredTreatmentKind::implicit;
        case Treatment::none:
            return FilteredTreatmentKind::none;
    }
    return FilteredTreatmentKind::none;
}

/// What a treatment may read and change during one step.
struct StepState {
    std::span<double> x;                         ///< #nodes × 3: xₙ in after_kick, x̃ in after_drift
    std::span<double> v;                         ///< #nodes × 3: the kicked velocity v*
    std::span<const double> mass;                ///< #nodes, kg
    std::span<const double> inv_mass;            ///< #nodes, 1/kg, 0 for fixed nodes
    const FilteredElements* filtered = nullptr;  ///< K'e and the rotations of the last force pass
    double dt = 0;                               ///< s
};

class FilteredTreatment {
public:
    virtual ~FilteredTreatment() = default;
    /// At the start of the step, before the force pass and the kick (s.x = xₙ, s.v = vₙ).
    virtual void before_kick(StepState&) noexcept {}
    /// The user replaced positions or velocities: forget what was kept from the last step.
    virtual void state_changed() noexcept {}
    /// After the kick, before the drift.
    virtual void after_kick(StepState&, ProjectionReport&) noexcept {}
    /// After the drift.
    virtual void after_drift(StepState&, ProjectionReport&) noexcept {}
    /// The fourth-order integrator's first solve: acc (#nodes × 3, accelerations M⁻¹r on free
    /// nodes, 0 on fixed ones) ← M̃⁻¹ M acc, with M̃ the mass of the treatment's scheme at the
    /// rotations of the last force pass (M for every treatment but the implicit one, which leaves
    /// acc as it is). False when the solve failed (acc is then left as it was).
    virtual bool solve_added_mass(StepState&, std::span<double> /*acc*/, ProjectionReport&) noexcept {
        return true;
    }
    /// Largest relative constraint violation at x (0 when the treatment has none).
    virtual double max_violation(std::span<const double>) const noexcept { return 0; }
    /// The constraints, when the treatment has some.
    virtual const FastProjection* projection() const noexcept { return nullptr; }
    /// J: kinetic energy the treatment's scheme adds to ½ vᵀ M v (the implicit treatment's
    /// ½ σΔt² vᵀ ΔK_rot v: its scheme is central differences with the mass M + σΔt²ΔK, and
    /// what it keeps bounded is the energy with that mass). 0 for the others. `after_step`: v is
    /// the velocity the step just ended with (the health check), and the treatment may take the
    /// columns of that step's solve; otherwise (Simulation::energy) those of the state as it is.
    virtual double added_kinetic_energy(std::span<const double> /*v*/, double /*dt*/,
                                        bool /*after_step*/) const noexcept {
        return 0;
    }
};

/// The paper's treatment: constraints on the filtered elements, enforced by fast projection.
class RigidProjection final : public FilteredTreatment {
public:
    explicit RigidProjection(std::unique_ptr<FastProjection> p) : m_projection(std::move(p)) {
        m_saved.resize(3 * m_projection->constrained_nodes().size());
    }
    void after_kick(StepState& s, ProjectionReport&) noexcept override {
        const auto nodes = m_projection->constrained_nodes();
        for (std::size_t i = 0; i < nodes.size(); ++i)
            for (int a = 0; a < 3; ++a)
                m_saved[3 * i + a] = s.x[3 * static_cast<std::size_t>(nodes[i]) + a];
    }
    void after_drift(StepState& s, ProjectionReport& r) noexcept override {
        r = m_projection->project(s.x);
        const auto nodes = m_projection->constrained_nodes();
        const double inv_dt = 1.0 / s.dt;
        for (std::size_t i = 0; i < nodes.size(); ++i) {
            const auto n = 3 * static_cast<std::size_t>(nodes[i]);
            for (int a = 0; a < 3; ++a)
                s.v[n + a] = (s.x[n + a] - m_saved[3 * i + a]) * inv_dt;
        }
    }
    double max_violation(std::span<const double> x) const noexcept override {
        return m_projection->max_violation(x);
    }
    const FastProjection* projection() const noexcept override { return m_projection.get(); }

private:
    std::unique_ptr<FastProjection> m_projection;
    std::vector<double> m_saved;  // xₙ of the constrained nodes
};

}  // namespace stab::runtime::detail
