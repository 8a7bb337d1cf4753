// SPDX-License-Identifier: MIT
// The whole bake, reading and writing included, on cube meshes of 10⁴ to 10⁶ tets
// (6 n³ Kuhn tets, jittered so that a realistic share of the elements is ill-shaped).
//
//   build/release/bench/stab_bench_bake                       # 10⁴ and 10⁵ tets
//   STAB_BENCH_LARGE=1 build/release/bench/stab_bench_bake    # adds 10⁶ tets
//
// Each benchmark reports tets/s; "pipeline" is stab-prep's work: read .vtu, validate, bake,
// write the classified .vtu and the .stab cache. Arguments: cells per axis, threads.

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <random>

#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/bake/validate.hpp"
#include "stab/cache/cache.hpp"
#include "stab/config.hpp"
#include "stab/mesh/read.hpp"
#if STAB_WITH_VTK
#include "stab/mesh/write.hpp"
#endif

namespace fs = std::filesystem;
using namespace stab;

namespace {

const TetMesh& jittered_cube(int n) {
    static std::map<int, TetMesh> cache;
    auto it = cache.find(n);
    if (it != cache.end())
        return it->second;
    TetMesh m = bake::cube_mesh(n);
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> u(-0.2 / n, 0.2 / n);
    for (auto& p : m.points)
        for (auto& c : p)
            c += u(rng);
    bake::ValidateOptions o;
    o.reorient = true;
    bake::validate(m, o);
    return cache.emplace(n, std::move(m)).first->second;
}

bake::Settings settings(int threads) {
    bake::Settings s;
    s.material = {1e4, 0.3, 1000};
    s.auto_step.filtered_fraction = 0.01;
    s.threads = threads;
    return s;
}

fs::path scratch_dir() {
    const fs::path dir = fs::temp_directory_path() / "stab_bench_bake";
    fs::create_directories(dir);
    return dir;
}

void BM_Bake(benchmark::State& state) {
    const TetMesh& mesh = jittered_cube(static_cast<int>(state.range(0)));
    const auto s = settings(static_cast<int>(state.range(1)));
    for (auto _ : state)
        benchmark::DoNotOptimize(bake::bake(mesh, s));
    state.counters["tets"] = static_cast<double>(mesh.tets.size());
    state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(mesh.tets.size()));
}

#if STAB_WITH_VTK
void BM_Pipeline(benchmark::State& state) {
    const TetMesh& source = jittered_cube(static_cast<int>(state.range(0)));
    const auto s = settings(static_cast<int>(state.range(1)));
    const fs::path dir = scratch_dir();
    const fs::path input = dir / ("cube" + std::to_string(state.range(0)) + ".vtu");
    {
        // The input file: the mesh as ParaView would save it (the classified writer's output
        // is a plain unstructured grid with extra cell arrays, which the reader ignores).
        ElementMeasures measures;
        const auto model = bake::bake(source, s, nullptr, &measures);
        mesh::write_classified_vtu(input, source, model, measures);
    }
    for (auto _ : state) {
        TetMesh mesh = mesh::read_mesh(input);
        bake::validate(mesh);
        ElementMeasures measures;
        const auto model = bake::bake(mesh, s, nullptr, &measures);
        mesh::write_classified_vtu(dir / "out.classified.vtu", mesh, model, measures);
        cache::write(dir / "out.stab", model);
    }
    state.counters["tets"] = static_cast<double>(source.tets.size());
    state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(source.tets.size()));
}
#endif

void sizes(benchmark::internal::Benchmark* b) {
    std::vector<int> ns = {12, 26};  // 10 368 and 105 456 tets
    if (std::getenv("STAB_BENCH_LARGE"))
        ns.push_back(55);  // 998 250 tets
    for (int n : ns)
        for (int threads : {1, 2})
            b->Args({n, threads});
    b->ArgNames({"cells", "threads"})->Unit(benchmark::kMillisecond)->UseRealTime();
}

}  // namespace

BENCHMARK(BM_Bake)->Apply(sizes);
#if STAB_WITH_VTK
BENCHMARK(BM_Pipeline)->Apply(sizes)->Iterations(3);
#endif

BENCHMARK_MAIN();
