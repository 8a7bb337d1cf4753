# Stiff and extreme cases (docs/stability.md). Needs the global Lanczos estimate of
# stab_bench_core, which the tools build.
if(NOT STAB_BUILD_TOOLS)
  return()
endif()
stab_test(test_stability SOURCES test_stability.cpp test_precision.cpp test_energy_bound.cpp
  LIBS stab_bench_core stab::bake stab::runtime stab::element stab::core)
# Its own program: it forces the runtime's baseline kernel for the whole process.
stab_test(test_determinism SOURCES test_determinism.cpp LIBS stab::bake stab::mesh_io stab::cache stab::runtime)
