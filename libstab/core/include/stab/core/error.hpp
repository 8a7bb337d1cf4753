// SPDX-License-Identifier: MIT
#pragma once
/// The one exception type of the offline code (libstab, formats' writers and mesh readers,
/// tools). The runtime never throws, and the cache's loader returns a Result instead: both use
/// the value type stab::Error (stab/core/result.hpp). Why two names: one is thrown and caught,
/// the other is returned and inspected, and a reader should never have to ask which is meant.

#include <stdexcept>
#include <string>

namespace stab {

/// A failure a user can act on. The message names the file, the element or line, what is
/// wrong and, where it helps, what to do.
class Exception : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

}  // namespace stab
