// SPDX-License-Identifier: MIT
#include "stab/element/bake_element.hpp"

#include <algorithm>
#include <utility>

namespace stab::element {

ElementBound bound_element(const Corners& x, const Material& material, double typical_edge,
                           const ClassifyThresholds& thresholds) {
    ElementBound b;
    b.geometry = measure(x);
    b.shape_class = classify(b.geometry, typical_edge, thresholds);
    b.corner_mass = corner_mass(
        b.geometry.volume,
        material.density);  // signed: an inverted tet gets a negative mass and the caller refuses it
    b.omega2 = stiffness_lambda_max(x, material) / b.corner_mass;
    return b;
}

namespace {
ElementConstraints with_rest_values(const LocalConstraints& local, const Geometry& g) {
    ElementConstraints c;
    c.local = local;
    if (local.kind == ConstraintKind::shortest_height)
        c.height_squared = g.height[local.apex] * g.height[local.apex];
    if (local.kind == ConstraintKind::volume)
        c.six_volume = 6.0 * g.volume;
    return c;
}
}  // namespace

ElementConstraints element_constraints(const Corners& x, ConstraintKind kind) {
    const Geometry g = measure(x);
    return with_rest_values(local_constraints(kind, g), g);
}

Filtered filter_element(const Corners& x, const ElementBound& bound, const Material& material,
                        double omega2_limit) {
    // The overload with the rest corners re-clamps an element whose kept modes are rounding
    // noise (a near-degenerate sliver; docs/stability.md).
    return filter_stiffness(stiffness(x, material), bound.corner_mass * omega2_limit, x);
}

ElementConstraints class_constraints(const Geometry& geometry, ShapeClass shape_class, int clamped_modes) {
    return with_rest_values(local_constraints(constraint_kind_for(shape_class, clamped_modes), geometry),
                            geometry);
}

}  // namespace stab::element
