// SPDX-License-Identifier: MIT
#pragma once
/// The mesh-level bake: from a validated tetrahedral mesh to a baked stab::Model (docs/design.md).
///
/// Why one call: classification, the modal bound, the filter and the constraint choice all
/// depend on the same per-element quantities; computing them in one pass over the elements
/// (in parallel, with results written by element index so that the output does not depend on
/// the thread count) keeps the bake deterministic and fast.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "stab/bake/spectrum.hpp"
#include "stab/core/model.hpp"
#include "stab/core/log.hpp"
#include "stab/core/types.hpp"
#include "stab/element/element.hpp"

namespace stab::bake {

/// How the bake picks the time step when none is given.
struct AutoStep {
    double filtered_fraction = 0.01;  ///< choose Δt so that this fraction of the elements is filtered (1 %)
};

/// Bake options. Defaults are those of `stab-prep` and are documented in docs/stab-prep.md.
struct Settings {
    Material material;  ///< E, ν, ρ
    double dt = 0;      ///< s; 0 picks one by `auto_step`
    Integrator integrator =
        Integrator::symplectic_euler;  ///< the scheme the model is filtered for (c = 2 undamped)
    double damping = 0;   ///< mass-proportional damping α, 1/s; lowers c (stab::stability_radius)
    double safety = 0.9;  ///< keep ω² ≤ (safety·c/Δt)²; 0.9 as in explicit crash codes
    AutoStep auto_step;   ///< used when dt == 0
    element::ClassifyThresholds thresholds;  ///< shape-class rule
    /// What replaces the removed stiffness (docs/accuracy.md): the paper's class constraints,
    /// modal constraints, the implicit treatment, nothing, or hybrid (mass or implicit per
    /// element; needs the certified selection).
    Treatment treatment = Treatment::class_constraints;
    /// Which elements are filtered: the paper's element bound, or the fewest (in decreasing μe,
    /// λmax of Ke scaled by its corners' assembled masses) that a global Lanczos estimate
    /// certifies (docs/accuracy.md). Where even every element above the element bound filtered
    /// is not certified, the bake logs a warning and returns that model, the element-bound one
    /// (`BakeInfo::selection` says so).
    FilterSelection selection = FilterSelection::element_bound;
    /// Certified selection: accept when the Lanczos estimate is ≤ (1 − margin)·(safety·c/Δt)².
    double certify_margin = 0.01;
    /// Certified selection on a mesh of more elements than this: the element bound selects
    /// instead, with an info message (`Summary::selection_note` says why): the bisection's 10 to
    /// 20 Lanczos estimates cost more than linearly in the mesh (docs/accuracy.md, "Default").
    /// 0: any size.
    std::size_t certify_max_elements = 0;
    /// Hybrid treatment's cost model: a selected element gets mass at its corners instead of the
    /// implicit treatment when their masses must grow by at most this fraction (se − 1, with
    /// se = μe / accepted limit; docs/accuracy.md, "Hybrid"). 0 gives the implicit treatment.
    double hybrid_mass_limit = 0.05;
    LanczosSettings lanczos;  ///< the certified selection's eigensolver
    int threads = 0;          ///< 0: all hardware threads
    ProgressSink progress;    ///< called with elements done / total; may be empty
};

/// What the bake found, for the summary and the JSON report.
struct Summary {
    std::size_t nodes = 0;
    std::size_t tets = 0;
    std::array<std::size_t, shape_class_count> per_class{};           ///< all elements, by ShapeClass
    std::array<std::size_t, shape_class_count> filtered_per_class{};  ///< filtered elements, by ShapeClass
    std::size_t filtered_elements = 0;
    std::size_t filtered_modes = 0;
    std::size_t edge_constraints = 0;
    std::size_t height_constraints = 0;
    std::size_t volume_constraints = 0;
    double dt = 0;                      ///< the step used, s
    bool dt_automatic = false;          ///< true when dt was chosen by AutoStep
    double dt_critical_unfiltered = 0;  ///< min over elements of c/√ω²e (element bound), s
    double gain = 0;                    ///< dt / dt_critical_unfiltered
    double omega2_limit = 0;            ///< (safety·c/dt)², 1/s²
    Treatment treatment = Treatment::class_constraints;
    FilterSelection selection =
        FilterSelection::element_bound;  ///< the model's: element-bound where certified fell back
    std::size_t candidates =
        0;  ///< elements above the element bound (all filtered with FilterSelection::element_bound)
    /// Where the certified selection was asked for and the model is element-bound: why (the mesh
    /// is above `certify_max_elements`, or no selection was certified). Empty otherwise.
    std::string selection_note;
    std::size_t modal_constraints = 0;
    /// Certified selection: candidates whose μe (λmax of Ke scaled by its corners' assembled
    /// masses) alone exceeds ω²_limit. Each must be filtered in any certified model at this Δt:
    /// leaving one unfiltered keeps λmax(M⁻¹K') ≥ μe. A floor for every element-wise treatment.
    std::size_t necessary = 0;
    double certified_lambda = 0;  ///< 1/s², the accepted Lanczos estimate (certified selection)
    double global_lambda_unfiltered =
        0;                 ///< 1/s², Lanczos λmax(M⁻¹K) of the unfiltered model (certified selection)
    int lanczos_runs = 0;  ///< estimates the selection needed
    double certify_seconds = 0;  ///< wall time of the certified selection
    std::size_t mass_elements =
        0;  ///< hybrid: selected elements given mass instead of the implicit treatment
    double added_mass_fraction = 0;  ///< hybrid: mass added / physical mass of the whole mesh
};

/// Bake `mesh` with `settings`. The mesh must have passed validate(); throws stab::Exception with
/// the element index on a problem found while baking (for example a non-finite stiffness).
/// `mesh.fixed` (when given) is baked in and, with the certified selection, removed from the
/// spectrum (a scene may fix more nodes, never fewer: the runtime checks).
/// The result does not depend on the thread count (byte-identical caches).
Model bake(const TetMesh& mesh, const Settings& settings, Summary* summary = nullptr,
           ElementMeasures* measures = nullptr);

/// Check the settings before any work; throws stab::Exception naming the option and its value.
void check_settings(const Settings& settings);

/// The steps Δt at which the filter's limits are normal, finite doubles for `mesh` and the
/// settings' material: ω²limit = (safety·c/Δt)² and every element's me·ω²limit (me = ρVe/4, the
/// eigenvalue bound its modes are clamped to). Outside [min, max] the limit over- or underflows.
/// c is the undamped stability radius. `mesh` must have passed validate().
struct StepRange {
    double min = 0, max = 0;  ///< s
};
StepRange representable_steps(const TetMesh& mesh, const Settings& settings);

/// Refuse a given step (settings.dt > 0) outside representable_steps() before any work: throws
/// stab::Exception naming dt (`--dt`) and the range. bake() calls it; the tools call it first to
/// report it as a bad option.
void check_step(const TetMesh& mesh, const Settings& settings);

}  // namespace stab::bake
