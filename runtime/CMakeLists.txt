# SPDX-License-Identifier: MIT
# stab::runtime: load a baked model and step it (docs/design.md, docs/runtime.md).
# Links the core publicly (its public headers need stab/core only) and the cache format, the
# element kernels, Eigen and CHOLMOD privately: never VTK, CGAL or Boost. STAB_WITH_CHOLMOD=OFF
# leaves CHOLMOD out: the dense projection and the CG solvers remain, and a scene that names a
# CHOLMOD factorisation or solver gets an error from create().
set(_stab_runtime_private stab::cache stab::element Eigen3::Eigen)
if(STAB_WITH_CHOLMOD)
  find_package(CHOLMOD REQUIRED)
  list(APPEND _stab_runtime_private CHOLMOD::CHOLMOD)
endif()
if(STAB_WITH_TBB)
  list(APPEND _stab_runtime_private TBB::tbb)
endif()

# The force kernel is compiled for the x86-64 baseline and for AVX2+FMA and dispatched at run
# time, so the library stays portable. STAB_NATIVE compiles the whole runtime for this CPU.
option(STAB_NATIVE "Compile the runtime with -march=native (binaries for this CPU only)" OFF)

stab_library(runtime
  SOURCES
    src/simulation.cpp
    src/setup.cpp
    src/force_loop.cpp
    src/integrators.cpp
    src/prescribed_motion.cpp
    src/health.cpp
    src/cut_schedule.cpp
    src/forces.cpp
    src/projection.cpp
    src/cut.cpp
    src/cut_rebake.cpp
    src/element_store.cpp
    src/implicit.cpp
    src/implicit_cg.cpp
    src/implicit_columns.cpp
    src/implicit_capacitance.cpp
    src/selective_mass.cpp
  PUBLIC_DEPS stab::core
  PRIVATE_DEPS ${_stab_runtime_private}
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include)

# Contract a*b+c into FMA where the target has it (the AVX2 clone); -Wno-psabi: the vector types
# never cross a non-inlined call.
set_source_files_properties(src/forces.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=fast;-Wno-psabi")
if(STAB_NATIVE)
  target_compile_options(stab_runtime PRIVATE -march=native)
  target_compile_definitions(stab_runtime PRIVATE STAB_NATIVE_BUILD=1)
endif()
