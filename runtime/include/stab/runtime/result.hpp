// SPDX-License-Identifier: MIT
#pragma once
/// Fallible calls of the runtime return a Result<T>: a value, or an Error with a code and a
/// message a user can act on. Nothing in the runtime's API throws.
///
/// The vocabulary is stab::core's (stab/core/result.hpp), shared with the cache's loader; these
/// names are the same types, kept so that the runtime's API (the samples, embedders, the Python
/// module) spells them stab::runtime::Result, Error and ErrorCode as it always has.

#include "stab/core/result.hpp"

namespace stab::runtime {

using stab::Error;
using stab::error_code_name;
using stab::ErrorCode;
using stab::Result;

}  // namespace stab::runtime
