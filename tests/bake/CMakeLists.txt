# SPDX-License-Identifier: MIT
stab_test(test_bake SOURCES test_validate.cpp test_bake.cpp test_generate.cpp test_certified.cpp test_hybrid.cpp LIBS stab::bake stab::cache)
# test_hybrid.cpp also checks the hybrid's per-element choice, a function of the bake's own sources.
target_include_directories(test_bake PRIVATE ${PROJECT_SOURCE_DIR}/libstab/bake/src)
