// SPDX-License-Identifier: MIT
#pragma once
// Whether this test program is built with AddressSanitizer (the `sanitizers` preset, or the
// fuzz build): slow tests then run a lighter mode, documented where they use it
// (docs/robustness.md, Sanitizers).

namespace stab::test {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool sanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool sanitized = true;
#else
inline constexpr bool sanitized = false;
#endif
#else
inline constexpr bool sanitized = false;
#endif

/// `full` in an ordinary build, `full / divisor` (at least 1) under the sanitizers.
constexpr int lighter(int full, int divisor) {
    return sanitized ? (full / divisor > 0 ? full / divisor : 1) : full;
}

}  // namespace stab::test
