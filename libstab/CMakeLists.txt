stab_library(core
  SOURCES core/src/log.cpp core/src/stability.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/core/include)

add_subdirectory(element)
add_subdirectory(bake)
