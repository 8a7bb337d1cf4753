// SPDX-License-Identifier: MIT
// The variant kinds of stab-bench: each kind's steps and builder, and their table.
#include "variants.hpp"

#include <cmath>
#include <cstdio>
#include <iterator>

#include "stab/config.hpp"

namespace stab::bench {

runtime::Scene scene_at(const Context& c, double dt, bool force) {
    runtime::Scene s = c.base_scene;
    s.dt = dt;
    s.force_dt = force;
    return s;
}

namespace {

std::vector<StepChoice> at_requested_and_sweep(const Context& c) {
    std::vector<StepChoice> v{{"", c.dt_requested}};
    for (double f : c.sweep) {
        const double dt = f * c.dt_element_step;
        if (std::abs(dt - c.dt_requested) <= 1e-9 * dt) {
            v.front().factor = f;
            continue;
        }
        char buf[32];
        std::snprintf(buf, sizeof buf, "_x%g", f);
        v.push_back({buf, dt, f});
    }
    return v;
}

// Unfiltered runs cut without filtering and keep their ratio to the global critical step
// through the cuts (cuts.hpp).
Built unfiltered_run(Context& c, double dt, bool force) {
    Built b{c.unfiltered_model, scene_at(c, dt, force)};
    b.scene.cut.filter = false;
    b.cuts = {bench::has_cuts(b.scene), dt / c.dt_global_critical};
    return b;
}
Built unfiltered_forced(Context& c, double dt) { return unfiltered_run(c, dt, true); }
Built unfiltered_certified(Context& c, double dt) { return unfiltered_run(c, dt, false); }

Built method(Context& c, double dt) { return {c.baked_at(dt), scene_at(c, dt, false)}; }

Built no_projection(Context& c, double dt) {
    Built b{c.baked_at(dt), scene_at(c, dt, false)};
    b.scene.filtered_treatment = runtime::FilteredTreatmentKind::none;
    return b;
}

/// A variant baked with `treatment` and `selection` and run as baked.
template <Treatment T, FilterSelection S>
Built baked_as(Context& c, double dt) {
    return {c.baked_at(dt, T, S), scene_at(c, dt, false)};
}

/// The implicit treatment on the certified selection, its CG preconditioned by P instead of the
/// default block-Jacobi (the rest-frame or the capacitance factor, for comparison with
/// `implicit_certified`).
template <runtime::ImplicitPreconditioner P>
Built implicit_certified_with(Context& c, double dt) {
    Built b = baked_as<Treatment::implicit, FilterSelection::certified>(c, dt);
    b.scene.implicit.preconditioner = P;
    return b;
}

/// The hybrid treatment on selection S: the mass it added is reported like the rivals'.
template <FilterSelection S>
Built hybrid(Context& c, double dt) {
    Built b = baked_as<Treatment::hybrid, S>(c, dt);
    b.added_mass_percent = 100.0 * added_mass_fraction(b.model);
    return b;
}

/// The clamp limit ω²_limit = (safety · c / Δt)² of the scene's integrator at Δt (1/s²).
double limit_at(const Context& c, double dt) {
    return std::pow(c.scene.bake.safety *
                        runtime::stability_radius(c.scene.bake.integrator, c.scene.bake.damping, dt) / dt,
                    2);
}

/// √λ Δt / c: the certificate's margin (≤ 1 is stable) of a global estimate λ at Δt.
double margin(const Context& c, double lambda, double dt) {
    return std::sqrt(lambda) * dt /
           runtime::stability_radius(c.scene.bake.integrator, c.scene.bake.damping, dt);
}

// Mass scaling as crash codes do it: body loads act on the scaled mass (Scene::gravity is an
// acceleration), so free fall stays exact and the static sag grows with the added mass.
Built mass_scaling_weighted(Context& c, double dt) {
    Built b{c.unfiltered_model, scene_at(c, dt, false)};
    b.added_mass_percent = bench::scale_mass(b.model, limit_at(c, dt)).added_mass_percent;
    auto it = c.scaled_lambda.find(dt);
    if (it == c.scaled_lambda.end())
        it = c.scaled_lambda.emplace(dt, bench::global_lambda_max(b.model, c.fixed).lambda_max).first;
    b.certificate = margin(c, it->second, dt);
    return b;
}

// Mass scaling with physical loads: the added mass carries no gravity (gravity becomes the
// nodal forces m_physical · g on the free nodes), so the static answer stays exact.
Built mass_scaling(Context& c, double dt) {
    Built b = mass_scaling_weighted(c, dt);
    bench::gravity_on_physical_mass(b.scene, c.unfiltered_model.node_mass, c.fixed);
    return b;
}

// Selective mass scaling: mass on the deformation modes of the too-stiff elements only, solved
// by PCG at every kick; gravity on the physical mass (translations keep their mass).
Built selective_mass_scaling(Context& c, double dt) {
    Built b{c.unfiltered_model, scene_at(c, dt, false)};
    const bench::SelectiveScaling sms = bench::selective_mass(b.model, limit_at(c, dt));
    b.added_mass_percent = sms.added_mass_percent;
    b.scene.selective_mass.elements = sms.elements;
    b.scene.selective_mass.beta = sms.beta;
    b.certificate = margin(c, bench::selective_lambda_max(b.model, c.fixed, sms).lambda_max, dt);
    return b;
}

// Linearly implicit backward Euler on the unfiltered model (SOFA's and Vega FEM's choice):
// stable at any step, so it runs at every Δt of the sweep.
Built backward_euler(Context& c, double dt) {
    Built b{c.unfiltered_model, scene_at(c, dt, false)};
    b.scene.integrator = Integrator::backward_euler;
    b.scene.cut.filter = false;
    return b;
}

// The reference must stay first: every later row is compared with it.
const VariantKind kinds[] = {
    {"reference", "unfiltered at Δt_ref, well below every other step (the truth)",
     [](const Context& c) {
         return std::vector<StepChoice>{{"", c.dt_reference}};
     },
     unfiltered_forced, false},
    {"reference_half", "unfiltered at Δt_ref / 2: its error is the reference's convergence check",
     [](const Context& c) {
         return std::vector<StepChoice>{{"", 0.5 * c.dt_reference}};
     },
     unfiltered_forced, false},
    {"unfiltered_global", "unfiltered at its own largest stable Δt (global λmax, safety factor; forced)",
     [](const Context& c) {
         return std::vector<StepChoice>{{"", c.dt_global_step}};
     },
     unfiltered_forced, true},
    {"unfiltered_element", "unfiltered at the element-bound step (certified; what stab-prep allows)",
     [](const Context& c) {
         return std::vector<StepChoice>{{"", c.dt_element_step, 1.0}};
     },
     unfiltered_certified, true},
    {"unfiltered_method_dt", "unfiltered at the method's Δt (forced; expected to diverge)",
     [](const Context& c) {
         return std::vector<StepChoice>{{"", c.dt_requested}};
     },
     unfiltered_forced, true},
    {"method", "the paper: modal filter + class constraints by fast projection", at_requested_and_sweep,
     method, true},
    {"no_projection", "the filter alone, no constraints (ablation)", at_requested_and_sweep, no_projection,
     true},
    {"mass_scaling",
     "unfiltered, mass added to too-stiff elements until their bound fits Δt; loads on the physical mass "
     "(statics exact)",
     at_requested_and_sweep, mass_scaling, true},
    {"mass_scaling_weighted",
     "mass scaling with body loads on the scaled mass, as crash codes do (free fall exact)",
     at_requested_and_sweep, mass_scaling_weighted, true},
    {"selective_mass_scaling",
     "unfiltered, mass added to the deformation modes of too-stiff elements only (PCG on M + Λ each kick)",
     at_requested_and_sweep, selective_mass_scaling, true},
    {"backward_euler",
     "unfiltered, linearly implicit backward Euler (one Newton step, warm-started Jacobi-PCG; stable at any "
     "Δt)",
     at_requested_and_sweep, backward_euler, true},
    {"method_certified", "class constraints on the certified selection (fewest filtered, Lanczos-certified)",
     at_requested_and_sweep, baked_as<Treatment::class_constraints, FilterSelection::certified>, true},
    {"modal", "modal constraints (one per clamped mode) on the element-bound selection",
     at_requested_and_sweep, baked_as<Treatment::modal_constraints, FilterSelection::element_bound>, true},
    {"modal_certified", "modal constraints on the certified selection", at_requested_and_sweep,
     baked_as<Treatment::modal_constraints, FilterSelection::certified>, true},
    {"implicit", "removed stiffness linearly implicit, element-bound selection", at_requested_and_sweep,
     baked_as<Treatment::implicit, FilterSelection::element_bound>, true},
    {"implicit_certified", "removed stiffness linearly implicit, certified selection", at_requested_and_sweep,
     baked_as<Treatment::implicit, FilterSelection::certified>, true},
    {"hybrid",
     "per element, mass at its corners (when they grow by at most hybrid-mass-limit) or the implicit "
     "treatment; "
     "certified as a whole",
     at_requested_and_sweep, hybrid<FilterSelection::certified>, true},
    {"hybrid_element",
     "per element above the element bound, mass scaling (while no node's mass grows by more than "
     "hybrid-mass-limit) or the implicit treatment; certified by the element bound",
     at_requested_and_sweep, hybrid<FilterSelection::element_bound>, true},
    {"implicit_certified_rest_frame",
     "implicit_certified with its CG preconditioned by the rest-frame factorisation (the default is "
     "block-Jacobi)",
     at_requested_and_sweep, implicit_certified_with<runtime::ImplicitPreconditioner::rest_frame>, true},
    {"implicit_certified_capacitance",
     "implicit_certified with its CG preconditioned by the exact inverse of each step's system, "
     "from a factor of the capacitance matrix I + U^T M^-1 U (the default is block-Jacobi)",
     at_requested_and_sweep, implicit_certified_with<runtime::ImplicitPreconditioner::capacitance>, true},
};

}  // namespace

std::span<const VariantKind> variant_kinds() { return kinds; }

}  // namespace stab::bench
