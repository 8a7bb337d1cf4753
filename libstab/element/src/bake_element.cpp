#include "stab/element/bake_element.hpp"

#include <algorithm>
#include <utility>

namespace stab::element {

ElementBound bound_element(const Corners& x, const Material& material, double typical_edge,
                           const ClassifyThresholds& thresholds) {
    ElementBound b;
    b.geometry = measure(x);
    b.shape_class = classify(b.geometry, typical_edge, thresholds);
    b.corner_mass = corner_mass(b.geometry.volume, material.density);  // signed: an inverted tet gets a negative mass and the caller refuses it
    b.omega2 = stiffness_lambda_max(x, material) / b.corner_mass;
    return b;
}

ElementConstraints element_constraints(const Corners& x, ConstraintKind kind) {
    ElementConstraints c;
    const Geometry g = measure(x);
    c.local = local_constraints(kind, g);
    if (c.local.kind == ConstraintKind::shortest_height) c.height_squared = g.height[c.local.apex] * g.height[c.local.apex];
    if (c.local.kind == ConstraintKind::volume) c.six_volume = 6.0 * g.volume;
    return c;
}

ElementFilter filter_element(const Corners& x, const ElementBound& bound, const Material& material,
                             double omega2_limit, bool constraints) {
    ElementFilter f;
    const Filtered filtered = filter_stiffness(stiffness(x, material), bound.corner_mass * omega2_limit);
    f.stiffness = filtered.stiffness;
    f.clamped_modes = std::max(1, filtered.clamped_modes);
    if (constraints) {
        const ConstraintKind kind = constraint_kind_for(bound.shape_class, f.clamped_modes);
        f.constraints.local = local_constraints(kind, bound.geometry);
        const int w = f.constraints.local.apex;
        if (f.constraints.local.kind == ConstraintKind::shortest_height)
            f.constraints.height_squared = bound.geometry.height[w] * bound.geometry.height[w];
        if (f.constraints.local.kind == ConstraintKind::volume) f.constraints.six_volume = 6.0 * bound.geometry.volume;
    }
    return f;
}

}  // namespace stab::element
