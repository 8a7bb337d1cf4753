// SPDX-License-Identifier: MIT
// stab-bench: error against run time for the variants of a scene (docs/stab-bench.md).
//
//   stab-bench samples/wedges/wedges.scene                    # bench.csv, bench.md, bench.svg
//   stab-bench samples/wedges/wedges.scene --quick --duration 0.2 --output-dir /tmp/b
//
// Every variant is a row of `variant_kinds` below: which steps it runs at and how its model and
// runtime scene are built. The reference and every other run are sampled at common times and
// compared with the metrics of bench_core.hpp. docs/stab-bench.md has the formulas and columns.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "../common/inverted.hpp"
#include "../common/prepare.hpp"
#include "../common/scene.hpp"
#include "../common/terminal.hpp"
#include "bench_core.hpp"
#include "variants.hpp"
#include "cuts.hpp"
#include "report.hpp"
#include "stab/bake/bake.hpp"
#include "stab/config.hpp"
#include "stab/core/error.hpp"
#include "stab/runtime/simulation.hpp"

namespace fs = std::filesystem;
using namespace stab;

namespace {

using Clock = std::chrono::steady_clock;
using bench::Built;
using bench::Context;
using bench::StepChoice;
using bench::VariantKind;

// ---------------------------------------------------------------------------------------------
// Running one variant

struct RunOutput {
    runtime::StepStatus status = runtime::StepStatus::ok;
    std::string error;  ///< create() refused
    long long steps = 0;
    double stepping_seconds = 0;  ///< wall time inside step()/advance()
    bench::Trajectory trajectory;
    std::vector<double> kinetic, elastic, potential;
    std::vector<std::uint8_t> inverted;
    double max_violation = 0;
    bool has_constraints = false;
    long long projection_iterations = 0;
    long long projection_not_converged = 0;
    double time = 0;  ///< s simulated at the end (Δt may change at a cut)
};

/// The run's totals into `o`.
RunOutput& finish(const runtime::Simulation& sim, RunOutput& o) {
    o.steps = sim.totals().steps;
    o.time = sim.time();
    o.max_violation = std::max(o.max_violation, sim.totals().max_violation);
    o.projection_iterations = sim.totals().projection_iterations;
    o.projection_not_converged = sim.totals().projection_not_converged;
    return o;
}

/// run_variant for scenes with cuts: step by step (Δt may change at a cut), the samples over
/// the nodes of the uncut mesh (cuts.hpp).
template <class Observe>
RunOutput run_with_cuts(runtime::Simulation& sim, const bench::CutPolicy& policy,
                        const std::vector<double>& times, bool record, const std::function<void()>& tick,
                        RunOutput& o, Observe& observe) {
    const std::size_t values = 3 * sim.node_count();
    std::vector<double> prev(values), sample(values);
    std::size_t cuts_seen = 0;
    double t_prev = 0;
    if (record) {
        o.trajectory = {};
        o.trajectory.push(0, sim.positions().first(values));
    }
    for (std::size_t k = 1; k < times.size() && !runtime::is_failure(o.status); ++k) {
        while (sim.time() < times[k] - 1e-9 * sim.dt()) {
            if (record)
                std::copy_n(sim.positions().begin(), values, prev.begin());
            t_prev = sim.time();
            const auto t0 = Clock::now();
            std::string error;  // the cuts due now first, so that Δt is lowered before the step
            o.status = sim.make_due_cuts();
            if (!bench::follow_cuts(sim, policy, cuts_seen, error))
                o.error = error;
            if (!runtime::is_failure(o.status) && o.error.empty())
                o.status = sim.step();
            o.stepping_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
            if (runtime::is_failure(o.status) || !o.error.empty())
                break;
        }
        if (runtime::is_failure(o.status) || !o.error.empty())
            break;
        if (record) {
            const double w = (times[k] - t_prev) / (sim.time() - t_prev);
            const auto x = sim.positions();
            for (std::size_t i = 0; i < values; ++i)
                sample[i] = prev[i] + w * (x[i] - prev[i]);
            o.trajectory.push(times[k], sample);
            observe();
        }
        if (tick)
            tick();
    }
    return finish(sim, o);
}

/// Runs `b` over `times` (ascending, times[0] = 0). With `record`, the positions at each
/// sample time are interpolated linearly between the two steps around it, and energies,
/// inversions and violations are read at the step that reaches it.
RunOutput run_variant(const Built& b, const std::vector<double>& times, bool record,
                      const std::function<void()>& tick) {
    RunOutput o;
    auto created = runtime::Simulation::create(b.model, b.scene);
    if (!created) {
        o.error =
            std::string(runtime::error_code_name(created.error().code)) + ": " + created.error().message;
        return o;
    }
    runtime::Simulation sim = std::move(created).value();
    const double dt = sim.dt();
    const std::size_t t = sim.tet_count();
    o.has_constraints = sim.constraint_count() > 0;
    std::vector<double> violation(t), prev, sample(3 * sim.node_count());
    auto observe = [&] {
        const auto e = sim.energy();
        o.kinetic.push_back(e.kinetic);
        o.elastic.push_back(e.elastic);
        o.potential.push_back(e.potential);
        tools::mark_inverted(sim.positions(), sim.model().tets, o.inverted);
        if (o.has_constraints && sim.element_violation(violation))
            for (double v : violation)
                o.max_violation = std::max(o.max_violation, v);
    };
    auto timed = [&](auto&& f) {
        const auto t0 = Clock::now();
        o.status = f();
        o.stepping_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    };
    if (record) {
        o.trajectory.push(0, sim.positions());
        observe();
    }
    if (bench::has_cuts(b.scene))
        return run_with_cuts(sim, b.cuts, times, record, tick, o, observe);
    long long done = 0;
    for (std::size_t k = 1; k < times.size(); ++k) {
        const long long target = static_cast<long long>(std::ceil(times[k] / dt - 1e-9));
        if (target > done) {
            if (target - 1 > done)
                timed([&] { return sim.advance(target - 1 - done); });
            if (runtime::is_failure(o.status))
                break;
            if (record)
                prev.assign(sim.positions().begin(), sim.positions().end());
            timed([&] { return sim.step(); });
            done = target;
            if (runtime::is_failure(o.status))
                break;
        }
        if (record) {
            const double w = (times[k] - static_cast<double>(done - 1) * dt) / dt;
            const auto x = sim.positions();
            for (std::size_t i = 0; i < x.size(); ++i)
                sample[i] = prev[i] + w * (x[i] - prev[i]);
            o.trajectory.push(times[k], sample);
            observe();
        }
        if (tick)
            tick();
    }
    return finish(sim, o);
}

/// stderr as the other tools, without the runtime's warnings about forced steps and diverged
/// runs (intended here, and reported in the table) unless --verbose.
void install_log(bool verbose) {
    set_log_sink([verbose](LogLevel level, std::string_view message) {
        static std::mutex mutex;
        if (!verbose && (level == LogLevel::debug || message.starts_with("stab::runtime:")))
            return;
        const char* tag = level == LogLevel::error     ? "error: "
                          : level == LogLevel::warning ? "warning: "
                                                       : "";
        std::lock_guard lock(mutex);
        std::cerr << "stab-bench: " << tag << message << '\n';
    });
}

double median(std::vector<double> v) {
    if (v.empty())
        return bench::not_available;
    std::sort(v.begin(), v.end());
    const std::size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::string fmt(const char* f, double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, f, v);
    return buf;
}

// ---------------------------------------------------------------------------------------------

/// --quick's shortcuts (unless the option they replace was given) and the default sweep.
void settle_bench_options(tools::Scene& scene) {
    if (scene.bench.quick) {
        scene.bench.repeats = 1;
        if (!scene.duration_on_command_line)
            scene.duration = std::min(scene.duration, 0.25);
        if (scene.bench.sweep.empty())
            scene.bench.sweep = {2, 10};
    }
    if (scene.bench.sweep.empty())
        scene.bench.sweep = {1, 2, 5, 10, 20};
}

/// The model at the requested step, its unfiltered twin, and the steps that follow from them.
void measure_steps(Context& c) {
    const tools::Scene& scene = c.scene;
    {
        tools::ProgressBar bar("baking");
        c.prepared = tools::prepare(scene, bar.sink());
    }
    c.unfiltered_model = bench::unfiltered(c.prepared.model);
    c.base_scene = scene.runtime;
    c.dt_requested = scene.bake.dt;
    {
        auto probe =
            runtime::Simulation::create(c.unfiltered_model, bench::scene_at(c, c.dt_requested, true));
        if (!probe)
            throw Exception(std::string(runtime::error_code_name(probe.error().code)) + ": " +
                            probe.error().message);
        const auto mask = probe.value().fixed_mask();
        c.fixed.assign(mask.begin(), mask.end());
    }
    for (double w : c.unfiltered_model.omega2)
        c.omega2_element = std::max(c.omega2_element, w);
    c.global = bench::global_lambda_max(c.unfiltered_model, c.fixed);
    if (!c.global.converged)
        log(LogLevel::warning, "the Lanczos estimate did not converge; its best value is used");
    const auto integ = scene.bake.integrator;
    c.dt_element_critical = bench::stable_step(c.omega2_element, integ, scene.bake.damping, 1.0);
    c.dt_global_critical = bench::stable_step(c.global.lambda_max, integ, scene.bake.damping, 1.0);
    // A hair below the bound, so that the sweep's factor 1 filters nothing even where many
    // elements share the largest ω²e (a mesh of congruent tets).
    c.dt_element_step =
        (1 - 1e-9) * bench::stable_step(c.omega2_element, integ, scene.bake.damping, scene.bake.safety);
    c.dt_global_step = bench::stable_step(c.global.lambda_max, integ, scene.bake.damping, scene.bake.safety);
    c.sweep = scene.bench.sweep;
    // The reference is finer than the global critical step and than every other variant, or
    // (reference-basis = global, for meshes whose element bound is tiny) a fraction of the
    // global critical step alone; the halving check says whether it resolves the errors.
    double smallest = std::min({c.dt_global_critical, c.dt_global_step, c.dt_element_step, c.dt_requested});
    for (double f : c.sweep)
        smallest = std::min(smallest, f * c.dt_element_step);
    c.dt_reference =
        scene.bench.reference_fraction * (scene.bench.reference_global ? c.dt_global_critical : smallest);
}

struct Planned {
    const VariantKind* kind;
    StepChoice step;
};

/// The runs, in the table's order (the reference first): every step of every kind asked for,
/// and the kinds that always run. An unknown kind is a usage error.
std::vector<Planned> plan_variants(const Context& c) {
    const auto& variants = c.scene.bench.variants;
    for (const auto& name : variants) {
        bool known = false;
        std::string names;
        for (const auto& k : bench::variant_kinds()) {
            known = known || name == k.name;
            names += std::string(names.empty() ? "" : ", ") + k.name;
        }
        if (!known)
            throw tools::UsageError("unknown variant '" + name + "' in bench.variants (known: " + names +
                                    ")");
    }
    auto wanted = [&](const VariantKind& k) {
        const std::string n = k.name;
        if (variants.empty() || n == "reference" || n == "reference_half" || n == "unfiltered_global" ||
            n == "unfiltered_method_dt")
            return true;
        return std::find(variants.begin(), variants.end(), n) != variants.end();
    };
    std::vector<Planned> plan;
    for (const auto& k : bench::variant_kinds())
        if (wanted(k))
            for (const auto& s : k.steps(c))
                plan.push_back({&k, s});
    return plan;
}

/// A row's status from its first run: refused, diverged, capped (a projection or solve hit
/// its cap: not a finished run at this cost) or ok.
void classify_run(bench::Row& r, const RunOutput& first) {
    if (!first.error.empty()) {
        r.status = "refused";
        r.detail = first.error;
        return;
    }
    if (runtime::is_failure(first.status)) {
        r.status = "diverged";
        r.detail = std::string(runtime::step_status_name(first.status)) +
                   " at t = " + fmt("%.4g", first.time) + " s";
        return;
    }
    if (first.projection_not_converged > 0) {
        r.status = "capped";
        r.detail = std::to_string(first.projection_not_converged) + " of " + std::to_string(first.steps) +
                   " steps hit the projection or solver cap";
    } else {
        r.status = "ok";
        r.detail = std::string(runtime::step_status_name(first.status));
    }
    r.inverted_elements = std::count(first.inverted.begin(), first.inverted.end(), std::uint8_t{1});
    if (first.has_constraints)
        r.max_violation = first.max_violation;
}

/// Run the plan. The reference runs first; every other run is compared with it as soon as it
/// ends, so that only the reference's samples are kept (#samples × #nodes × 3 doubles each).
std::vector<bench::Row> run_plan(Context& c, const std::vector<Planned>& plan,
                                 const std::vector<double>& times) {
    const int repeats_asked = c.scene.bench.repeats;
    std::size_t total_ticks = 0, ticks = 0;
    for (const auto& p : plan)
        total_ticks += (p.kind->timed_repeats ? repeats_asked : 1) * (times.size() - 1);
    const auto& rest = c.unfiltered_model.rest_positions;
    const auto& mass = c.unfiltered_model.node_mass;
    std::vector<bench::Row> rows;
    bench::Trajectory ref;
    double energy_scale = 0;
    tools::ProgressBar bar("benchmarking", std::chrono::milliseconds(300));
    auto tick = [&] { bar.update(++ticks, total_ticks); };
    for (const auto& p : plan) {
        bench::Row r;
        r.variant = std::string(p.kind->name) + p.step.suffix;
        r.kind = p.kind->name;
        r.description = p.kind->description;
        r.sweep_factor = p.step.factor;
        r.dt = p.step.dt;
        r.dt_over_element_critical = r.dt / c.dt_element_critical;
        r.dt_over_global_critical = r.dt / c.dt_global_critical;
        const std::size_t ticks_before = ticks;
        Built b = p.kind->build(c, r.dt);
        r.added_mass_percent = b.added_mass_percent;
        r.filtered_elements = static_cast<long long>(b.model.filtered.size());
        RunOutput first = run_variant(b, times, true, tick);
        std::vector<double> per_step;
        const int repeats = p.kind->timed_repeats ? repeats_asked : 1;
        const bool failed = !first.error.empty() || runtime::is_failure(first.status);
        if (first.steps > 0)
            per_step.push_back(first.stepping_seconds / static_cast<double>(first.steps));
        for (int i = 1; i < repeats && !failed; ++i) {
            const RunOutput again = run_variant(b, times, false, tick);
            if (again.steps > 0)
                per_step.push_back(again.stepping_seconds / static_cast<double>(again.steps));
        }
        ticks = ticks_before + static_cast<std::size_t>(repeats) * (times.size() - 1);
        bar.update(ticks, total_ticks);
        r.repeats = static_cast<int>(per_step.size());
        r.seconds_per_step = median(per_step);
        if (!per_step.empty()) {
            r.seconds_per_step_min = *std::min_element(per_step.begin(), per_step.end());
            r.seconds_per_step_max = *std::max_element(per_step.begin(), per_step.end());
        }
        r.certificate = b.certificate;
        r.seconds_per_simulated_second = r.seconds_per_step / r.dt;
        r.steps = first.steps;
        r.constraints = static_cast<long long>(b.model.edge_rest.size() + b.model.height_rest.size() +
                                               b.model.volume_rest.size() + b.model.modal_element.size());
        r.projection_iterations_per_step =
            first.steps > 0
                ? static_cast<double>(first.projection_iterations) / static_cast<double>(first.steps)
                : 0;
        r.projection_not_converged_steps = first.projection_not_converged;
        classify_run(r, first);
        if (rows.empty()) {
            if (r.status != "ok")
                throw Exception("the reference run failed (" + r.detail + "): lower --reference-fraction");
            ref = std::move(first.trajectory);
            energy_scale = bench::moving_energy(first.kinetic, first.elastic);
        } else if (r.status == "ok" || r.status == "capped") {
            r.trajectory_error = bench::trajectory_error(first.trajectory, ref, rest, mass);
            r.final_error = bench::final_error(first.trajectory, ref, rest, mass);
        }
        if (r.status == "ok" || r.status == "capped")
            r.energy_drift = bench::energy_drift(first.kinetic, first.elastic, first.potential, energy_scale);
        rows.push_back(std::move(r));
    }
    bar.done();
    return rows;
}

struct ReferenceCheck {
    std::string text;
    bool converged = false;
};

/// The reference check: halving Δt_ref against the errors of the other variants. An error is
/// resolved when it is at least ten times the change.
ReferenceCheck check_reference(const std::vector<bench::Row>& rows) {
    const bench::Row* half = nullptr;
    for (const auto& r : rows)
        if (r.variant == "reference_half" && r.status == "ok") {
            half = &r;
            break;
        }
    std::ostringstream check;
    ReferenceCheck out;
    if (half) {
        std::size_t measured = 0, resolved = 0;
        std::string unresolved;
        for (const auto& r : rows) {
            if (r.kind == "reference" || r.kind == "reference_half" || !std::isfinite(r.trajectory_error))
                continue;
            ++measured;
            if (r.trajectory_error >= 10 * half->trajectory_error)
                ++resolved;
            else
                unresolved += (unresolved.empty() ? "" : ", ") + r.variant + " " +
                              fmt("%.3g", 100 * r.trajectory_error) + " %";
        }
        out.converged = resolved == measured;
        check << "Reference check: halving Δt_ref changes the trajectory by "
              << fmt("%.3g", 100 * half->trajectory_error) << " % and the final state by "
              << fmt("%.3g", 100 * half->final_error) << " % (for this first-order "
              << "integrator about the reference's own error). " << resolved << " of " << measured
              << " trajectory errors are at least 10 times larger";
        if (out.converged)
            check << ": the reference resolves every error in the table.";
        else
            check << "; not resolved (of the order of the reference's own error): " << unresolved
                  << ". Lower --reference-fraction to resolve them.";
    } else {
        check << "Reference check: the run at Δt_ref / 2 failed; the reference is not checked.";
    }
    out.text = check.str();
    return out;
}

/// The report's header: the scene, the critical steps, the reference and its check.
std::string report_header(const Context& c, const std::string& object, const fs::path& base,
                          const std::string& check) {
    const tools::Scene& scene = c.scene;
    std::ostringstream header;
    header << "# stab-bench: " << object << "\n\n"
           << "Scene `" << base.string() << "`: " << c.prepared.summary.tets << " tets, "
           << c.prepared.summary.nodes << " nodes ("
           << std::count(c.fixed.begin(), c.fixed.end(), std::uint8_t{1}) << " fixed), "
           << fmt("%.4g", scene.duration) << " s simulated, " << scene.bench.samples << " samples, "
           << "median of " << scene.bench.repeats << " timed runs, integrator "
           << tools::integrator_name(scene.bake.integrator) << ", damping " << fmt("%g", scene.bake.damping)
           << " /s, safety " << fmt("%g", scene.bake.safety) << ".\n\n"
           << "Critical steps: element bound " << fmt("%.4g", c.dt_element_critical)
           << " s (max ω²e = " << fmt("%.4g", c.omega2_element) << " /s²), global "
           << fmt("%.4g", c.dt_global_critical)
           << " s (Lanczos λmax(M⁻¹K) = " << fmt("%.4g", c.global.lambda_max) << " /s² over "
           << c.global.free_dofs << " free DOFs; the element bound is "
           << fmt("%.3g", c.omega2_element / c.global.lambda_max)
           << " times the true value). Element-bound step with safety: " << fmt("%.4g", c.dt_element_step)
           << " s; the sweep multiplies it. Δt_ref = " << fmt("%.4g", c.dt_reference)
           << (scene.bench.reference_global ? " s (reference-fraction × the global critical step).\n\n"
                                            : " s (reference-fraction × the smallest of the global critical "
                                              "step and every variant's Δt).\n\n")
           << check << "\n\n"
           << "Errors are mass-weighted RMS position differences to the reference, relative to the "
              "reference's RMS "
              "displacement from rest (docs/stab-bench.md).\n\n";
    return header.str();
}

// options → steps → plan → runs → speed-ups, front and reference check → report
int run(int argc, char** argv) {
    std::string positional;
    const auto parsed = tools::parse_command_line(tools::Tool::bench, argc, argv, positional);
    if (!parsed)
        return tools::exit_ok;
    Context c;
    c.scene = *parsed;
    tools::Scene& scene = c.scene;
    install_log(scene.output.verbose);
    if (!positional.empty())
        throw tools::UsageError("stab-bench takes a scene file (.scene), not '" + positional + "'");
    if (scene.scene_file.empty() && scene.mesh.empty())
        throw tools::UsageError("no scene given: stab-bench scene-file [options] (see stab-bench --help)");
    if (!(scene.bake.dt > 0))
        throw tools::UsageError("stab-bench needs the method's step: set [time] dt or --dt");
    settle_bench_options(scene);
    const fs::path base = scene.scene_file.empty() ? scene.mesh : scene.scene_file;
    const std::string object = base.stem().string();
    const fs::path dir =
        scene.output.dir.empty() ? base.parent_path() / (object + "_bench") : scene.output.dir;

    measure_steps(c);
    std::vector<double> times(static_cast<std::size_t>(scene.bench.samples) + 1);  // common sample times
    for (std::size_t k = 0; k < times.size(); ++k)
        times[k] = scene.duration * static_cast<double>(k) / static_cast<double>(scene.bench.samples);
    const auto plan = plan_variants(c);
    auto rows = run_plan(c, plan, times);
    bench::add_speedups(rows);
    bench::mark_front(rows);
    const ReferenceCheck check = check_reference(rows);
    const std::string header = report_header(c, object, base, check.text);

    fs::create_directories(dir);
    bench::write_csv(dir / "bench.csv", rows);
    bench::write_markdown(dir / "bench.md", object, header, rows);
    bench::write_svg(dir / "bench.svg", "stab-bench: " + object + " (error against run time)", rows);

    if (scene.output.json) {
        std::cout << "{\"csv\": \"" << (dir / "bench.csv").string()
                  << "\", \"reference_converged\": " << (check.converged ? "true" : "false") << "}\n";
    } else if (!scene.output.quiet) {
        std::printf("stab-bench %s: %s\n\n", STAB_VERSION, base.string().c_str());
        std::cout << header << bench::front_summary(rows) << '\n'
                  << bench::markdown_table(object, rows) << '\n'
                  << bench::speedup_table(rows) << '\n';
        std::printf("wrote %s, bench.md, bench.svg\n", (dir / "bench.csv").string().c_str());
    }
    return tools::exit_ok;
}

}  // namespace

int main(int argc, char** argv) { return stab::tools::guarded_main("stab-bench", run, argc, argv); }
