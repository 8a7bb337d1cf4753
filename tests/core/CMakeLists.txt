# SPDX-License-Identifier: MIT
stab_test(test_core SOURCES test_result.cpp LIBS stab::core)
