# SPDX-License-Identifier: MIT
# FindCHOLMOD
# -----------
# SuiteSparse 5.x (Debian 12 ships 5.12) installs no CMake package for CHOLMOD, so we find it
# ourselves. Defines the imported target CHOLMOD::CHOLMOD (cholmod with amd, camd, colamd,
# ccolamd and suitesparseconfig) and CHOLMOD_FOUND, CHOLMOD_INCLUDE_DIR, CHOLMOD_VERSION.
# Idempotent: a second find_package(CHOLMOD) reuses the target.

if(TARGET CHOLMOD::CHOLMOD)
  set(CHOLMOD_FOUND TRUE)
  return()
endif()

find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
find_library(CHOLMOD_LIBRARY cholmod)
set(_stab_cholmod_parts amd camd colamd ccolamd suitesparseconfig)
set(_stab_cholmod_libs)
foreach(part IN LISTS _stab_cholmod_parts)
  find_library(CHOLMOD_${part}_LIBRARY ${part})
  mark_as_advanced(CHOLMOD_${part}_LIBRARY)
  if(CHOLMOD_${part}_LIBRARY)
    list(APPEND _stab_cholmod_libs ${CHOLMOD_${part}_LIBRARY})
  endif()
endforeach()

if(CHOLMOD_INCLUDE_DIR AND EXISTS "${CHOLMOD_INCLUDE_DIR}/cholmod_core.h")
  file(STRINGS "${CHOLMOD_INCLUDE_DIR}/cholmod_core.h" _stab_v REGEX "#define CHOLMOD_(MAIN|SUB)_VERSION ")
  string(REGEX REPLACE ".*MAIN_VERSION ([0-9]+).*" "\\1" _stab_major "${_stab_v}")
  string(REGEX REPLACE ".*SUB_VERSION ([0-9]+).*" "\\1" _stab_minor "${_stab_v}")
  set(CHOLMOD_VERSION "${_stab_major}.${_stab_minor}")
endif()

include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(CHOLMOD
  REQUIRED_VARS CHOLMOD_LIBRARY CHOLMOD_INCLUDE_DIR CHOLMOD_suitesparseconfig_LIBRARY
  VERSION_VAR CHOLMOD_VERSION)
mark_as_advanced(CHOLMOD_INCLUDE_DIR CHOLMOD_LIBRARY)

if(CHOLMOD_FOUND)
  add_library(CHOLMOD::CHOLMOD UNKNOWN IMPORTED)
  set_target_properties(CHOLMOD::CHOLMOD PROPERTIES
    IMPORTED_LOCATION "${CHOLMOD_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${CHOLMOD_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${_stab_cholmod_libs}")
endif()
