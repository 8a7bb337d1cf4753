// SPDX-License-Identifier: MIT
#pragma once
/// The stability radius c of stab's explicit integrators: a mode of angular frequency ω is
/// stable at step Δt when ωΔt ≤ c. Shared by the bake (which filters for c) and the runtime
/// (which checks the model's certificate against the scene's integrator and damping), so that
/// both use the same number. The model's certificate (its bound on ω²) and the largest stable
/// step under it are defined here too, once: the runtime's create() and set_dt() and the bake's
/// choice of step all call these (docs/design.md, "The certificate").

#include "stab/core/model.hpp"
#include "stab/core/types.hpp"

namespace stab {

/// c of `integrator` with mass-proportional damping α (1/s, the force −α m v applied
/// explicitly) at step Δt (s), from the spectral radius of the one-mode update matrix of the
/// scheme exactly as the runtime implements it: 2 undamped for the first two schemes;
/// √(4 − 2αΔt) for symplectic Euler (Jury's criterion on its 2 × 2 update); somewhat above that
/// for Störmer-Verlet; √12 undamped for the fourth-order scheme (its modified acceleration
/// changes sign above it); +∞ for linearly implicit backward Euler. Returns 0 when no mode is
/// stable (αΔt ≥ 2 for symplectic Euler).
double stability_radius(Integrator integrator, double damping, double dt) noexcept;

/// The model's certified bound on ω² = λmax(M⁻¹K'), 1/s²: with FilterSelection::certified the
/// bake's Lanczos estimate (info.certified_lambda), which holds for the baked fixed nodes; with
/// the element bound, the largest ω²e of the unfiltered elements and, when any element is
/// filtered, the clamp limit info.omega2_limit. The model must pass check_model().
double certified_omega2(const Model& model) noexcept;

/// True when a mode of ω² = `omega2` (1/s²) is stable at step `dt` (s): ωΔt ≤ c(Δt).
bool step_is_stable(Integrator integrator, double damping, double omega2, double dt) noexcept;

/// The largest Δt (s) with ωΔt ≤ safety · c(Δt), the fixed point Δt = safety · c(Δt)/ω (a few
/// substitutions, since c decreases with Δt under damping). +∞ for backward Euler or
/// omega2 = 0; 0 when no step is stable.
double largest_stable_dt(Integrator integrator, double damping, double omega2, double safety = 1.0) noexcept;

}  // namespace stab
