# SPDX-License-Identifier: MIT
find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
find_package(nlohmann_json 3 REQUIRED)

add_library(stab_tools_common STATIC common/scene.cpp common/scene_keys.cpp common/terminal.cpp common/prepare.cpp
                                     common/inverted.cpp)
target_link_libraries(stab_tools_common PUBLIC stab::core stab::bake stab::mesh_io stab::runtime Boost::program_options
                      PRIVATE stab::element)
target_include_directories(stab_tools_common PUBLIC ${PROJECT_BINARY_DIR}/generated)
stab_warnings(stab_tools_common)

add_executable(stab-prep stab-prep/main.cpp)
target_link_libraries(stab-prep PRIVATE stab_tools_common stab::bake stab::mesh_io stab::cache nlohmann_json::nlohmann_json)
stab_warnings(stab-prep)
install(TARGETS stab-prep RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(stab-mesh stab-mesh/main.cpp)
target_link_libraries(stab-mesh PRIVATE stab_tools_common stab::bake)
stab_warnings(stab-mesh)
install(TARGETS stab-mesh RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(stab-run stab-run/main.cpp)
target_link_libraries(stab-run PRIVATE stab_tools_common stab::runtime stab::mesh_io stab::cache nlohmann_json::nlohmann_json)
stab_warnings(stab-run)
install(TARGETS stab-run RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# stab-bench: error against run time (docs/stab-bench.md). The metrics, the Lanczos estimate and
# the report (CSV, Markdown, SVG, speed-ups) live in stab_bench_core so that tests/bench_tool can
# check them.
add_library(stab_bench_core STATIC stab-bench/bench_core.cpp stab-bench/report.cpp stab-bench/cuts.cpp)
target_include_directories(stab_bench_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/stab-bench)
find_package(Spectra 1.0 REQUIRED CONFIG)
target_link_libraries(stab_bench_core PUBLIC stab::cache stab::core stab::bake stab::runtime stab_tools_common PRIVATE stab::element Eigen3::Eigen
                      Spectra::Spectra)
stab_warnings(stab_bench_core)

add_executable(stab-bench stab-bench/main.cpp stab-bench/variants.cpp)
target_link_libraries(stab-bench PRIVATE stab_bench_core stab_tools_common stab::bake stab::runtime)
stab_warnings(stab-bench)
install(TARGETS stab-bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# stab-mesh's CGAL Mesh_3 kinds (image, implicit, surface): one translation unit, only with CGAL.
# STAB_MESH_WITH_MESH3=OFF leaves them out (the sanitizer build: cgal_mesh.cpp is its slowest file).
option(STAB_MESH_WITH_MESH3 "stab-mesh with the CGAL Mesh_3 kinds (image, implicit, surface)" ON)
if(STAB_WITH_CGAL AND STAB_MESH_WITH_MESH3)
  find_package(CGAL REQUIRED COMPONENTS ImageIO)
  target_sources(stab-mesh PRIVATE stab-mesh/cgal_mesh.cpp)
  target_compile_definitions(stab-mesh PRIVATE STAB_MESH_WITH_CGAL=1)
  target_link_libraries(stab-mesh PRIVATE CGAL::CGAL CGAL::CGAL_ImageIO)
endif()

# The ParaView script that shows a classified mesh or a stab-run series with named shape classes
# (pvpython stab_view.py FILE): copied into the build tree with the installed layout, so that
# stab-prep finds it as ../share/stab/paraview/ beside its own folder in both.
configure_file(paraview/stab_view.py ${PROJECT_BINARY_DIR}/share/stab/paraview/stab_view.py COPYONLY)
install(FILES paraview/stab_view.py DESTINATION ${CMAKE_INSTALL_DATADIR}/stab/paraview)
