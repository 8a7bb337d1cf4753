// SPDX-License-Identifier: MIT
#pragma once
/// Exact geometric predicates for cutting, without CGAL (the runtime must not link it).
///
/// Why: a cut decides on which side of a plane every node lies, and those decisions must be
/// right and reproducible even for nodes a rounding error away from the plane. Each predicate
/// first evaluates the expression in double precision with a forward error bound (Shewchuk
/// 1997, "Adaptive precision floating-point arithmetic and fast robust geometric predicates",
/// stage A); only when the result is smaller than the bound does it recompute exactly with
/// floating-point expansions (sums of non-overlapping doubles, Shewchuk's two-sum and
/// two-product), which cannot round. So the sign is always the sign of the exact real value
/// of the expression in the double inputs. Inputs must be finite and not so large or small
/// that a product overflows or underflows (|x| within 1e±75).

#include <array>

namespace stab::element {

/// Sign (+1, 0, -1) of the exact value of (b−a)·((c−a)×(d−a)), i.e. six times the signed
/// volume of tet (a, b, c, d): +1 when it is positively oriented (docs/shape-classes.md).
int orient3d(const std::array<double, 3>& a, const std::array<double, 3>& b, const std::array<double, 3>& c,
             const std::array<double, 3>& d) noexcept;

/// Sign (+1, 0, -1) of the exact value of n·x − offset: the side of x of the plane n·X = offset
/// (+1 on the side n points to). n need not be unit.
int plane_side(const std::array<double, 3>& n, double offset, const std::array<double, 3>& x) noexcept;

}  // namespace stab::element
