stab_library(element
  SOURCES
    src/geometry.cpp
    src/stiffness.cpp
    src/filter.cpp
    src/classify.cpp
    src/constraints.cpp
    src/rotation.cpp
  PUBLIC_DEPS stab::core Eigen3::Eigen
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include)
