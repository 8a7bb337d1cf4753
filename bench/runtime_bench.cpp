// SPDX-License-Identifier: MIT
// Runtime benchmarks: ns per tet per step on cube meshes of 10³..10⁶ tets,
// corotational and linear, 1 and 2 threads; the projection's cost per constraint per
// iteration (simplicial, supernodal, CHOLMOD's choice); the saving of skipped phases; and the
// projection's share of a step in the paper's wedge scene.
//
//   stab_bench_runtime                      # 10³..10⁵ tets
//   STAB_BENCH_LARGE=1 stab_bench_runtime   # adds 10⁶ tets (about 20 s more)

#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <random>
#include <string>

#include <benchmark/benchmark.h>

#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/runtime/simulation.hpp"

namespace {

using namespace stab;

const Material material{1e5, 0.3, 1000};

// Unfiltered cube of 6 n³ tets baked at 0.8 of its critical step (cached per n).
const stab::Model& cube_model(int n) {
    static std::map<int, stab::Model> models;
    auto it = models.find(n);
    if (it != models.end())
        return it->second;
    const TetMesh mesh = bake::cube_mesh(n, 1.0);
    bake::Settings s;
    s.material = material;
    s.dt = 1e-9;
    bake::Summary sum;
    bake::bake(bake::cube_mesh(1, 1.0 / n), s, &sum);  // same element shape and size
    s.dt = 0.8 * sum.dt_critical_unfiltered;
    return models.emplace(n, bake::bake(mesh, s)).first->second;
}

// A cube with jittered interior nodes, baked so that `fraction` of its elements are filtered:
// a realistic mix of constraints for the projection.
const stab::Model& jittered_model(int n, double fraction) {
    static std::map<std::pair<int, double>, stab::Model> models;
    auto key = std::make_pair(n, fraction);
    auto it = models.find(key);
    if (it != models.end())
        return it->second;
    TetMesh mesh = bake::cube_mesh(n, 1.0);
    std::mt19937 rng(1);
    const double h = 1.0 / n;
    std::uniform_real_distribution<double> u(-0.12 * h, 0.12 * h);  // keeps every tet positive
    for (auto& p : mesh.points) {
        bool interior = true;
        for (double c : p)
            interior = interior && c > 1e-9 && c < 1 - 1e-9;
        if (interior)
            for (double& c : p)
                c += u(rng);
    }
    bake::Settings s;
    s.material = material;
    s.dt = 0;
    s.auto_step.filtered_fraction = fraction;
    return models.emplace(key, bake::bake(mesh, s)).first->second;
}

runtime::Scene moving_scene() {
    runtime::Scene scene;
    scene.gravity = {0, 0, -9.81};
    scene.initial_angular_velocity = {0.5, 1.0, 2.0};  // rotations change every step
    return scene;
}

void run_steps(benchmark::State& state, runtime::Simulation& sim, std::size_t tets) {
    sim.advance(5);
    double forces = 0, treatment = 0, total = 0;
    std::int64_t iterations = 0;
    for (auto _ : state) {
        sim.step();
        const auto& st = sim.last_step();
        forces += st.times.forces;
        treatment += st.times.treatment;
        total += st.times.total;
        iterations += st.projection_iterations;
    }
    const double n = static_cast<double>(state.iterations());
    state.counters["tets"] = static_cast<double>(tets);
    state.counters["ns_per_tet"] = benchmark::Counter(
        static_cast<double>(state.iterations() * tets),
        benchmark::Counter::kIsRate | benchmark::Counter::kInvert, benchmark::Counter::kIs1000);
    state.counters["forces_share"] = forces / total;
    state.counters["projection_share"] = treatment / total;
    state.counters["proj_iters"] = static_cast<double>(iterations) / n;
    state.counters["factorizations"] =
        static_cast<double>(sim.totals().projection_factorizations) / static_cast<double>(sim.totals().steps);
    if (runtime::is_failure(sim.last_step().status))
        state.SkipWithError("the simulation failed");
}

// Step of an unfiltered cube: args {n, corotational, threads}.
void BM_Step(benchmark::State& state) {
    const stab::Model& model = cube_model(static_cast<int>(state.range(0)));
    runtime::Scene scene = moving_scene();
    scene.corotational = state.range(1) != 0;
    scene.threads = static_cast<int>(state.range(2));
    auto sim = runtime::Simulation::create(model, scene);
    if (!sim.ok())
        return state.SkipWithError(sim.error().message.c_str());
    run_steps(state, sim.value(), model.tet_count());
}

// Projection cost per constraint per iteration: args {n, factorization}.
void BM_Projection(benchmark::State& state) {
    const stab::Model& model = jittered_model(static_cast<int>(state.range(0)), 0.05);
    runtime::Scene scene = moving_scene();
    scene.projection.factorization = static_cast<runtime::Factorization>(state.range(1));
    scene.projection.tolerance = 1e-8;  // at least one iteration every step
    auto r = runtime::Simulation::create(model, scene);
    if (!r.ok())
        return state.SkipWithError(r.error().message.c_str());
    runtime::Simulation& sim = r.value();
    sim.advance(5);
    double treatment = 0, total = 0;
    std::int64_t iterations = 0;
    for (auto _ : state) {
        sim.step();
        treatment += sim.last_step().times.treatment;
        total += sim.last_step().times.total;
        iterations += sim.last_step().projection_iterations;
    }
    const double m = static_cast<double>(sim.constraint_count());
    state.counters["constraints"] = m;
    state.counters["tets"] = static_cast<double>(model.tet_count());
    state.counters["proj_iters"] = static_cast<double>(iterations) / static_cast<double>(state.iterations());
    state.counters["ns_per_constraint_iter"] =
        iterations > 0 ? 1e9 * treatment / (m * static_cast<double>(iterations)) : 0;
    state.counters["projection_share"] = treatment / total;
    state.counters["factorizations"] =
        static_cast<double>(sim.totals().projection_factorizations) / static_cast<double>(sim.totals().steps);
}

// Phase skipping on the jittered cube: args {n, variant}:
// 0 full (corotational + projection), 1 no projection (filter only), 2 linear + projection,
// 3 linear, no projection.
void BM_Phases(benchmark::State& state) {
    const stab::Model& model = jittered_model(static_cast<int>(state.range(0)), 0.05);
    runtime::Scene scene = moving_scene();
    const auto v = state.range(1);
    scene.corotational = v == 0 || v == 1;
    if (v == 1 || v == 3)
        scene.filtered_treatment = runtime::FilteredTreatmentKind::none;
    auto r = runtime::Simulation::create(model, scene);
    if (!r.ok())
        return state.SkipWithError(r.error().message.c_str());
    run_steps(state, r.value(), model.tet_count());
}

// The paper's wedge stack at 20 times its unfiltered critical step.
void BM_WedgeStep(benchmark::State& state) {
    static const stab::Model model = [] {
        const TetMesh mesh = bake::wedge_stack();
        bake::Settings s;
        s.material = {1e4, 0.3, 0.05};
        s.dt = 1e-9;
        bake::Summary sum;
        bake::bake(mesh, s, &sum);
        s.dt = 20 * sum.dt_critical_unfiltered;
        return bake::bake(mesh, s);
    }();
    runtime::Scene scene;
    runtime::FixedSet ring;
    ring.selection = runtime::Selection::nodes;
    ring.nodes = {10, 11, 12, 13, 14, 15,
                  16, 17, 18, 19, 20, 21};  // the outer tets hold the stack (as in the tests)
    scene.fixed.push_back(ring);
    scene.gravity = {0, 0, -9.81};
    scene.initial_velocity = {0.2, -0.1, 1.0};
    auto r = runtime::Simulation::create(model, scene);
    if (!r.ok())
        return state.SkipWithError(r.error().message.c_str());
    run_steps(state, r.value(), model.tet_count());
}

void register_all() {
    std::vector<int> sizes = {6, 12, 26};  // 1296, 10368, 105456 tets
    if (const char* e = std::getenv("STAB_BENCH_LARGE"); e && std::string(e) == "1")
        sizes.push_back(55);  // 998250
    for (int n : sizes)
        for (int corot : {1, 0})
            for (int threads : {1, 2})
                benchmark::RegisterBenchmark(
                    ("Step/tets:" + std::to_string(6 * n * n * n) + (corot ? "/corotational" : "/linear") +
                     "/threads:" + std::to_string(threads))
                        .c_str(),
                    BM_Step)
                    ->Args({n, corot, threads})
                    ->Unit(benchmark::kMicrosecond)
                    ->MinTime(0.5);
    const char* fact[] = {"auto", "simplicial", "supernodal"};
    for (int n : {12, 26})
        for (int f = 0; f < 3; ++f)
            benchmark::RegisterBenchmark(
                ("Projection/tets:" + std::to_string(6 * n * n * n) + "/" + fact[f]).c_str(), BM_Projection)
                ->Args({n, f})
                ->Unit(benchmark::kMicrosecond)
                ->MinTime(0.5);
    const char* variant[] = {"corotational+projection", "corotational", "linear+projection", "linear"};
    for (int v = 0; v < 4; ++v)
        benchmark::RegisterBenchmark(("Phases/tets:105456/" + std::string(variant[v])).c_str(), BM_Phases)
            ->Args({26, v})
            ->Unit(benchmark::kMicrosecond)
            ->MinTime(0.5);
    benchmark::RegisterBenchmark("WedgeStack/20x", BM_WedgeStep)->Unit(benchmark::kMicrosecond)->MinTime(0.5);
}

}  // namespace

int main(int argc, char** argv) {
    register_all();
    benchmark::Initialize(&argc, argv);
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
