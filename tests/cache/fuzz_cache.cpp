// libFuzzer target for the .stab loader. Not built by CMake (it needs clang's libFuzzer); run:
//
//   clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined \
//     -Iformats/cache/include -Ilibstab/core/include \
//     tests/cache/fuzz_cache.cpp formats/cache/src/cache.cpp -o fuzz_cache
//   ./fuzz_cache -max_total_time=300 -max_len=4096 corpus/   # corpus: a few small .stab files
//
// Each input is loaded as it is, and again with its checksums recomputed (docs/cache-format.md)
// so that the mutations reach the section table and the consistency checks, which random
// bytes almost never do past the checksums.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#define XXH_INLINE_ALL
#include <xxhash.h>

#include "stab/cache/cache.hpp"

namespace {

template <class T> T get(const std::vector<std::byte>& b, std::size_t off) {
    T v;
    std::memcpy(&v, b.data() + off, sizeof(T));
    return v;
}

template <class T> void put(std::vector<std::byte>& b, std::size_t off, T v) { std::memcpy(b.data() + off, &v, sizeof(T)); }

void check(std::span<const std::byte> bytes) {
    const auto r = stab::cache::read_bytes(bytes);
    if (r.ok() != r.model.has_value() || (!r.ok() && r.message.empty())) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    std::vector<std::byte> b(size);
    if (size) std::memcpy(b.data(), data, size);
    check(b);
    if (size < 160) return 0;
    const auto n = get<std::uint32_t>(b, 24);
    std::size_t i = 0;
    for (; i < n && 160 + (i + 1) * 48 <= size; ++i) {
        const std::size_t at = 160 + i * 48;
        const auto off = get<std::uint64_t>(b, at + 16), bytes = get<std::uint64_t>(b, at + 24);
        if (off <= size && bytes <= size - off) put<std::uint64_t>(b, at + 32, XXH64(b.data() + off, bytes, 0));
    }
    XXH64_state_t s;
    XXH64_reset(&s, 0);
    XXH64_update(&s, b.data(), 152);
    XXH64_update(&s, b.data() + 160, i * 48);
    put<std::uint64_t>(b, 152, XXH64_digest(&s));
    check(b);
    return 0;
}
