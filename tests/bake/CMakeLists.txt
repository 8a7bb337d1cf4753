# SPDX-License-Identifier: MIT
stab_test(test_bake SOURCES test_validate.cpp test_bake.cpp test_generate.cpp test_certified.cpp test_hybrid.cpp LIBS stab::bake stab::cache)
