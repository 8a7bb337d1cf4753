# SPDX-License-Identifier: MIT
# A program embedding the stab runtime, built against the *installed* package:
#
#   cmake --install build --prefix /tmp/stab
#   cmake -S samples/embed -B build-embed -DCMAKE_PREFIX_PATH=/tmp/stab && cmake --build build-embed
#   build-embed/stab_embed model.stab [steps]
#
# Only the runtime component is asked for: no VTK, CGAL or Boost is found or linked.
cmake_minimum_required(VERSION 3.20)
project(stab_embed LANGUAGES CXX)

find_package(stab CONFIG REQUIRED COMPONENTS runtime)

add_executable(stab_embed main.cpp)
target_link_libraries(stab_embed PRIVATE stab::runtime)
target_compile_features(stab_embed PRIVATE cxx_std_20)
