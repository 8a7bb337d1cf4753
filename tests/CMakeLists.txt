# SPDX-License-Identifier: MIT
find_package(GTest REQUIRED)
include(GoogleTest)

# Meshes in ../shared/data are used where present; tests that need them skip with a message
# when the folder is absent (a user's clone has none).
get_filename_component(STAB_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)

# stab_test(<name> SOURCES ... LIBS ... [TIMEOUT s]): one test executable per target, discovered by
# CTest; each test's timeout is 300 s unless TIMEOUT says otherwise.
function(stab_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
  target_compile_definitions(${name} PRIVATE
    STAB_SHARED_DATA_DIR="${STAB_SHARED_DATA_DIR}"
    STAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    STAB_BINARY_DIR="${PROJECT_BINARY_DIR}")
  stab_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${ARG_TIMEOUT})
endfunction()

set(STAB_TEST_SUBDIRS "core;element;bake;cache;mesh;runtime;cut;tools;mesh_tool;bench_tool;fuzz;stability;paraview" CACHE STRING
  "Test folders to build (all by default; a subset speeds up work on one module)")
foreach(dir IN LISTS STAB_TEST_SUBDIRS)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
