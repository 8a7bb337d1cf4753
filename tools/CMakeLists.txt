find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
find_package(nlohmann_json 3 REQUIRED)

add_library(stab_tools_common STATIC common/scene.cpp common/terminal.cpp common/prepare.cpp common/run_scene.cpp)
target_link_libraries(stab_tools_common PUBLIC stab::core stab::bake stab::mesh_io stab::runtime Boost::program_options)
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
