// SPDX-License-Identifier: MIT
// The loader under allocation failure: the global operator new of this test executable can be
// told to fail from the n-th allocation on; read() and read_bytes() must then report
// out_of_memory (or succeed, when n is past the last allocation) and never let bad_alloc escape.

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <new>

#include <unistd.h>

#include "stab/cache/cache.hpp"

namespace {

std::atomic<long> g_allocations_left{-1};  // -1: never fail

void* allocate(std::size_t n) {
    if (g_allocations_left.load(std::memory_order_relaxed) >= 0 &&
        g_allocations_left.fetch_sub(1, std::memory_order_relaxed) <= 0)
        throw std::bad_alloc();
    if (void* p = std::malloc(n ? n : 1))
        return p;
    throw std::bad_alloc();
}

/// Fails every allocation from the `n`-th on while in scope.
class FailAllocations {
public:
    explicit FailAllocations(long n) { g_allocations_left = n; }
    ~FailAllocations() { g_allocations_left = -1; }
};

}  // namespace

void* operator new(std::size_t n) { return allocate(n); }
void* operator new[](std::size_t n) { return allocate(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

using namespace stab::cache;

namespace {

Model tiny_model() {
    Model m;
    m.rest_positions = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1};
    m.tets = {0, 1, 2, 3, 1, 2, 3, 4};
    m.node_mass = {1, 1, 1, 1, 1};
    m.shape_class = {0, 5};
    m.omega2 = {1e4, 1e9};
    m.filtered_modes = {0, 1};
    m.constraint_kind = {0, 3};
    m.filtered = {1};
    m.filtered_stiffness.assign(144, 1.0);
    m.edge_nodes = {0, 1};
    m.edge_rest = {1.0};
    m.info.mesh_hash = mesh_hash(m.rest_positions, m.tets);
    return m;
}

}  // namespace

TEST(CacheOutOfMemory, ReadBytesNeverThrows) {
    const auto bytes = serialize(tiny_model());
    bool succeeded = false;
    int failures = 0;
    for (long n = 0; n < 400 && !succeeded; ++n) {
        bool loaded = false;
        stab::ErrorCode code = stab::ErrorCode::io;
        {
            FailAllocations fail(n);
            stab::Result<Model> r = read_bytes(bytes);
            loaded = r.ok();
            if (!loaded)
                code = r.error().code;
        }
        if (loaded)
            succeeded = true;
        else {
            ASSERT_EQ(code, stab::ErrorCode::out_of_memory) << "after " << n << " allocations";
            ++failures;
        }
    }
    EXPECT_TRUE(succeeded);
    EXPECT_GT(failures, 5);
}

TEST(CacheOutOfMemory, ReadNeverThrows) {
    const auto path =
        std::filesystem::temp_directory_path() / ("stab_cache_oom_" + std::to_string(::getpid()) + ".stab");
    write(path, tiny_model());
    bool succeeded = false;
    for (long n = 0; n < 400 && !succeeded; ++n) {
        bool loaded = false;
        stab::ErrorCode code = stab::ErrorCode::io;
        {
            FailAllocations fail(n);
            stab::Result<Model> r = read(path);
            loaded = r.ok();
            if (!loaded)
                code = r.error().code;
        }
        if (loaded)
            succeeded = true;
        else
            ASSERT_EQ(code, stab::ErrorCode::out_of_memory) << "after " << n << " allocations";
    }
    EXPECT_TRUE(succeeded);
    std::filesystem::remove(path);
}
