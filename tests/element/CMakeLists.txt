stab_test(test_element
  SOURCES
    test_geometry.cpp
  LIBS stab::element)
