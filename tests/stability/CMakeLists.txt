# SPDX-License-Identifier: MIT
# Stiff and extreme cases (docs/stability.md). Needs the global Lanczos estimate of
# stab_bench_core, which the tools build.
if(NOT STAB_BUILD_TOOLS)
  return()
endif()
# The mixed mesh's two tests take 2 to 5 minutes each on a loaded 2-core machine (their class-
# constraint runs factorise a dense projection every step): 15 minutes of headroom.
stab_test(test_stability SOURCES test_stability.cpp test_precision.cpp test_energy_bound.cpp
  LIBS stab_bench_core stab::bake stab::runtime stab::element stab::core TIMEOUT 900)
# Its own program: it forces the runtime's baseline kernel for the whole process.
stab_test(test_determinism SOURCES test_determinism.cpp LIBS stab::bake stab::mesh_io stab::cache stab::runtime)
