# SPDX-License-Identifier: MIT
# Install rules and the exported package config.
#
#   find_package(stab CONFIG COMPONENTS runtime)   # core, element, cache, runtime: Eigen (+ CHOLMOD with STAB_WITH_CHOLMOD)
#   find_package(stab CONFIG COMPONENTS offline)   # adds bake and mesh_io (VTK, CGAL as built)
#
# The runtime component never pulls in VTK, CGAL or Boost.
include(CMakePackageConfigHelpers)

set(STAB_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/stab)
set(_stab_runtime_targets)
set(_stab_offline_targets)
foreach(t stab_core stab_element stab_cache stab_runtime)
  if(TARGET ${t})
    list(APPEND _stab_runtime_targets ${t})
  endif()
endforeach()
foreach(t stab_bake stab_mesh_io)
  if(TARGET ${t})
    list(APPEND _stab_offline_targets ${t})
  endif()
endforeach()

if(NOT _stab_runtime_targets OR NOT _stab_offline_targets)
  return()  # a module is still missing: nothing to install yet
endif()
install(TARGETS ${_stab_runtime_targets} EXPORT stabRuntimeTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS ${_stab_offline_targets} EXPORT stabOfflineTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

foreach(dir libstab/core libstab/element libstab/bake formats/cache formats/mesh runtime)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${dir}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endforeach()
install(FILES ${PROJECT_BINARY_DIR}/generated/stab/config.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/stab)

install(EXPORT stabRuntimeTargets NAMESPACE stab:: DESTINATION ${STAB_CMAKE_DIR})
install(EXPORT stabOfflineTargets NAMESPACE stab:: DESTINATION ${STAB_CMAKE_DIR})

configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/stabConfig.cmake.in
  ${PROJECT_BINARY_DIR}/stabConfig.cmake INSTALL_DESTINATION ${STAB_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/stabConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/stabConfig.cmake ${PROJECT_BINARY_DIR}/stabConfigVersion.cmake
  ${PROJECT_SOURCE_DIR}/cmake/FindCHOLMOD.cmake
  DESTINATION ${STAB_CMAKE_DIR})
