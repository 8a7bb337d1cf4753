# SPDX-License-Identifier: MIT
stab_library(element
  SOURCES
    src/geometry.cpp
    src/stiffness.cpp
    src/filter.cpp
    src/classify.cpp
    src/constraints.cpp
    src/rotation.cpp
    src/predicates.cpp
    src/split.cpp
    src/bake_element.cpp
  PUBLIC_DEPS stab::core Eigen3::Eigen
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include)
