#pragma once
/// The one exception type of the offline code (libstab, formats, tools). The runtime never
/// throws from step(); its loader returns a status instead.

#include <stdexcept>
#include <string>

namespace stab {

/// A failure a user can act on. The message names the file, the element or line, what is
/// wrong and, where it helps, what to do.
class Error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

}  // namespace stab
