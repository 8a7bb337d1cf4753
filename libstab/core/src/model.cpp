// SPDX-License-Identifier: MIT
/// The model's rules (stab/core/model.hpp) and its hashes.
///
/// Why here and not in the cache or the runtime: both refuse a model by the same rules, and
/// the bake records the same hashes the cache checks; one definition keeps them from drifting.

#include "stab/core/model.hpp"

#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>

#define XXH_INLINE_ALL
#include <xxhash.h>

namespace stab {
namespace {

/// The bake settings that settings_hash() covers, in hashed order.
std::array<double, 8> info_values(const BakeInfo& i) {
    return {i.material.young_modulus, i.material.poisson_ratio,
            i.material.density,       i.dt,
            i.stability_radius,       i.safety,
            i.omega2_limit,           i.typical_edge};
}

constexpr const char* info_names[8] = {"young_modulus",    "poisson_ratio", "density",      "dt",
                                       "stability_radius", "safety",        "omega2_limit", "typical_edge"};

/// Feeds values to an xxh64 state as little-endian bytes, whatever the host's byte order.
template <class T>
void update_le(XXH64_state_t& state, std::span<const T> values) {
    if constexpr (std::endian::native == std::endian::little || sizeof(T) == 1) {
        if (!values.empty())
            XXH64_update(&state, values.data(), values.size_bytes());
    } else {
        std::array<unsigned char, 4096> chunk;
        constexpr std::size_t per_chunk = chunk.size() / sizeof(T);
        for (std::size_t i = 0; i < values.size(); i += per_chunk) {
            const std::size_t n = std::min(per_chunk, values.size() - i);
            for (std::size_t k = 0; k < n; ++k) {
                unsigned char b[sizeof(T)];
                std::memcpy(b, &values[i + k], sizeof(T));
                for (std::size_t j = 0; j < sizeof(T); ++j)
                    chunk[k * sizeof(T) + j] = b[sizeof(T) - 1 - j];
            }
            XXH64_update(&state, chunk.data(), n * sizeof(T));
        }
    }
}

ModelProblem problem(std::string_view array, std::string what) { return {array, 0, false, std::move(what)}; }

ModelProblem problem_at(std::string_view array, std::uint64_t index, std::string what) {
    return {array, index, true, std::move(what)};
}

std::optional<ModelProblem> check_count(std::string_view array, std::size_t actual, std::size_t expected,
                                        const char* expected_text) {
    if (actual == expected)
        return std::nullopt;
    return problem(array, std::to_string(actual) + " entries, expected " + expected_text + " = " +
                              std::to_string(expected));
}

std::optional<ModelProblem> check_indices(std::string_view array, const std::vector<std::int32_t>& v,
                                          std::size_t limit, const char* limit_name) {
    for (std::size_t i = 0; i < v.size(); ++i) {
        if (v[i] < 0 || static_cast<std::size_t>(v[i]) >= limit)
            return problem_at(array, i,
                              "index " + std::to_string(v[i]) + " out of range [0, " + std::to_string(limit) +
                                  ") of " + limit_name);
    }
    return std::nullopt;
}

/// Every group of `group` indices must be pairwise distinct.
std::optional<ModelProblem> check_distinct(std::string_view array, const std::vector<std::int32_t>& v,
                                           std::size_t group) {
    for (std::size_t g = 0; g + group <= v.size(); g += group)
        for (std::size_t a = 0; a < group; ++a)
            for (std::size_t b = a + 1; b < group; ++b)
                if (v[g + a] == v[g + b])
                    return problem_at(
                        array, g + b,
                        "entry " + std::to_string(g / group) + " repeats node " + std::to_string(v[g + b]));
    return std::nullopt;
}

enum class Sign { any, non_negative, positive };

std::optional<ModelProblem> check_values(std::string_view array, const std::vector<double>& v, Sign sign) {
    for (std::size_t i = 0; i < v.size(); ++i) {
        const double x = v[i];
        if (!std::isfinite(x))
            return problem_at(array, i, "value is not finite");
        if (sign == Sign::non_negative && x < 0)
            return problem_at(array, i, "negative value " + std::to_string(x));
        if (sign == Sign::positive && !(x > 0))
            return problem_at(array, i, "value " + std::to_string(x) + " is not positive");
    }
    return std::nullopt;
}

std::optional<ModelProblem> check_codes(std::string_view array, const std::vector<std::uint8_t>& v,
                                        unsigned limit, const char* what) {
    for (std::size_t i = 0; i < v.size(); ++i)
        if (v[i] >= limit)
            return problem_at(array, i,
                              std::string(what) + " code " + std::to_string(v[i]) + " out of range [0, " +
                                  std::to_string(limit) + ")");
    return std::nullopt;
}

/// Pass 1 of check_model: the mesh's shape, then every array's count against the others and the
/// bake settings' codes.
std::optional<ModelProblem> check_counts(const Model& m, std::size_t& nodes_out, std::size_t& tets_out) {
    const auto info = info_values(m.info);
    for (std::size_t i = 0; i < info.size(); ++i)
        if (!std::isfinite(info[i]))
            return problem({}, std::string("bake setting ") + info_names[i] + " is not finite");

    if (m.rest_positions.empty() || m.rest_positions.size() % 3 != 0)
        return problem("rest_positions", std::to_string(m.rest_positions.size()) +
                                             " entries, expected a positive multiple of 3 (#nodes × 3)");
    const std::size_t nodes = m.rest_positions.size() / 3;
    if (nodes > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
        return problem("rest_positions",
                       std::to_string(nodes) + " nodes, more than int32 indices can address");
    if (m.tets.empty() || m.tets.size() % 4 != 0)
        return problem("tets", std::to_string(m.tets.size()) +
                                   " entries, expected a positive multiple of 4 (#tets × 4)");
    const std::size_t tets = m.tets.size() / 4;
    nodes_out = nodes;
    tets_out = tets;

    if (auto p = check_count("node_mass", m.node_mass.size(), nodes, "#nodes"))
        return p;
    if (auto p = check_count("shape_class", m.shape_class.size(), tets, "#tets"))
        return p;
    if (auto p = check_count("omega2", m.omega2.size(), tets, "#tets"))
        return p;
    if (auto p = check_count("filtered_modes", m.filtered_modes.size(), tets, "#tets"))
        return p;
    if (auto p = check_count("constraint_kind", m.constraint_kind.size(), tets, "#tets"))
        return p;
    const std::size_t filtered = m.filtered.size();
    if (auto p =
            check_count("filtered_stiffness", m.filtered_stiffness.size(), filtered * 144, "#filtered × 144"))
        return p;
    if (auto p = check_count("edge_nodes", m.edge_nodes.size(), m.edge_rest.size() * 2, "#edge_rest × 2"))
        return p;
    if (auto p =
            check_count("height_nodes", m.height_nodes.size(), m.height_rest.size() * 4, "#height_rest × 4"))
        return p;
    if (auto p =
            check_count("volume_nodes", m.volume_nodes.size(), m.volume_rest.size() * 4, "#volume_rest × 4"))
        return p;
    if (!m.fixed.empty())
        if (auto p = check_count("fixed", m.fixed.size(), nodes, "#nodes (or none)"))
            return p;
    if (!m.added_mass.empty())
        if (auto p = check_count("added_mass", m.added_mass.size(), nodes, "#nodes (or none)"))
            return p;
    if (auto p = check_count("modal_vectors", m.modal_vectors.size(), m.modal_element.size() * 12,
                             "#modal_element × 12"))
        return p;
    if (static_cast<unsigned>(m.info.treatment) >= static_cast<unsigned>(treatment_count))
        return problem({}, "treatment code " + std::to_string(static_cast<unsigned>(m.info.treatment)) +
                               " out of range");
    if (static_cast<unsigned>(m.info.selection) >= static_cast<unsigned>(selection_count))
        return problem({}, "selection code " + std::to_string(static_cast<unsigned>(m.info.selection)) +
                               " out of range");
    if (!(m.info.certified_lambda >= 0) || !std::isfinite(m.info.certified_lambda))
        return problem({}, "certified_lambda is negative or not finite");

    return std::nullopt;
}

/// Pass 2: values, indices and codes of the mesh and the per-node and per-element arrays.
std::optional<ModelProblem> check_mesh_values(const Model& m, std::size_t nodes) {
    if (auto p = check_values("rest_positions", m.rest_positions, Sign::any))
        return p;
    if (auto p = check_indices("tets", m.tets, nodes, "#nodes"))
        return p;
    if (auto p = check_distinct("tets", m.tets, 4))
        return p;
    if (auto p = check_values("node_mass", m.node_mass, Sign::non_negative))
        return p;
    for (std::size_t i = 0; i < nodes; ++i)  // a node in no tet has no mass: it could not be stepped
        if (!(m.node_mass[i] > 0))
            return problem_at("node_mass", i,
                              "node " + std::to_string(i) + " has zero mass (is it in no tet?)");
    if (auto p = check_values("added_mass", m.added_mass, Sign::non_negative))
        return p;
    for (std::size_t i = 0; i < m.added_mass.size(); ++i)  // the physical part must stay: gravity acts on it
        if (!(m.added_mass[i] < m.node_mass[i]))
            return problem_at("added_mass", i,
                              "node " + std::to_string(i) + ": added mass " +
                                  std::to_string(m.added_mass[i]) + " kg is not below its node_mass " +
                                  std::to_string(m.node_mass[i]) + " kg");
    if (auto p = check_codes("shape_class", m.shape_class, shape_class_count, "shape class"))
        return p;
    if (auto p = check_values("omega2", m.omega2, Sign::non_negative))
        return p;
    if (auto p = check_codes("filtered_modes", m.filtered_modes, 7, "filtered mode count"))
        return p;
    if (auto p = check_codes("constraint_kind", m.constraint_kind, constraint_kind_count, "constraint kind"))
        return p;

    return std::nullopt;
}

/// Pass 3: `filtered` lists exactly the elements with clamped modes, ascending.
std::optional<ModelProblem> check_filtered(const Model& m, std::size_t tets) {
    const std::size_t filtered = m.filtered.size();
    // only the filtered elements carry constraints
    std::size_t next = 0;
    for (std::size_t e = 0; e < tets; ++e) {
        const bool listed = next < filtered && m.filtered[next] == static_cast<std::int32_t>(e);
        if (next < filtered && (m.filtered[next] < 0 || static_cast<std::size_t>(m.filtered[next]) >= tets))
            return problem_at("filtered", next,
                              "element " + std::to_string(m.filtered[next]) + " out of range [0, " +
                                  std::to_string(tets) + ")");
        if (next < filtered && m.filtered[next] < static_cast<std::int32_t>(e))
            return problem_at("filtered", next, "element indices not strictly ascending");
        if (listed != (m.filtered_modes[e] > 0))
            return problem_at("filtered_modes", e,
                              "element " + std::to_string(e) + " has " + std::to_string(m.filtered_modes[e]) +
                                  " filtered modes but is " + (listed ? "" : "not ") + "in `filtered`");
        if (m.filtered_modes[e] == 0 &&
            m.constraint_kind[e] != static_cast<std::uint8_t>(ConstraintKind::none))
            return problem_at("constraint_kind", e,
                              "unfiltered element " + std::to_string(e) + " has a constraint kind");
        if (listed)
            ++next;
    }
    if (next < filtered)
        return problem_at("filtered", next,
                          "element " + std::to_string(m.filtered[next]) + " out of range or not ascending");
    if (auto p = check_values("filtered_stiffness", m.filtered_stiffness, Sign::any))
        return p;

    return std::nullopt;
}

/// Pass 4: the constraint arrays (class and modal constraints).
std::optional<ModelProblem> check_constraints(const Model& m, std::size_t nodes, std::size_t tets) {
    if (auto p = check_indices("edge_nodes", m.edge_nodes, nodes, "#nodes"))
        return p;
    for (std::size_t i = 0; i + 2 <= m.edge_nodes.size(); i += 2)
        if (!(m.edge_nodes[i] < m.edge_nodes[i + 1]))
            return problem_at("edge_nodes", i, "edge " + std::to_string(i / 2) + " not stored as a < b");
    if (auto p = check_values("edge_rest", m.edge_rest, Sign::positive))
        return p;
    if (auto p = check_indices("height_nodes", m.height_nodes, nodes, "#nodes"))
        return p;
    if (auto p = check_distinct("height_nodes", m.height_nodes, 4))
        return p;
    if (auto p = check_values("height_rest", m.height_rest, Sign::positive))
        return p;
    if (auto p = check_indices("volume_nodes", m.volume_nodes, nodes, "#nodes"))
        return p;
    if (auto p = check_distinct("volume_nodes", m.volume_nodes, 4))
        return p;
    if (auto p = check_values("volume_rest", m.volume_rest, Sign::positive))
        return p;
    if (auto p = check_codes("fixed", m.fixed, 2, "fixed flag"))
        return p;
    for (std::size_t i = 0; i < m.modal_element.size(); ++i) {
        const std::int32_t e = m.modal_element[i];
        if (e < 0 || static_cast<std::size_t>(e) >= tets)
            return problem_at(
                "modal_element", i,
                "element " + std::to_string(e) + " out of range [0, " + std::to_string(tets) + ")");
        if (i > 0 && e < m.modal_element[i - 1])
            return problem_at("modal_element", i, "elements not ascending");
        if (m.filtered_modes[static_cast<std::size_t>(e)] == 0)
            return problem_at("modal_element", i, "element " + std::to_string(e) + " is not filtered");
    }
    if (auto p = check_values("modal_vectors", m.modal_vectors, Sign::any))
        return p;
    return std::nullopt;
}

}  // namespace

std::optional<ModelProblem> check_model(const Model& m) {
    std::size_t nodes = 0, tets = 0;
    if (auto p = check_counts(m, nodes, tets))
        return p;
    if (auto p = check_mesh_values(m, nodes))
        return p;
    if (auto p = check_filtered(m, tets))
        return p;
    return check_constraints(m, nodes, tets);
}

double added_mass_fraction(const Model& m) noexcept {
    double physical = 0, added = 0;
    for (std::size_t i = 0; i < m.node_mass.size(); ++i) {
        const double a = i < m.added_mass.size() ? m.added_mass[i] : 0.0;
        physical += m.node_mass[i] - a;
        added += a;
    }
    return physical > 0 ? added / physical : 0.0;
}

std::string describe(const ModelProblem& p) {
    std::string s = p.array.empty() ? std::string("info") : std::string(p.array);
    if (p.has_index)
        s += ", entry " + std::to_string(p.index);
    return s + ": " + p.what;
}

std::uint64_t mesh_hash(std::span<const double> rest_positions, std::span<const std::int32_t> tets) noexcept {
    XXH64_state_t state;
    XXH64_reset(&state, 0);
    const std::array<std::uint64_t, 2> sizes = {rest_positions.size(), tets.size()};
    update_le<std::uint64_t>(state, sizes);
    update_le(state, rest_positions);
    update_le(state, tets);
    return XXH64_digest(&state);
}

std::uint64_t settings_hash(const BakeInfo& info, std::span<const double> extra) noexcept {
    XXH64_state_t state;
    XXH64_reset(&state, 0);
    const auto values = info_values(info);
    update_le<double>(state, values);
    update_le(state, extra);
    return XXH64_digest(&state);
}

std::uint64_t settings_hash(const BakeInfo& info, std::span<const std::byte> extra) noexcept {
    XXH64_state_t state;
    XXH64_reset(&state, 0);
    const auto values = info_values(info);
    update_le<double>(state, values);
    if (!extra.empty())
        XXH64_update(&state, extra.data(), extra.size());
    return XXH64_digest(&state);
}

}  // namespace stab
