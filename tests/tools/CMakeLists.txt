# SPDX-License-Identifier: MIT
if(NOT STAB_BUILD_TOOLS)
  return()
endif()
find_package(nlohmann_json 3 REQUIRED)
set(_stab_tools_test_libs stab::cache stab::bake nlohmann_json::nlohmann_json)
if(STAB_WITH_VTK)
  find_package(VTK REQUIRED COMPONENTS IOXML CommonDataModel CommonCore)
  list(APPEND _stab_tools_test_libs VTK::IOXML VTK::CommonDataModel VTK::CommonCore)
endif()
stab_test(test_tools SOURCES test_stab_prep.cpp test_stab_run.cpp test_bad_input_catalogue.cpp LIBS ${_stab_tools_test_libs})
target_compile_definitions(test_tools PRIVATE
  STAB_PREP_EXE="$<TARGET_FILE:stab-prep>" STAB_MESH_EXE="$<TARGET_FILE:stab-mesh>"
  STAB_RUN_EXE="$<TARGET_FILE:stab-run>")
add_dependencies(test_tools stab-prep stab-mesh stab-run)

# The tools' scene keys against the libraries' defaults, and the help text they print.
stab_test(test_scene_keys SOURCES test_scene_keys.cpp LIBS stab_tools_common)
target_include_directories(test_scene_keys PRIVATE ${PROJECT_SOURCE_DIR}/tools/common)
