# The runtime cut (docs/cutting.md): topology, conservation, the bound after a cut, stability.
stab_test(test_cut
  SOURCES test_cut.cpp
  LIBS stab::runtime stab::bake stab::cache stab::element)

# The runtime's exact predicates against CGAL's (the runtime itself never links CGAL).
if(STAB_WITH_CGAL)
  find_package(CGAL REQUIRED)
  stab_test(test_cut_predicates
    SOURCES test_predicates.cpp
    LIBS stab::element CGAL::CGAL)
endif()
