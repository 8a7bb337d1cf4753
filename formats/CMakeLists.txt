# SPDX-License-Identifier: MIT
add_subdirectory(cache)
add_subdirectory(mesh)
