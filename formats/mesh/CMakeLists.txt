# SPDX-License-Identifier: MIT
# stab::mesh_io: mesh readers (.msh, .node/.ele, .mesh always; .vtu/.vtk with VTK) and, with
# VTK, the classified .vtu and .pvd series writers. VTK is linked PRIVATE and never appears in
# the public headers.
set(_mesh_io_sources
  src/text_reader.cpp
  src/read.cpp
  src/read_gmsh.cpp
  src/read_tetgen.cpp
  src/read_medit.cpp)
set(_mesh_io_private_deps)
if(STAB_WITH_VTK)
  find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel IOCore IOLegacy IOXML)
  list(APPEND _mesh_io_sources src/vtk_quiet.cpp src/read_vtk.cpp src/vtu_guard.cpp src/vtu_blocks.cpp
                                src/legacy_vtk_guard.cpp src/write.cpp)
  list(APPEND _mesh_io_private_deps VTK::CommonCore VTK::CommonDataModel VTK::IOCore
                                    VTK::IOLegacy VTK::IOXML)
endif()

stab_library(mesh_io
  SOURCES ${_mesh_io_sources}
  PUBLIC_DEPS stab::core stab::cache
  PRIVATE_DEPS ${_mesh_io_private_deps}
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include)
