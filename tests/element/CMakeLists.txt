# SPDX-License-Identifier: MIT
stab_test(test_element
  SOURCES
    test_geometry.cpp
    test_stiffness.cpp
    test_filter.cpp
    test_classify.cpp
    test_constraints.cpp
    test_rotation.cpp
    test_timing.cpp
  LIBS stab::element)
