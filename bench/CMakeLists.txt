# SPDX-License-Identifier: MIT
find_package(benchmark REQUIRED)

# ---- runtime: ns per tet per step, threads, projection cost, phase skipping -----------------
# Run: build/bench/stab_bench_runtime [--benchmark_filter=...]; STAB_BENCH_LARGE=1 adds 10⁶ tets.
add_executable(stab_bench_runtime runtime_bench.cpp)
target_link_libraries(stab_bench_runtime PRIVATE stab::runtime stab::bake benchmark::benchmark)
stab_warnings(stab_bench_runtime)

# ---- bake: the whole of stab-prep's work on 10⁴..10⁶ tets -------------------------------------
# Run: build/bench/stab_bench_bake; STAB_BENCH_LARGE=1 adds 10⁶ tets.
add_executable(stab_bench_bake bake_bench.cpp)
target_link_libraries(stab_bench_bake PRIVATE stab::bake stab::mesh_io stab::cache benchmark::benchmark)
stab_warnings(stab_bench_bake)

# ---- cut: the cost of one cut against the mesh size at a fixed cut size (docs/cutting.md) -----
# Run: build/bench/stab_bench_cut
add_executable(stab_bench_cut cut_bench.cpp)
target_link_libraries(stab_bench_cut PRIVATE stab::runtime stab::bake benchmark::benchmark)
stab_warnings(stab_bench_cut)
