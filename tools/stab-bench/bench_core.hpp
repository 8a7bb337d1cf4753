// SPDX-License-Identifier: MIT
#pragma once
/// The measuring half of stab-bench, kept apart from the tool so that tests can check it:
/// the error metrics of docs/stab-bench.md and the global Lanczos estimate of λmax(M⁻¹K).
///
/// Why a global estimate: the element bound max ω²e is rigorous but can be far above the true
/// λmax(M⁻¹K) (a tiny sliver whose nodes carry the mass of big neighbours), so it says little
/// about the step an unfiltered run can really take. The reference and the "unfiltered at its own
/// largest stable Δt" variants need the true value: Spectra's Lanczos (SymEigsSolver) on the
/// symmetric A = M^-1/2 K M^-1/2 over the free degrees of freedom, which has the spectrum of M⁻¹K.
///
/// Conventions: positions node by node (#nodes × 3, m); a trajectory is a sequence of samples,
/// each #nodes × 3; masses are the model's lumped node masses (kg). Errors are dimensionless.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "stab/bake/spectrum.hpp"
#include "stab/cache/model.hpp"
#include "stab/core/types.hpp"
#include "stab/runtime/scene.hpp"

namespace stab::bench {

// ---------------------------------------------------------------------------------------------
// Trajectories and error metrics

/// Positions of one run at the common sample times: `times.size()` samples of #nodes × 3.
struct Trajectory {
    std::size_t nodes = 0;      ///< node count
    std::vector<double> times;  ///< s, ascending; times[0] = 0 (the rest state)
    std::vector<double> x;      ///< samples × #nodes × 3, m

