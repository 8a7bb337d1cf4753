# SPDX-License-Identifier: MIT
# stab::core: the vocabulary, the model and its rules (check_model, hashes, certificate). The
# hashes use xxHash header-only (XXH_INLINE_ALL in core/src/model.cpp): no library to link.
find_path(XXHASH_INCLUDE_DIR xxhash.h REQUIRED)
mark_as_advanced(XXHASH_INCLUDE_DIR)
stab_library(core
  SOURCES core/src/log.cpp core/src/stability.cpp core/src/model.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/core/include)
target_include_directories(stab_core PRIVATE ${XXHASH_INCLUDE_DIR})

add_subdirectory(element)
add_subdirectory(bake)
