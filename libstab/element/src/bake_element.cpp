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

ConstraintSet build_constraint_set(std::span<const std::array<std::int32_t, 4>> tets,
                                   std::span<const ElementConstraints> constraints,
                                   std::span<const double> rest_positions) {
    ConstraintSet s;
    std::vector<std::pair<std::int32_t, std::int32_t>> edges;
    for (std::size_t f = 0; f < tets.size(); ++f) {
        const auto& v = tets[f];
        const auto& lc = constraints[f].local;
        for (int k = 0; k < lc.edge_count; ++k) {
            const auto a = v[static_cast<std::size_t>(edge_nodes[lc.edges[static_cast<std::size_t>(k)]][0])];
            const auto b = v[static_cast<std::size_t>(edge_nodes[lc.edges[static_cast<std::size_t>(k)]][1])];
            edges.emplace_back(std::min(a, b), std::max(a, b));
        }
        if (lc.kind == ConstraintKind::shortest_height) {
            for (int i = 0; i < 4; ++i)
                if (i != lc.apex) s.height_nodes.push_back(v[static_cast<std::size_t>(i)]);
            s.height_nodes.push_back(v[static_cast<std::size_t>(lc.apex)]);
            s.height_rest.push_back(constraints[f].height_squared);
        } else if (lc.kind == ConstraintKind::volume) {
            s.volume_nodes.insert(s.volume_nodes.end(), v.begin(), v.end());
            s.volume_rest.push_back(constraints[f].six_volume);
        }
    }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    for (const auto& [a, b] : edges) {
        s.edge_nodes.push_back(a);
        s.edge_nodes.push_back(b);
        double l2 = 0;
        for (std::size_t k = 0; k < 3; ++k) {
            const double d = rest_positions[3 * static_cast<std::size_t>(b) + k] - rest_positions[3 * static_cast<std::size_t>(a) + k];
            l2 += d * d;
        }
        s.edge_rest.push_back(l2);
    }
    return s;
}

}  // namespace stab::element
