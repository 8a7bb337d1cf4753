# SPDX-License-Identifier: MIT
# stab_view.py in the real ParaView client (pvpython): tests/paraview/test_stab_view.sh finds a
# pvpython (STAB_PVPYTHON, pvpython on PATH, or the one scripts/paraview-local.sh unpacks) and
# skips with a message (exit 77) when there is none.
if(NOT STAB_BUILD_TOOLS OR NOT STAB_WITH_VTK)
  return()
endif()
add_test(NAME paraview.stab_view
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/test_stab_view.sh ${PROJECT_BINARY_DIR}/share/stab/paraview/stab_view.py
          $<TARGET_FILE:stab-prep> $<TARGET_FILE:stab-run> ${PROJECT_SOURCE_DIR}/samples/wedges/wedges.scene
          ${CMAKE_CURRENT_BINARY_DIR}/work)
set_tests_properties(paraview.stab_view PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 LABELS paraview)