    std::size_t size() const { return times.size(); }
    /// Sample k: #nodes × 3 positions.
    std::span<const double> at(std::size_t k) const { return {x.data() + 3 * nodes * k, 3 * nodes}; }
    /// Append a sample (#nodes × 3 positions) at time t.
    void push(double t, std::span<const double> positions);
};

/// Mass-weighted RMS displacement from rest over the samples, m:
/// sqrt( Σk Σi mi |x_ik − X_i|² / (K Σi mi) ).
double rms_displacement(const Trajectory& run, std::span<const double> rest, std::span<const double> mass);

/// Trajectory error of `run` against `reference`, dimensionless (both with the same samples):
/// sqrt( Σk Σi mi |x_ik − r_ik|² ) / sqrt( Σk Σi mi |r_ik − X_i|² ), the mass-weighted RMS of
/// the nodal position difference over the samples relative to the reference's RMS displacement.
/// A uniform offset ε on every node of every sample gives ε / rms_displacement(reference).
/// Throws stab::Exception when the sample counts or sizes differ or the reference never moves.
double trajectory_error(const Trajectory& run, const Trajectory& reference, std::span<const double> rest,
                        std::span<const double> mass);

/// Final-state error: the same ratio at the last sample alone,
/// sqrt( Σi mi |x_iN − r_iN|² ) / sqrt( Σi mi |r_iN − X_i|² ).
double final_error(const Trajectory& run, const Trajectory& reference, std::span<const double> rest,
                   std::span<const double> mass);

/// Energy drift: max_k |E_k − E_0| / scale, E = kinetic + elastic + potential (J, per sample).
/// `scale` (J) is the energy that moves: stab-bench passes the reference's max_k (kinetic_k +
/// elastic_k) so that every variant is measured against the same energy (a variant that freezes
/// would otherwise divide by almost nothing); 0 uses the run's own maximum. The potential
/// (−Σ f·x) depends on the origin; the drift does not. 0 when nothing moves.
double energy_drift(std::span<const double> kinetic, std::span<const double> elastic,
                    std::span<const double> potential, double scale = 0);

/// max_k (kinetic_k + elastic_k), J: the scale of energy_drift.
double moving_energy(std::span<const double> kinetic, std::span<const double> elastic);

/// Elements with a non-positive signed volume in at least one sample (tets: #tets × 4;
/// tools::mark_inverted, tools/common/inverted.hpp, for runs that do not keep their samples).
std::size_t inverted_count(const Trajectory& run, std::span<const std::int32_t> tets);

// ---------------------------------------------------------------------------------------------
// Global λmax(M⁻¹K)

/// Spectra's Lanczos, shared with the bake's certified selection (stab/bake/spectrum.hpp).
using LanczosSettings = bake::LanczosSettings;
using LambdaMax = bake::LambdaMax;

/// λmax(M⁻¹K) of the linear (rest-frame) stiffness of `model` with its node masses: Ke from the
/// rest positions and material for unfiltered elements, the stored K'e for filtered ones (so the
/// estimate of a baked model is λmax(M⁻¹K')). Nodes with fixed[i] != 0 (#nodes, or empty: none)
/// are removed. Spectra's Lanczos on M^-1/2 K M^-1/2; below 3 free DOFs the dense route.
/// Throws stab::Exception when there is no free node or Spectra fails outright.
LambdaMax global_lambda_max(const cache::Model& model, std::span<const std::uint8_t> fixed,
                            const LanczosSettings& settings = {});

/// The same value from a dense eigensolver (Eigen's SelfAdjointEigenSolver): for tests and small
/// meshes only (O(n³) in the free DOF count).
double global_lambda_max_dense(const cache::Model& model, std::span<const std::uint8_t> fixed);

// ---------------------------------------------------------------------------------------------
// Steps

/// Critical step of a mode of ω² (1/s²) for `integrator` with mass-proportional damping α
/// (1/s): the Δt at which ω Δt = safety · c(α, Δt), found by bisection on the runtime's own
/// stability_radius (s). With α = 0 it is safety · 2 / ω.
double stable_step(double omega2, Integrator integrator, double damping, double safety = 1.0);

// ---------------------------------------------------------------------------------------------
// Mass scaling

/// What mass scaling did to a model.
struct MassScaling {
    std::size_t scaled_elements = 0;  ///< elements whose corner mass was raised
    double added_mass = 0;            ///< kg, total over the nodes
    double added_mass_percent = 0;    ///< 100 · added / original total mass
};

/// Mass scaling to the limit ω²_limit (1/s²), the rule of docs/stab-bench.md: each element
/// with ω²e > limit gets the corner mass me' = me · ω²e / limit, and every node receives the
/// sum of its tets' added corner masses (me' − me). Then each element keeps its own corner
/// share me' of its nodes' masses, so the element bound with the scaled masses, λmax(Ke)/me',
/// is rigorous and ≤ limit for every element; `model.omega2` is set to it, so the runtime
/// certifies the scaled model without force_dt. The model must be unfiltered; throws otherwise.
MassScaling scale_mass(cache::Model& model, double omega2_limit);

/// Selective mass scaling to the limit ω²_limit (1/s²): each element with ω²e > limit gets
/// βe = ω²e / limit − 1, the added mass Λe = βe·me·(I₄ − 1·1ᵀ/4) ⊗ I₃ (me its corner mass), and
/// `model.omega2[e]` = limit, its bound with M + Λ (docs/stab-bench.md derives it). The node
/// masses do not change. The model must be unfiltered; throws otherwise.
struct SelectiveScaling {
    std::vector<std::int32_t> elements;  ///< scaled tets, ascending
    std::vector<double> beta;            ///< βe per scaled tet
    /// 100 · Σ 3βe·me / total mass: the mass per direction the deformation modes gain (the trace
    /// of Λ over three), where conventional scaling would add Σ 4βe·me of real mass.
    double added_mass_percent = 0;
};
SelectiveScaling selective_mass(cache::Model& model, double omega2_limit);

/// M + Λ over the free DOFs (fixed nodes removed; free nodes in index order, three DOFs each,
/// x y z), with Λ = Σe βe·me·(I₄ − 1·1ᵀ/4) ⊗ I₃ of `sms`.
Eigen::SparseMatrix<double> selective_mass_matrix(const cache::Model& model,
                                                  std::span<const std::uint8_t> fixed,
                                                  const SelectiveScaling& sms);

/// Mass scaling with physical loads: replaces the scene's gravity (an acceleration, which the
/// runtime applies to the scaled mass) by the nodal forces mᵢ·g with the physical masses
/// `physical_mass` (#nodes, kg) on every node not fixed in `fixed` (#nodes, or empty: none).
/// The added mass then carries no load, and the static answer is the unscaled model's.
void gravity_on_physical_mass(runtime::Scene& scene, std::span<const double> physical_mass,
                              std::span<const std::uint8_t> fixed);

/// λmax((M + Λ)⁻¹K) of the unfiltered `model` with the selective scaling `sms`, fixed nodes
/// removed: Spectra's Lanczos on L⁻¹KL⁻ᵀ with M + Λ = LLᵀ (sparse Cholesky). The certificate of
/// the scaled model: Δt is stable when √λmax · Δt ≤ c.
LambdaMax selective_lambda_max(const cache::Model& model, std::span<const std::uint8_t> fixed,
                               const SelectiveScaling& sms, const LanczosSettings& settings = {});
/// The same from a dense generalized eigensolver (tests, small meshes).
double selective_lambda_max_dense(const cache::Model& model, std::span<const std::uint8_t> fixed,
                                  const SelectiveScaling& sms);

/// An unfiltered copy of a baked model: filtered elements, their stiffness and all constraints
/// removed (the runtime then computes every element from its rest shape and the material).
cache::Model unfiltered(const cache::Model& model);

}  // namespace stab::bench
