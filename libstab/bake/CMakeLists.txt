# SPDX-License-Identifier: MIT
set(_stab_bake_private)
if(STAB_WITH_CGAL)
  find_package(CGAL REQUIRED)
  list(APPEND _stab_bake_private CGAL::CGAL)
endif()
if(STAB_WITH_TBB)
  list(APPEND _stab_bake_private TBB::tbb)
endif()
find_package(Spectra 1.0 REQUIRED CONFIG)
list(APPEND _stab_bake_private Spectra::Spectra)
stab_library(bake
  SOURCES src/bake.cpp src/hybrid.cpp src/validate.cpp src/generate.cpp src/spectrum.cpp
  PUBLIC_DEPS stab::core stab::element
  PRIVATE_DEPS ${_stab_bake_private}
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include)
