# SPDX-License-Identifier: MIT
set(_test_mesh_sources test_read.cpp test_read_errors.cpp test_read_fuzz.cpp)
set(_test_mesh_libs stab::mesh_io)
if(STAB_WITH_VTK)
  find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel IOLegacy IOXML IOXMLParser)
  list(APPEND _test_mesh_sources test_write.cpp test_timing.cpp test_read_compressed.cpp test_read_legacy_vtk.cpp)
  list(APPEND _test_mesh_libs VTK::CommonCore VTK::CommonDataModel VTK::IOLegacy VTK::IOXML VTK::IOXMLParser)
endif()
stab_test(test_mesh SOURCES ${_test_mesh_sources} LIBS ${_test_mesh_libs})
