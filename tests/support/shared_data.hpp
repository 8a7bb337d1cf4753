// SPDX-License-Identifier: MIT
#pragma once
// Access to ../shared/data for tests. A user's clone has no ../shared: tests that need it call
// STAB_REQUIRE_SHARED_DATA(file), which skips the test with a message when the file is absent.

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

namespace stab::test {
inline std::filesystem::path shared_data(const std::string& file) {
    return std::filesystem::path(STAB_SHARED_DATA_DIR) / file;
}
}  // namespace stab::test

#define STAB_REQUIRE_SHARED_DATA(file)                                                         \
    do {                                                                                       \
        if (!std::filesystem::exists(::stab::test::shared_data(file)))                         \
            GTEST_SKIP() << "skipped: " << ::stab::test::shared_data(file)                     \
                         << " is absent (../shared/data exists only in the developers' tree)"; \
    } while (0)
