#pragma once
/// The stability radius c of stab's explicit integrators: a mode of angular frequency ω is
/// stable at step Δt when ωΔt ≤ c. Shared by the bake (which filters for c) and the runtime
/// (which checks the model's certificate against the scene's integrator and damping), so that
/// both use the same number.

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

}  // namespace stab
