# SPDX-License-Identifier: MIT
# stab::cache: the .stab binary cache (docs/cache-format.md), serialisation only: the model and
# its rules are stab::core's. Standard library and the header-only use of xxHash (XXH_INLINE_ALL
# in src/layout.hpp, for the section checksums): consumers need no extra library.
find_path(XXHASH_INCLUDE_DIR xxhash.h REQUIRED)
mark_as_advanced(XXHASH_INCLUDE_DIR)

stab_library(cache
  SOURCES src/write.cpp src/read.cpp
  PUBLIC_DEPS stab::core
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(stab_cache PRIVATE ${XXHASH_INCLUDE_DIR})
