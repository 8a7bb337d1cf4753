// SPDX-License-Identifier: MIT
// The cost of one cut against the mesh size at a fixed cut size (docs/cutting.md, Costs).
//
// Boxes of n³ Kuhn cells of 0.1 m (6n³ tets: 1.3e3 .. 1.1e5), baked at 0.3 of their critical
// step (nothing filtered before the cut). The cut is a tilted plane patch of 0.3 m × 0.3 m at
// the box's centre, the same cells at every size, so it crosses the same number of tets.
// "First" includes building the cut's O(#tets) state (stars, grid) at a simulation's first
// cut; "Next" is a later cut of the same size elsewhere, the steady cost.
//   build/bench/stab_bench_cut [--benchmark_filter=Next]

#include <benchmark/benchmark.h>

#include <map>

#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/runtime/simulation.hpp"

namespace {

using namespace stab;

const stab::Model& model(int n) {
    static std::map<int, stab::Model> models;
    auto it = models.find(n);
    if (it != models.end())
        return it->second;
    bake::Settings s;
    s.material = {1e5, 0.3, 1000};
    s.threads = 1;
    s.dt = 1e-9;
    const TetMesh mesh = bake::box_mesh(n, n, n, 0.1);
    bake::Summary probe;
    (void)bake::bake(mesh, s, &probe);
    s.dt = 0.3 * probe.dt_critical_unfiltered;
    return models.emplace(n, bake::bake(mesh, s)).first->second;
}

// A 0.3 m square patch of the plane through `centre`, tilted so that it passes near nodes.
runtime::CutPlane patch(double cx, double cy, double cz) {
    runtime::CutPlane p;
    p.normal = {0.061, 0.037, 1};
    p.offset = 0.061 * cx + 0.037 * cy + cz + 0.0117;
    p.bounded = true;
    p.box_min = {cx - 0.15, cy - 0.15, cz - 0.2};
    p.box_max = {cx + 0.15, cy + 0.15, cz + 0.2};
    return p;
}

void run(benchmark::State& state, bool first) {
    const int n = static_cast<int>(state.range(0));
    const double c = 0.05 * n;
    runtime::CutReport last;
    double topology = 0, kernels = 0, treatment = 0;
    for (auto _ : state) {
        state.PauseTiming();
        auto sim = std::move(runtime::Simulation::create(model(n))).value();
        if (!first)
            (void)sim.cut(patch(c - 0.02 * n, c - 0.02 * n, c - 0.02 * n));  // builds the cut state
        state.ResumeTiming();
        auto r = sim.cut(patch(c, c, c));
        benchmark::DoNotOptimize(r);
        state.PauseTiming();
        if (!r.ok())
            state.SkipWithError(r.error().message.c_str());
        else {
            last = r.value();
            topology += last.seconds_topology;
            kernels += last.seconds_kernels;
            treatment += last.seconds_treatment;
        }
        state.ResumeTiming();
    }
    state.counters["tets"] = static_cast<double>(model(n).tet_count());
    state.counters["crossed"] = static_cast<double>(last.crossed_elements);
    state.counters["rebaked"] = static_cast<double>(last.rebaked_elements);
    state.counters["filtered"] = static_cast<double>(last.newly_filtered);
    // Seconds per cut, averaged over the iterations (shown in s; ×1e6 for µs).
    state.counters["topology"] = benchmark::Counter(topology, benchmark::Counter::kAvgIterations);
    state.counters["kernels"] = benchmark::Counter(kernels, benchmark::Counter::kAvgIterations);
    state.counters["treatment"] = benchmark::Counter(treatment, benchmark::Counter::kAvgIterations);
}

void First(benchmark::State& state) { run(state, true); }
void Next(benchmark::State& state) { run(state, false); }

BENCHMARK(First)->Arg(6)->Arg(13)->Arg(26)->Arg(33)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(Next)->Arg(6)->Arg(13)->Arg(26)->Arg(33)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
