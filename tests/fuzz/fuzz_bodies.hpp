// SPDX-License-Identifier: MIT
#pragma once
// The fuzz targets' bodies, shared by the libFuzzer programs (fuzz_main.cpp, built with
// STAB_BUILD_FUZZ) and by the ctest replay of the seed corpus and the saved crashing inputs
// (test_fuzz_corpus.cpp). Each returns false when the input broke a contract of the code
// under test without crashing (an exception other than stab::Exception, a result that disagrees
// with itself); a crash is a crash in both.

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace stab::fuzz {

/// The targets: the .stab loader and each mesh reader.
enum class Target { cache, msh, tetgen, medit, vtu, vtk };

/// Name of a target: the folder of its corpus (tests/fuzz/corpus/<name>) and its program
/// (fuzz_<name>).
std::string_view target_name(Target t) noexcept;

/// Run `t` on one input.
bool run_one(Target t, const std::uint8_t* data, std::size_t size);

}  // namespace stab::fuzz
