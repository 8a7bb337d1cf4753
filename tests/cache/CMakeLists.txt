stab_test(test_cache SOURCES test_cache.cpp LIBS stab::cache)
