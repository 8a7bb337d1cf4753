// SPDX-License-Identifier: MIT
#include "hybrid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace stab::bake::detail {

namespace {

constexpr int max_rounds = 40;  ///< estimates the hybrid pass may spend

/// The operator with the elements of `order` (positions into `selected`; the pass shrinks it
/// between rounds, and the trial reads it by reference) given mass and every other selected
/// element implicit.
struct Trial {
    ScaledStiffness& op;
    std::span<const std::int32_t> tets;
    std::size_t nodes;
    std::span<const std::int32_t> selected;
    const std::vector<double>& factor;  // se of each selected element
    const std::vector<element::Mat12>& corrections;
    const std::vector<std::size_t>& order;

    /// Node mass multipliers of the mass elements in `order`: the largest se at each node.
    std::vector<double> factors() const {
        std::vector<double> f(nodes, 1.0);
        for (const std::size_t pos : order) {
            const double s = factor[pos];
            const auto e = static_cast<std::size_t>(selected[pos]);
            for (std::size_t a = 0; a < 4; ++a) {
                double& fa = f[static_cast<std::size_t>(tets[4 * e + a])];
                fa = std::max(fa, s);
            }
        }
        return f;
    }

    /// The operator of the current choice: the elements in `order` get mass, the rest of the
    /// selection its correction.
    void set() const {
        std::vector<std::uint8_t> is_mass(selected.size(), 0);
        for (const std::size_t pos : order)
            is_mass[pos] = 1;
        std::vector<std::int32_t> elements;
        std::vector<element::Mat12> matrices;
        elements.reserve(selected.size());
        matrices.reserve(selected.size());
        for (std::size_t pos = 0; pos < selected.size(); ++pos)
            if (!is_mass[pos]) {
                elements.push_back(selected[pos]);
                matrices.push_back(corrections[pos]);
            }
        const std::size_t active = elements.size();
        op.set_corrections(std::move(elements), std::move(matrices));
        op.set_active(active);
        std::vector<double> scale = factors();
        for (double& s : scale)
            s = 1 / std::sqrt(s);
        op.set_mass_scale(std::move(scale));
    }
};

/// One round of the hybrid pass: the mass elements whose corners carry at least a tenth of the
/// largest share of the Ritz vector `top_mode` (the mode the estimate is over the limit in) get
/// their factor multiplied by `raise`; returns the elements still within `mass_limit`.
std::vector<std::size_t> raise_under_top_mode(const ScaledStiffness& op, std::span<const std::int32_t> tets,
                                              std::span<const std::int32_t> selected,
                                              const Eigen::VectorXd& top_mode, double raise,
                                              double mass_limit, const std::vector<std::size_t>& order,
                                              std::vector<double>& factor) {
    const auto dofs = op.node_dofs();
    std::vector<double> weight(order.size(), 0.0);
    double top = 0;
    for (std::size_t q = 0; q < order.size(); ++q) {
        const auto e = static_cast<std::size_t>(selected[order[q]]);
        for (std::size_t a = 0; a < 4; ++a) {
            const std::int64_t d = dofs[static_cast<std::size_t>(tets[4 * e + a])];
            if (d >= 0)
                weight[q] += top_mode.segment(3 * d, 3).squaredNorm();
        }
        top = std::max(top, weight[q]);
    }
    std::vector<std::size_t> kept;
    for (std::size_t q = 0; q < order.size(); ++q) {
        const std::size_t pos = order[q];
        if (!(top > 0) || weight[q] >= 0.1 * top)
            factor[pos] *= raise;
        if (factor[pos] - 1 <= mass_limit)
            kept.push_back(pos);
    }
    return kept;
}

}  // namespace

