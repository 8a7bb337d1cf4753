// SPDX-License-Identifier: MIT
// Determinism (docs/robustness.md, Determinism): the wedge-stack sample bakes to the same bytes
// on one and two threads, and the xxh64 hashes of its cache and of 1000 steps of its scene are
// pinned.
//
// The runtime picks an AVX2+FMA force kernel at run time where the CPU has one, and FMA rounds
// differently from the baseline, so this test forces the baseline kernel (STAB_RUNTIME_KERNEL,
// set before the first simulation of this process): the pinned step hash then holds on any
// x86-64 CPU. The pins also assume this platform's compiler and libm (Debian 12, GCC 12,
// x86-64); the test says which value it found, so a deliberate change (the cache format, the
// bake, the integrator) updates the pin in the same commit.

#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#define XXH_INLINE_ALL
#include <xxhash.h>

#include "stab/bake/bake.hpp"
#include "stab/bake/validate.hpp"
#include "stab/cache/cache.hpp"
#include "stab/mesh/read.hpp"
#include "stab/runtime/simulation.hpp"

namespace {

using namespace stab;

// Before main(): the runtime reads the variable once, at its first force pass.
const bool baseline_forced = [] { return ::setenv("STAB_RUNTIME_KERNEL", "baseline", 1) == 0; }();

constexpr std::uint64_t pinned_cache_hash = 0xbf75f87f1a178494ULL;  // samples/wedges, wedges.scene settings
constexpr std::uint64_t pinned_steps_hash =
    0xaa70526b82598456ULL;  // 1000 steps of wedges.scene, baseline kernel

stab::Model bake_wedges(int threads) {
    TetMesh mesh = mesh::read_mesh(std::filesystem::path(STAB_SOURCE_DIR) / "samples/wedges/wedge_stack.msh");
    bake::validate(mesh);
    bake::Settings s;  // samples/wedges/wedges.scene
    s.material = {1e4, 0.3, 0.05};
    s.dt = 7e-4;
    s.threads = threads;
    return bake::bake(mesh, s);
}

std::string hex(std::uint64_t h) {
    char b[32];
    std::snprintf(b, sizeof b, "0x%016llxULL", static_cast<unsigned long long>(h));
    return b;
}

TEST(Determinism, WedgeCacheIsTheSameOnOneAndTwoThreadsAndPinned) {
    const auto one = cache::serialize(bake_wedges(1));
    const auto two = cache::serialize(bake_wedges(2));
    ASSERT_FALSE(one.empty());
    EXPECT_TRUE(one == two) << "the bake depends on the thread count";
    const std::uint64_t h = XXH64(one.data(), one.size(), 0);
    std::cout << "[          ] cache xxh64 " << hex(h) << " (" << one.size() << " bytes)\n";
    EXPECT_EQ(h, pinned_cache_hash) << "the wedge cache changed: if on purpose (format, bake), pin "
                                    << hex(h);
}

TEST(Determinism, ThousandStepsOfTheWedgeSceneArePinned) {
    ASSERT_TRUE(baseline_forced);
    runtime::Scene scene;  // samples/wedges/wedges.scene
    scene.gravity = {0, 0, -9.81};
    scene.initial_velocity = {0.2, -0.1, 1.0};
    runtime::FixedSet held;
    held.selection = runtime::Selection::nodes;
    for (std::int32_t n = 10; n <= 21; ++n)
        held.nodes.push_back(n);
    scene.fixed.push_back(held);
    std::uint64_t first = 0;
    for (int run = 0; run < 2; ++run) {  // and the same twice in one process
        auto sim = runtime::Simulation::create(bake_wedges(1), scene);
        ASSERT_TRUE(sim.ok()) << sim.error().message;
        ASSERT_FALSE(runtime::is_failure(sim.value().advance(1000)));
        XXH64_state_t s;
        XXH64_reset(&s, 0);
        const auto x = sim.value().positions(), v = sim.value().velocities();
        XXH64_update(&s, x.data(), x.size_bytes());
        XXH64_update(&s, v.data(), v.size_bytes());
        const std::uint64_t h = XXH64_digest(&s);
        if (run == 0)
            first = h;
        EXPECT_EQ(h, first) << "two runs in one process differ";
    }
    std::cout << "[          ] 1000 steps xxh64 " << hex(first) << " (baseline kernel)\n";
    EXPECT_EQ(first, pinned_steps_hash) << "the wedge run changed: if on purpose, pin " << hex(first);
}

}  // namespace
