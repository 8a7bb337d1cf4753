// SPDX-License-Identifier: MIT
// The result vocabulary (stab/core/result.hpp): a Result holds exactly one of a value and an
// Error, and reading the one it does not hold aborts with what was read on stderr.

#include <gtest/gtest.h>

#include <set>
#include <string>
#include <string_view>
#include <stdexcept>
#include <type_traits>
#include <utility>
#include <vector>

#include "stab/core/error.hpp"
#include "stab/core/result.hpp"

using namespace stab;

namespace {

Result<std::vector<int>> halve_all(const std::vector<int>& v) {
    std::vector<int> out;
    for (int x : v) {
        if (x % 2)
            return Error{ErrorCode::invalid_model, "entry " + std::to_string(x) + " is odd"};
        out.push_back(x / 2);
    }
    return out;
}

}  // namespace

TEST(Result, HoldsAValueOrAnError) {
    auto ok = halve_all({2, 4});
    ASSERT_TRUE(ok.ok());
    EXPECT_TRUE(static_cast<bool>(ok));
    EXPECT_EQ(ok.value(), (std::vector<int>{1, 2}));

    const auto failed = halve_all({2, 3});
    ASSERT_FALSE(failed.ok());
    EXPECT_FALSE(static_cast<bool>(failed));
    EXPECT_EQ(failed.error().code, ErrorCode::invalid_model);
    EXPECT_EQ(failed.error().message, "entry 3 is odd");
}

TEST(Result, ValueMovesOutOfAnRvalue) {
    auto r = halve_all({8, 6, 4});
    std::vector<int> taken = std::move(r).value();
    EXPECT_EQ(taken, (std::vector<int>{4, 3, 2}));
}

// The runtime's API is noexcept and returns Results: nothing here may throw.
TEST(Result, NothingThrows) {
    static_assert(noexcept(std::declval<Result<int>&>().value()));
    static_assert(noexcept(std::declval<const Result<int>&>().error()));
    static_assert(noexcept(Result<int>(Error{})));
    SUCCEED();
}

// Every code has its own name, as messages and logs spell it.
TEST(Result, EveryCodeHasItsOwnName) {
    std::set<std::string_view> names;
    for (int c = static_cast<int>(ErrorCode::io); c <= static_cast<int>(ErrorCode::inconsistent); ++c) {
        const std::string_view name = error_code_name(static_cast<ErrorCode>(c));
        EXPECT_NE(name, "unknown") << "code " << c;
        EXPECT_TRUE(names.insert(name).second) << "code " << c << " repeats the name " << name;
    }
    EXPECT_EQ(error_code_name(ErrorCode::corrupt_cache), "corrupt_cache");
    EXPECT_EQ(error_code_name(ErrorCode::bad_checksum), "bad_checksum");
    EXPECT_EQ(error_code_name(static_cast<ErrorCode>(0)), "unknown");
}

// The thrown type of the offline code and the returned one are different things.
TEST(Result, TheExceptionIsAnotherType) {
    static_assert(!std::is_same_v<Exception, Error>);
    static_assert(std::is_base_of_v<std::runtime_error, Exception>);
    static_assert(!std::is_base_of_v<std::exception, Error>);
    SUCCEED();
}

// Reading a Result the wrong way is a caller's bug: value() of an error aborts, with the code and
// the message on stderr, rather than read memory that holds no value; error() of a value too.
TEST(ResultDeathTest, ValueOfAnErrorAborts) {
    GTEST_FLAG_SET(death_test_style, "threadsafe");
    const auto failed = halve_all({1});
    EXPECT_DEATH((void)failed.value(),
                 "stab: value\\(\\) of a failed Result \\(invalid_model: entry 1 is odd\\)");
    auto moved = halve_all({5});
    EXPECT_DEATH((void)std::move(moved).value(),
                 "value\\(\\) of a failed Result \\(invalid_model: entry 5 is odd\\)");
}

TEST(ResultDeathTest, ErrorOfAValueAborts) {
    GTEST_FLAG_SET(death_test_style, "threadsafe");
    const auto held = halve_all({4});
    EXPECT_DEATH((void)held.error(), "stab: error\\(\\) of a Result that holds a value");
    EXPECT_EQ(held.value(), std::vector<int>{2});  // the death tests left it as it was
}
