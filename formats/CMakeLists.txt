add_subdirectory(cache)
add_subdirectory(mesh)