HybridChoice choose_hybrid(ScaledStiffness& op, std::span<const std::int32_t> tets, std::size_t nodes,
                           std::span<const std::int32_t> selected, std::span<const double> mu,
                           const std::vector<element::Mat12>& corrections, double lambda_selected,
                           double accept, double mass_limit, const LanczosSettings& lanczos) {
    // The cost model: mass for the elements whose μe is above the limit (se > 1) and whose
    // relative added mass se − 1 is at most mass_limit.
    std::vector<double> factor(selected.size(), 1.0);
    std::vector<std::size_t> order;
    for (std::size_t pos = 0; pos < selected.size(); ++pos) {
        factor[pos] = mu[pos] / accept;
        if (factor[pos] > 1 && factor[pos] - 1 <= mass_limit)
            order.push_back(pos);
    }
    HybridChoice out;
    const Trial trial{op, tets, nodes, selected, factor, corrections, order};
    Eigen::VectorXd vec;
    double lambda = lambda_selected;
    // Each element's own μe does not see its neighbours: the whole model's estimate is above
    // the limit by the coupling. Raise the factors of the mass elements under the top mode by
    // that ratio (and a little) and drop those it takes past the cost limit, until the estimate
    // is accepted. A model is kept only once its own estimate is accepted; with no mass element
    // left (or the rounds spent) it is the implicit certified selection's, accepted already.
    bool accepted = false;
    for (int round = 0; round < max_rounds && !order.empty(); ++round) {
        trial.set();
        ++out.lanczos_runs;
        lambda = lambda_max(op, lanczos, &vec).lambda_max;
        if (lambda <= accept) {
            accepted = true;
            break;
        }
        order = raise_under_top_mode(op, tets, selected, vec, lambda / accept * (1 + 1e-3), mass_limit, order,
                                     factor);
    }
    if (!accepted) {
        order.clear();
        lambda = lambda_selected;
    }
    trial.set();
    out.mass.assign(selected.size(), 0);
    for (std::size_t pos : order)
        out.mass[pos] = 1;
    out.factor = trial.factors();
    out.certified_lambda = lambda;
    out.mass_elements = order.size();
    return out;
}

ElementBoundChoice choose_element_bound_hybrid(
    std::span<const std::int32_t> tets, std::span<const double> node_mass,
    std::span<const std::uint8_t> fixed, std::span<const std::int32_t> candidates,
    std::span<const double> omega2, std::span<const double> corner_mass, double limit, double mass_limit) {
    const std::size_t nc = candidates.size();
    auto is_free = [&](std::int32_t node) { return fixed.empty() || !fixed[static_cast<std::size_t>(node)]; };
    // Per candidate: the mass added at each free corner and its cost relative to the lightest
    // free corner (0 when every corner is fixed: the element then moves nothing).
    std::vector<double> add(nc), cost(nc);
    for (std::size_t c = 0; c < nc; ++c) {
        add[c] = corner_mass[c] * std::max(0.0, omega2[c] / limit - 1);
        double lightest = std::numeric_limits<double>::infinity();
        const auto e = static_cast<std::size_t>(candidates[c]);
        for (std::size_t a = 0; a < 4; ++a)
            if (const std::int32_t node = tets[4 * e + a]; is_free(node))
                lightest = std::min(lightest, node_mass[static_cast<std::size_t>(node)]);
        cost[c] = std::isinf(lightest) ? 0.0 : add[c] / lightest;
    }
    std::vector<std::size_t> order(nc);
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return cost[a] < cost[b]; });
    ElementBoundChoice out;
    out.mass.assign(nc, 0);
    out.added.assign(node_mass.size(), 0.0);
    for (const std::size_t c : order) {
        if (cost[c] > mass_limit)
            break;  // ascending: no later candidate fits an empty budget either
        const auto e = static_cast<std::size_t>(candidates[c]);
        bool fits = true;
        for (std::size_t a = 0; a < 4 && fits; ++a) {
            const std::int32_t node = tets[4 * e + a];
            const auto i = static_cast<std::size_t>(node);
            fits = !is_free(node) || out.added[i] + add[c] <= mass_limit * node_mass[i];
        }
        if (!fits)
            continue;
        // Fixed corners get the mass too: it costs nothing there, and it keeps the bound for a
        // scene that frees them.
        for (std::size_t a = 0; a < 4; ++a)
            out.added[static_cast<std::size_t>(tets[4 * e + a])] += add[c];
        out.mass[c] = 1;
        ++out.mass_elements;
    }
    return out;
}

}  // namespace stab::bake::detail
