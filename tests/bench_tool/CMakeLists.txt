# SPDX-License-Identifier: MIT
if(NOT STAB_BUILD_TOOLS)
  return()
endif()
stab_test(test_bench_tool SOURCES test_metrics.cpp test_lanczos.cpp test_reference.cpp test_stab_bench.cpp test_report.cpp
  test_certified_samples.cpp test_rivals.cpp
  LIBS stab_bench_core stab::bake stab::runtime stab::element stab::mesh_io)
target_compile_definitions(test_bench_tool PRIVATE STAB_BENCH_EXE="$<TARGET_FILE:stab-bench>")
target_include_directories(test_bench_tool PRIVATE ${PROJECT_SOURCE_DIR}/tools/common)
add_dependencies(test_bench_tool stab-bench)
