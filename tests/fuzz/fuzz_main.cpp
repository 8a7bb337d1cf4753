// SPDX-License-Identifier: MIT
// libFuzzer entry of one target, chosen by STAB_FUZZ_TARGET (a stab::fuzz::Target name).
// Built only with STAB_BUILD_FUZZ (clang); scripts/fuzz.sh builds and runs them.
#include <cstddef>
#include <cstdint>

#include "fuzz_bodies.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (!stab::fuzz::run_one(stab::fuzz::Target::STAB_FUZZ_TARGET, data, size))
        __builtin_trap();
    return 0;
}
