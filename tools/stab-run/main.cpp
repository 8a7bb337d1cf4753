// SPDX-License-Identifier: MIT
// stab-run: steps a baked model (or a scene, baked first) and writes a ParaView .pvd series.
//
//   stab-run wedge_stack.stab --duration 1 --gravity "0 0 -9.81" --fixed-nodes 15
//   stab-run --scene samples/wedges/wedges.scene
//
// Prints the time per step and per simulated second; exits with 1 when the run diverges.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "../common/inverted.hpp"
#include "../common/prepare.hpp"
#include "../common/scene.hpp"
#include "../common/terminal.hpp"
#include "stab/config.hpp"
#include "stab/core/error.hpp"
#include "stab/cache/cache.hpp"
#include "stab/runtime/simulation.hpp"
#if STAB_WITH_VTK
#include "stab/mesh/write.hpp"
#endif

namespace fs = std::filesystem;
using namespace stab;

namespace {

/// The model: a cache given on the command line, or the scene's mesh baked now. `input` is
/// the file the outputs are named after.
cache::Model load_or_bake(tools::Scene& scene, const std::string& positional, fs::path& input) {
    if (!positional.empty() && fs::path(positional).extension() == ".stab") {
        input = positional;
        auto loaded = cache::read(input);
        if (!loaded)
            throw Exception(loaded.error().message);
        if (scene.runtime.dt > 0 && scene.runtime.dt != loaded.value().info.dt)
            log(LogLevel::info, "using dt = " + std::to_string(scene.runtime.dt) +
                                    " s instead of the baked " + std::to_string(loaded.value().info.dt) +
                                    " s");
        return std::move(loaded).value();
    }
    if (!positional.empty())
        scene.mesh = positional;
    if (scene.mesh.empty())
        throw tools::UsageError(
            "no model given: stab-run model.stab, stab-run mesh.vtu, or --scene with [mesh] file");
    input = scene.mesh;
    tools::ProgressBar bar("baking");
    return tools::prepare(scene, bar.sink()).model;
}

/// What the run measured: the status it ended with, the steps done and their times.
struct Measured {
    runtime::StepStatus status = runtime::StepStatus::ok;
    std::int64_t done = 0;
    std::vector<double> step_seconds;
    runtime::PhaseTimes phase_sum;
    double median = 0;  ///< s per step
    double mean = 0;    ///< s per step
    double per = 0;     ///< 1 / steps: the phases' sums times this are their means
    /// The most elements inverted at once over the samples (every frame, and at least 100
    /// times over the run), and the time of that sample: what stab-run names when a run fails.
    std::size_t inverted_max = 0;
    double inverted_time = 0;
};

/// Count the elements inverted at the simulation's positions into m.inverted_max.
void sample_inverted(const runtime::Simulation& sim, double t, Measured& m) {
    const std::size_t n = tools::count_inverted(sim.positions(), sim.model().tets);
    if (n > m.inverted_max) {
        m.inverted_max = n;
        m.inverted_time = t;
    }
}

/// Step `steps` times (or to the first failure), writing a frame every `every` steps.
template <class Frame>
Measured step_run(runtime::Simulation& sim, std::int64_t steps, double dt, int every, Frame& frame) {
    tools::ProgressBar bar("running");
    Measured m;
    const std::int64_t sample = std::max<std::int64_t>(1, steps / 100);
    m.step_seconds.reserve(static_cast<std::size_t>(steps));
    for (; m.done < steps; ++m.done) {
        m.status = sim.step();
        const runtime::PhaseTimes& t = sim.last_step().times;
        m.step_seconds.push_back(t.total);
        m.phase_sum.forces += t.forces;
        m.phase_sum.integrate += t.integrate;
        m.phase_sum.treatment += t.treatment;
        m.phase_sum.health += t.health;
        m.phase_sum.total += t.total;
        if (runtime::is_failure(m.status))
            break;
        if ((m.done + 1) % every == 0)
            frame(m.done + 1);
        if ((m.done + 1) % every == 0 || (m.done + 1) % sample == 0)
            sample_inverted(sim, static_cast<double>(m.done + 1) * dt, m);
        bar.update(static_cast<std::size_t>(m.done + 1), static_cast<std::size_t>(steps));
    }
    bar.done();
    // The last frame is always the state the run ended in, at its end time, also when
    // --output-every does not divide the number of steps (a failed run ends at the failing step).
    if (m.done < steps)
        frame(m.done + 1);
    else if (steps % every != 0)
        frame(steps);
    std::vector<double> sorted = m.step_seconds;
    std::sort(sorted.begin(), sorted.end());
    m.median = sorted.empty() ? 0 : sorted[sorted.size() / 2];
    // The mean is what a simulated second costs (steps that refactorise are rarer and slower
    // than the median one); the phases are means too.
    m.per = sorted.empty() ? 0 : 1.0 / static_cast<double>(sorted.size());
    m.mean = m.phase_sum.total * m.per;
    return m;
}

void print_json(const runtime::Simulation& sim, double dt, const Measured& m, const std::string& pvd) {
    const auto& tot = sim.totals();
    nlohmann::json j;
    j["steps"] = tot.steps;
    j["dt"] = dt;
    j["simulated_seconds"] = sim.time();
    j["seconds_per_step_median"] = m.median;
    j["seconds_per_step_mean"] = m.mean;
    j["seconds_per_simulated_second"] = m.mean / dt;
    j["phase_seconds_per_step"] = {{"forces", m.phase_sum.forces * m.per},
                                   {"integrate", m.phase_sum.integrate * m.per},
                                   {"treatment", m.phase_sum.treatment * m.per},
                                   {"health", m.phase_sum.health * m.per}};
    j["inverted_elements_max"] = m.inverted_max;
    j["inverted_elements_time"] = m.inverted_time;
    j["factorizations"] = tot.projection_factorizations;
    j["projection_iterations"] = tot.projection_iterations;
    j["projection_not_converged"] = tot.projection_not_converged;
    j["max_violation"] = tot.max_violation;
    j["status"] = std::string(runtime::step_status_name(m.status));
    j["cuts"] = sim.cut_reports().size();
    j["tets"] = sim.tet_count();
    j["filtered"] = sim.model().filtered.size();
#if STAB_WITH_VTK
    j["pvd"] = pvd;
#else
    (void)pvd;
#endif
    std::cout << j.dump(2) << '\n';
}

void print_summary(const runtime::Simulation& sim, const fs::path& input, double dt, const Measured& m,
                   const std::string& pvd, std::size_t frames) {
    const auto& tot = sim.totals();
    const double per = m.per;
    std::printf("stab-run %s: %s\n", STAB_VERSION, input.string().c_str());
    std::printf("  model         %zu tets, %zu nodes, %zu constraints\n", sim.tet_count(), sim.node_count(),
                sim.constraint_count());
    std::printf("  steps         %lld of dt = %.4g s (%.4g s simulated)\n", static_cast<long long>(tot.steps),
                dt, sim.time());
    std::printf("  time          %.4g ms per step (mean; median %.4g), %.4g s per simulated second\n",
                1e3 * m.mean, 1e3 * m.median, m.mean / dt);
    std::printf(
        "  phases        forces %.4g, integrate %.4g, treatment %.4g, health %.4g ms per step (mean)\n",
        1e3 * m.phase_sum.forces * per, 1e3 * m.phase_sum.integrate * per, 1e3 * m.phase_sum.treatment * per,
        1e3 * m.phase_sum.health * per);
    std::printf(
        "  projection    %lld iterations, %lld factorisations, %lld steps at the cap, worst violation %.3g\n",
        static_cast<long long>(tot.projection_iterations),
        static_cast<long long>(tot.projection_factorizations),
        static_cast<long long>(tot.projection_not_converged), tot.max_violation);
    if (!sim.cut_reports().empty()) {
        std::size_t rebaked = 0, filtered_new = 0;
        double seconds = 0;
        for (const auto& c : sim.cut_reports()) {
            rebaked += c.rebaked_elements;
            filtered_new += c.newly_filtered;
            seconds += c.seconds_topology + c.seconds_kernels + c.seconds_treatment;
        }
        std::printf(
            "  cuts          %zu: %zu elements re-baked, %zu of them filtered, %.3g ms in all; dt "
            "unchanged\n",
            sim.cut_reports().size(), rebaked, filtered_new, 1e3 * seconds);
    }
    if (m.inverted_max > 0)
        std::printf("  inverted      %zu of %zu elements at once at most (t = %.4g s)\n", m.inverted_max,
                    sim.tet_count(), m.inverted_time);
    std::printf("  status        %s\n", std::string(runtime::step_status_name(m.status)).c_str());
#if STAB_WITH_VTK
    std::printf("  wrote         %s (%zu frames)\n", pvd.c_str(), frames);
#else
    (void)pvd;
    (void)frames;
#endif
}

// model → simulation → steps (and frames) → summary
int run(int argc, char** argv) {
    std::string positional;
    const auto parsed = tools::parse_command_line(tools::Tool::run, argc, argv, positional);
    if (!parsed)
        return tools::exit_ok;
    tools::Scene scene = *parsed;
    tools::install_stderr_log("stab-run", scene.output.verbose);

    fs::path input;
    cache::Model model = load_or_bake(scene, positional, input);
    const double dt = scene.runtime.dt > 0 ? scene.runtime.dt : model.info.dt;
    const auto steps = static_cast<std::int64_t>(std::ceil(scene.duration / dt - 1e-9));
    const int every = scene.output.every > 0 ? scene.output.every
                                             : std::max(1, static_cast<int>(std::lround(1.0 / (60.0 * dt))));
    const fs::path dir =
        scene.output.dir.empty() ? input.parent_path() / (input.stem().string() + "_run") : scene.output.dir;

    auto created = runtime::Simulation::create(std::move(model), scene.runtime);
    if (!created)
        throw Exception(std::string(runtime::error_code_name(created.error().code)) + ": " +
                        created.error().message);
    runtime::Simulation sim = std::move(created).value();

#if STAB_WITH_VTK
    mesh::PvdSeriesWriter writer(dir, input.stem().string(), sim.model());
    std::vector<double> displacement(3 * sim.node_count()), violation(sim.tet_count());
    std::size_t cuts_seen = 0;
    // A frame's time is its step count times dt: the runtime's clock sums dt step by step, and
    // its rounding would show in the .pvd (0.010499999999999997 after 15 steps of 0.7 ms).
    auto frame = [&](std::int64_t step) {
        if (sim.cut_reports().size() != cuts_seen) {  // a cut changed the mesh: new topology from here on
            cuts_seen = sim.cut_reports().size();
            writer.set_mesh(sim.model().tets, sim.node_count());
            writer.set_filtered_modes(sim.model().filtered_modes);
            displacement.resize(3 * sim.node_count());
            violation.resize(sim.tet_count());
        }
        const auto x = sim.positions();
        const auto& rest = sim.model().rest_positions;
        for (std::size_t i = 0; i < x.size(); ++i)
            displacement[i] = x[i] - rest[i];
        (void)sim.element_violation(violation);
        writer.write_frame(static_cast<double>(step) * dt, x, displacement, sim.velocities(),
                           sim.model().shape_class, violation);
    };
    frame(0);
#else
    log(LogLevel::warning, "built without VTK: no .pvd series written");
    auto frame = [](std::int64_t) {};
#endif

    const Measured m = step_run(sim, steps, dt, every, frame);
#if STAB_WITH_VTK
    const std::string pvd = writer.finish().string();
    const std::size_t frames = writer.frame_count();
#else
    const std::string pvd;
    const std::size_t frames = 0;
#endif
    if (scene.output.json)
        print_json(sim, dt, m, pvd);
    else if (!scene.output.quiet)
        print_summary(sim, input, dt, m, pvd, frames);
    if (runtime::is_failure(m.status)) {
        std::cerr << "stab-run: error: the run failed at step " << sim.totals().steps
                  << " (t = " << sim.time() << " s): " << runtime::step_status_name(m.status) << '\n';
        if (m.inverted_max > 0)
            std::cerr << "stab-run: note: before it, " << m.inverted_max << " of " << sim.tet_count()
                      << " elements were inverted at once (t = " << m.inverted_time
                      << " s): the corotated linear model has no stable step on inverting elements, "
                         "whatever the treatment; is the body crushed by its weight (its units: "
                         "--mesh-scale), its loads or its supports? (docs/stability.md, \"Inverted "
                         "elements\")\n";
        return tools::exit_failure;
    }
    return tools::exit_ok;
}

}  // namespace

int main(int argc, char** argv) { return stab::tools::guarded_main("stab-run", run, argc, argv); }
