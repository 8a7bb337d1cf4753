// SPDX-License-Identifier: MIT
#pragma once
/// stab-bench on scenes with cuts (docs/stab-bench.md, "Scenes with cuts").
///
/// Why a policy per run: the paper's method keeps Δt through a cut (the cut's new elements are
/// filtered and constrained), but an unfiltered run cannot: its new slivers need a smaller
/// step. So the unfiltered runs (the reference and "unfiltered at its own step") make the cuts
/// without filtering and lower Δt after each one to a fraction of the cut mesh's new global
/// critical step (Lanczos on M⁻¹K, as at the start). Errors are measured on the nodes of the
/// uncut mesh: a cut keeps their indices (its new nodes are appended), and every variant makes
/// the same cuts, so they are followed through it in every run.

#include <cstddef>

#include "stab/core/types.hpp"
#include "stab/runtime/simulation.hpp"

namespace stab::bench {

/// What a run does after a cut.
struct CutPolicy {
    bool lower_dt = false;  ///< lower Δt after each cut (unfiltered runs)
    double fraction = 1;  ///< new Δt = min(Δt, fraction × the cut mesh's global critical step), and within
                          ///< the element bound's certificate for runs that are not forced
};

/// True when the scene cuts (planes or a blade path with at least two samples).
bool has_cuts(const runtime::Scene& scene);

/// Call after Simulation::make_due_cuts() and before the step: when a cut was made since the
/// last call (`cuts_seen` counts them), apply the policy. Returns false when the lowered step was refused
/// (the message in `error`).
bool follow_cuts(runtime::Simulation& sim, const CutPolicy& policy, std::size_t& cuts_seen,
                 std::string& error);

}  // namespace stab::bench
