// SPDX-License-Identifier: MIT
#pragma once
/// The cache stores the model of libstab/core (stab/core/model.hpp); these names keep the
/// spelling `stab::cache::Model` working for code written before the model moved there.

#include "stab/core/model.hpp"

namespace stab::cache {

using Model = stab::Model;
using BakeInfo = stab::BakeInfo;
using stab::mesh_hash;
using stab::settings_hash;

}  // namespace stab::cache
