# SPDX-License-Identifier: MIT
stab_test(test_cache SOURCES test_cache.cpp test_cache_oom.cpp LIBS stab::cache)
