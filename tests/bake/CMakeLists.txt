# SPDX-License-Identifier: MIT
stab_test(test_bake SOURCES test_validate.cpp test_bake.cpp test_generate.cpp test_certified.cpp LIBS stab::bake stab::cache)
