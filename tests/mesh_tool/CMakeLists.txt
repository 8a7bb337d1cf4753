# SPDX-License-Identifier: MIT
# stab-mesh's CGAL Mesh_3 kinds, end to end: the tool's output read back and validated.
if(NOT STAB_BUILD_TOOLS OR NOT STAB_WITH_CGAL OR NOT STAB_MESH_WITH_MESH3)
  return()
endif()
stab_test(test_mesh_tool SOURCES test_stab_mesh.cpp LIBS stab::mesh_io stab::bake stab::element)
target_include_directories(test_mesh_tool PRIVATE ${PROJECT_SOURCE_DIR}/tests/tools)
target_compile_definitions(test_mesh_tool PRIVATE STAB_MESH_EXE="$<TARGET_FILE:stab-mesh>")
add_dependencies(test_mesh_tool stab-mesh)
