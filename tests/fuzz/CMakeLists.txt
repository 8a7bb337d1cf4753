# SPDX-License-Identifier: MIT
# The fuzz targets' bodies (fuzz_bodies.cpp): replayed on the seed corpus and the saved
# crashing inputs by ctest (test_fuzz_corpus), and, with STAB_BUILD_FUZZ (clang only), built
# into one libFuzzer program per target: fuzz_cache, fuzz_msh, fuzz_tetgen, fuzz_medit,
# fuzz_vtu, fuzz_vtk. scripts/fuzz.sh builds and runs them (docs/robustness.md).
add_library(stab_fuzz_bodies STATIC fuzz_bodies.cpp)
target_link_libraries(stab_fuzz_bodies PUBLIC stab::cache stab::mesh_io stab::bake stab::core)
stab_warnings(stab_fuzz_bodies)

set(_fuzz_test_libs stab_fuzz_bodies stab::core)
if(STAB_WITH_VTK)  # the (disabled) seed writer
  find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel IOLegacy IOXML)
  list(APPEND _fuzz_test_libs VTK::CommonCore VTK::CommonDataModel VTK::IOLegacy VTK::IOXML)
endif()
stab_test(test_fuzz_corpus SOURCES test_fuzz_corpus.cpp LIBS ${_fuzz_test_libs})
target_include_directories(test_fuzz_corpus PRIVATE ${PROJECT_SOURCE_DIR}/tests/mesh)

if(STAB_BUILD_FUZZ)
  set(_fuzz_targets cache msh tetgen medit)
  if(STAB_WITH_VTK)
    list(APPEND _fuzz_targets vtu vtk)
  endif()
  foreach(t IN LISTS _fuzz_targets)
    add_executable(fuzz_${t} fuzz_main.cpp)
    target_compile_definitions(fuzz_${t} PRIVATE STAB_FUZZ_TARGET=${t})
    target_link_libraries(fuzz_${t} PRIVATE stab_fuzz_bodies)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    stab_warnings(fuzz_${t})
  endforeach()
endif()
