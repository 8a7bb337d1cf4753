// SPDX-License-Identifier: MIT
// stab-bench's variants (docs/stab-bench.md): what every variant can use (the Context), and the
// table of variant kinds, each with the steps it runs at and how it builds its model and scene.
#pragma once

#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <tuple>
#include <vector>

#include "../common/prepare.hpp"
#include "../common/scene.hpp"
#include "../common/terminal.hpp"
#include "bench_core.hpp"
#include "cuts.hpp"
#include "report.hpp"
#include "stab/bake/bake.hpp"
#include "stab/runtime/simulation.hpp"

namespace stab::bench {

struct Context {
    tools::Scene scene;
    tools::Prepared prepared;         ///< the mesh and its bake at the requested Δt
    cache::Model unfiltered_model;    ///< the same mesh with nothing filtered
    runtime::Scene base_scene;        ///< the runtime scene of the tool's scene
    std::vector<std::uint8_t> fixed;  ///< the runtime's fixed mask
    double omega2_element = 0;        ///< max ω²e (1/s²)
    bench::LambdaMax global;          ///< λmax(M⁻¹K) of the unfiltered model
    double dt_element_critical = 0;   ///< c / √max ω²e (s)
    double dt_global_critical = 0;    ///< c / √λmax (s)
    double dt_element_step = 0;       ///< the element-bound step with the safety factor (s)
    double dt_global_step = 0;        ///< the global step with the safety factor (s)
    double dt_reference = 0;          ///< s
    double dt_requested = 0;          ///< s
    std::vector<double> sweep;        ///< factors of dt_element_step
    /// Bakes by (Δt, treatment, selection).
    std::map<std::tuple<double, Treatment, FilterSelection>, cache::Model> baked;
    /// Lanczos λmax(M⁻¹K) of the mass-scaled model by Δt: both load conventions share the model.
    std::map<double, double> scaled_lambda;
    tools::ProgressBar* bar = nullptr;

    const cache::Model& baked_at(double dt, Treatment treatment = Treatment::class_constraints,
                                 FilterSelection selection = FilterSelection::element_bound) {
        const auto key = std::tuple{dt, treatment, selection};
        auto it = baked.find(key);
        if (it != baked.end())
            return it->second;
        auto settings = tools::bake_settings(scene);
        settings.dt = dt;
        settings.treatment = treatment;
        settings.selection = selection;
        settings.certify_max_elements = 0;  // a variant named certified is certified at any size
        return baked.emplace(key, bake::bake(prepared.mesh, settings)).first->second;
    }
};

/// One Δt a variant kind runs at.
struct StepChoice {
    std::string suffix;                    ///< appended to the kind's name ("" or "_x5")
    double dt = 0;                         ///< s
    double factor = bench::not_available;  ///< of dt_element_step, for sweep entries
};

/// What a variant runs: a model and a runtime scene.
struct Built {
    cache::Model model;
    runtime::Scene scene;
    double added_mass_percent = bench::not_available;
    double certificate =
        bench::not_available;    ///< √λmax(M̃⁻¹K) Δt / c by Lanczos, for the mass-scaling rivals
    bench::CutPolicy cuts = {};  ///< scenes with cuts: what the run does after each (cuts.hpp)
};

/// A row of the variant table. To add a variant, add a row (and its two functions).
struct VariantKind {
    const char* name;
    const char* description;
    std::vector<StepChoice> (*steps)(const Context&);
    Built (*build)(Context&, double dt);
    bool timed_repeats;  ///< false: run once (the reference runs; their time is reported but not repeated)
};

/// The base scene at Δt, forced past the stability check or not.
runtime::Scene scene_at(const Context& c, double dt, bool force);

/// The variant kinds, the reference first: every later row is compared with it.
std::span<const VariantKind> variant_kinds();

}  // namespace stab::bench
