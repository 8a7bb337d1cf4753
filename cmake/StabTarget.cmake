# SPDX-License-Identifier: MIT
# stab_library(<name> SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...] INCLUDE <dir>)
# One static library per module, with a stab:: alias, its public headers under
# <INCLUDE>/stab/<module>/, and the project's warning flags.
function(stab_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion-null
                                           $<$<BOOL:${STAB_WARNINGS_AS_ERRORS}>:-Werror>)
endfunction()

function(stab_library name)
  cmake_parse_arguments(ARG "" "INCLUDE;EXPORT_NAME" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(stab_${name} ${ARG_SOURCES})
  add_library(stab::${name} ALIAS stab_${name})
  set_target_properties(stab_${name} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME stab_${name})
  target_include_directories(stab_${name} PUBLIC
    $<BUILD_INTERFACE:${ARG_INCLUDE}>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(stab_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_features(stab_${name} PUBLIC cxx_std_20)
  stab_warnings(stab_${name})
endfunction()
