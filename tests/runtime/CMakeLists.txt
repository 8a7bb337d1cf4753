# SPDX-License-Identifier: MIT
stab_test(test_runtime
  SOURCES test_runtime.cpp test_implicit.cpp test_rivals.cpp test_contracts.cpp test_rotations.cpp
  LIBS stab::runtime stab::bake stab::cache stab::element)
