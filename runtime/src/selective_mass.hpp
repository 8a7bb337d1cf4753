// SPDX-License-Identifier: MIT
#pragma once
// Selective mass scaling (scene.hpp, SelectiveMassScaling): the mass matrix M + Λ with
// Λ = Σe βe·me·(I₄ − 1·1ᵀ/4) ⊗ I₃ on the listed elements' corners. Λ annihilates rigid
// translations and is the same in every frame (it acts alike on the three components), so it
// needs no rotation. Only the free nodes of the listed elements are coupled; every other node
// keeps its lumped mass, and its acceleration is M⁻¹f as before.

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "pcg.hpp"
#include "stab/core/model.hpp"
#include "stab/runtime/scene.hpp"

namespace stab::runtime::detail {

class SelectiveMass {
public:
    /// nullptr and `error` set when the settings do not fit the model. `inv_mass` marks fixed
    /// nodes with 0; `mass` are the lumped node masses (kg).
    static std::unique_ptr<SelectiveMass> create(const Model& model, const SelectiveMassScaling& settings,
                                                 std::span<const double> mass,
                                                 std::span<const double> inv_mass, std::string& error);

    /// (M + Λ) a = f + M g on the coupled nodes, from their lumped accelerations M⁻¹f + g
    /// (f: #nodes × 3, N; g: m/s²); a is then acceleration(). Every other node's acceleration is
    /// its lumped one. False when the CG hit its cap or failed (a then holds its last iterate).
    /// Adds the iterations to `iterations`.
    bool solve(std::span<const double> f, const Vec3d& gravity, int& iterations) noexcept;
    /// The coupled (free) nodes, global indices; acceleration() is in their order, × 3.
    std::span<const std::int32_t> nodes() const noexcept { return m_nodes; }
    /// The last solve's accelerations of nodes(), m/s², local × 3.
    std::span<const double> acceleration() const noexcept { return m_y; }
    /// ½ vᵀΛv (J): the kinetic energy the added mass carries beyond ½ vᵀMv.
    double added_kinetic_energy(std::span<const double> v) const noexcept;
    /// Forget the warm start (positions or velocities were replaced).
    void state_changed() noexcept { m_have_correction = false; }
    std::size_t node_count() const noexcept { return m_nodes.size(); }

private:
    SelectiveMass() = default;
    void apply(const double* p, double* q) const noexcept;  // q = (M + Λ) p, local × 3

    struct Element {
        std::int32_t corner[4];  // local node index, −1 for a fixed corner (held at 0)
        double weight;           // βe me, kg
    };
    std::vector<std::int32_t> m_nodes;   // local → global node (free nodes of listed elements)
    std::vector<std::int32_t> m_all[4];  // per element, its global corners (for the energy)
    std::vector<Element> m_elements;
    std::vector<double> m_mass;                                      // local, kg
    std::vector<double> m_inv_mass;                                  // local, 1/kg (the runtime's own 1/m)
    std::vector<double> m_inv_diag;                                  // local × 3: 1 / diag(M + Λ)
    std::vector<double> m_lumped, m_rhs, m_y, m_correction, m_work;  // local × 3
    bool m_have_correction = false;
    double m_tolerance = 1e-12;
    int m_max_iterations = 200;
};

}  // namespace stab::runtime::detail
