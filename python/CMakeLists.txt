# SPDX-License-Identifier: MIT
# The Python module `stab` (docs/python.md): pybind11 over the bake, the cache, the mesh readers
# and the runtime. It uses the tools' common code (stab-prep's bake defaults, stab-run's scene
# files), so it needs the tools; it is left out, with a message, when pybind11, Python's headers
# or numpy are missing, without the tools, and under the sanitizers (the module would need the
# sanitizer runtime preloaded into the interpreter).
if(NOT TARGET stab_tools_common)
  message(STATUS "stab Python module: off (needs the tools, STAB_BUILD_TOOLS)")
  return()
endif()
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  message(STATUS "stab Python module: off under the sanitizers")
  return()
endif()

# Debian's interpreter, which python3-dev, python3-numpy and pybind11-dev serve, unless the
# caller names another with -DPython3_EXECUTABLE=...
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
if(NOT Python3_FOUND)
  message(STATUS "stab Python module: off (no Python 3 interpreter with its headers: python3-dev)")
  return()
endif()
find_package(pybind11 2.6 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(STATUS "stab Python module: off (pybind11 not found: pybind11-dev)")
  return()
endif()
execute_process(COMMAND ${Python3_EXECUTABLE} -c "import numpy" RESULT_VARIABLE _stab_numpy OUTPUT_QUIET ERROR_QUIET)
if(NOT _stab_numpy EQUAL 0)
  message(STATUS "stab Python module: off (${Python3_EXECUTABLE} cannot import numpy: python3-numpy)")
  return()
endif()
message(STATUS "stab Python module: on, for ${Python3_EXECUTABLE} ${Python3_VERSION}")

# NO_EXTRAS: no link-time optimisation (the module is a thin layer; LTO only slowed its link)
pybind11_add_module(stab_python MODULE NO_EXTRAS src/module.cpp src/helpers.cpp src/model.cpp src/simulation.cpp)
set_target_properties(stab_python PROPERTIES OUTPUT_NAME stab LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(stab_python PRIVATE ${PROJECT_SOURCE_DIR}/tools/common)
target_link_libraries(stab_python PRIVATE stab_tools_common stab::bake stab::cache stab::mesh_io stab::runtime)
stab_warnings(stab_python)

set(STAB_PYTHON_INSTALL_DIR "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages" CACHE STRING
  "Where `cmake --install` puts the Python module, relative to the prefix")
install(TARGETS stab_python LIBRARY DESTINATION ${STAB_PYTHON_INSTALL_DIR})

execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest" RESULT_VARIABLE _stab_pytest OUTPUT_QUIET ERROR_QUIET)
if(STAB_BUILD_TESTS AND NOT _stab_pytest EQUAL 0)
  message(STATUS "stab Python module: its tests are off (${Python3_EXECUTABLE} cannot import pytest: python3-pytest)")
elseif(STAB_BUILD_TESTS)
  # pytest from the build tree: the module from here, stab-prep for the byte comparison.
  add_test(NAME python_pytest
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_pytest PROPERTIES TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};STAB_PREP=$<TARGET_FILE:stab-prep>;STAB_SOURCE_DIR=${PROJECT_SOURCE_DIR};STAB_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/test-tmp")
  if(STAB_BUILD_SAMPLES)
    add_test(NAME python_sample_hanging_liver
      COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/samples/python/hanging_liver.py
              --duration 0.1 --output ${CMAKE_CURRENT_BINARY_DIR}/hanging_liver.png)
    set_tests_properties(python_sample_hanging_liver PROPERTIES TIMEOUT 300
      ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};MPLBACKEND=Agg")
  endif()
endif()
