# SPDX-License-Identifier: MIT
# The runtime cut (docs/cutting.md): topology, conservation, the bound after a cut, stability.
stab_test(test_cut
  SOURCES test_cut.cpp
  LIBS stab::runtime stab::bake stab::cache stab::element)

# The runtime's exact predicates against CGAL's (the runtime itself never links CGAL).
if(STAB_WITH_CGAL)
  find_package(CGAL REQUIRED)
  stab_test(test_cut_predicates
    SOURCES test_predicates.cpp
    LIBS stab::element CGAL::CGAL)
endif()

# Scenes with cuts through the tools: the [cut] keys, stab-run's changing topology.
if(STAB_BUILD_TOOLS)
  find_package(nlohmann_json 3 REQUIRED)
  stab_test(test_cut_tools SOURCES test_cut_tools.cpp LIBS nlohmann_json::nlohmann_json)
  target_include_directories(test_cut_tools PRIVATE ${PROJECT_SOURCE_DIR}/tests/tools)
  target_compile_definitions(test_cut_tools PRIVATE STAB_RUN_EXE="$<TARGET_FILE:stab-run>"
    STAB_WITH_VTK_BUILD=$<BOOL:${STAB_WITH_VTK}>)
  add_dependencies(test_cut_tools stab-run)
endif()
