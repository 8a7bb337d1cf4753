// SPDX-License-Identifier: MIT
#pragma once
/// A baked model: everything the runtime needs to step a scene. The bake makes it, the `.stab`
/// cache (formats/cache) stores it, the runtime steps it; this header is the one definition of
/// its arrays and of the rules they obey (check_model), see docs/design.md.
///
/// Why flat arrays: the cache is a table of sections, each one contiguous array of one scalar
/// type; a flat vector maps to a section one to one, loads with a single read and needs no
/// parsing. An empty vector means "the scene does not need this" and its section is left out
/// of the file. Standard library only: the runtime links this without Eigen types in its
/// interface.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "stab/core/types.hpp"

namespace stab {

/// Settings the bake was run with; they decide the filtered stiffness, so they are hashed.
struct BakeInfo {
    Material material;            ///< E, ν, ρ of the whole mesh
    double dt = 0;                ///< the time step the model was filtered for, s
    double stability_radius = 2;  ///< c of the integrator (2 for symplectic Euler / Verlet)
    double safety = 0.9;          ///< the filter keeps ω² ≤ (safety · c / Δt)²
    double omega2_limit = 0;      ///< (safety · c / dt)², 1/s²: the clamp limit divided by me
    double typical_edge = 0;      ///< m, the edge length the `small` class is measured against
    Treatment treatment = Treatment::class_constraints;          ///< what replaces the removed stiffness ΔK
    FilterSelection selection = FilterSelection::element_bound;  ///< which elements were filtered
    /// 1/s²: with FilterSelection::certified, the Lanczos estimate of λmax of the certificate operator
    /// (M⁻¹K' for an explicit treatment, M⁻¹(K' + (1 − c²/2)ΔK) for the implicit one) that the
    /// bake accepted; 0 with the element bound (the runtime then certifies by max ω²e).
    double certified_lambda = 0;
    std::uint64_t mesh_hash = 0;      ///< xxh64 of rest positions and tets (see mesh_hash())
    std::uint64_t settings_hash = 0;  ///< xxh64 of the fields above and the bake options
};

/// One baked model. Shapes are given as "rows × columns" of the flat arrays.
struct Model {
    BakeInfo info;

    // Mesh (always present)
    std::vector<double> rest_positions;  ///< #nodes × 3, m
    std::vector<std::int32_t> tets;      ///< #tets × 4, positively oriented
    std::vector<double> node_mass;       ///< #nodes, kg (lumped: Σ ρVe/4)

    // Per element (always present)
    std::vector<std::uint8_t> shape_class;  ///< #tets, ShapeClass codes
    /// #tets, λmax(Ke)/me of the unfiltered element, 1/s² (an element the element-bound hybrid
    /// gave mass: over its scaled share se·me, which is the limit)
    std::vector<double> omega2;
    std::vector<std::uint8_t> filtered_modes;   ///< #tets, count of clamped modes (0: unfiltered)
    std::vector<std::uint8_t> constraint_kind;  ///< #tets, ConstraintKind codes

    // Filtered elements (empty when none is filtered)
    std::vector<std::int32_t> filtered;      ///< #filtered, element indices, ascending
    std::vector<double> filtered_stiffness;  ///< #filtered × 144, K'e in the rest frame, row-major, N/m

    // Constraints (each kind present only when used); shared edges stored once
    std::vector<std::int32_t> edge_nodes;    ///< #edge constraints × 2, node indices (a < b)
    std::vector<double> edge_rest;           ///< #edge constraints, l0², m²
    std::vector<std::int32_t> height_nodes;  ///< #height constraints × 4: face x, y, z, then apex w
    std::vector<double> height_rest;         ///< #height constraints, h0², m²
    std::vector<std::int32_t> volume_nodes;  ///< #volume constraints × 4, a positively oriented tet
    std::vector<double> volume_rest;         ///< #volume constraints, 6 V0, m³

    // Modal constraints (Treatment::modal_constraints): one per clamped mode,
    // C = φᵀ(Reᵀ xe − x0e) with φ the unit mode in the element's rest frame
    std::vector<std::int32_t> modal_element;  ///< #modal constraints, filtered element indices, ascending
    std::vector<double> modal_vectors;        ///< #modal constraints × 12, φ (corner by corner, x y z)

    // Scene data baked in (optional)
    std::vector<std::uint8_t> fixed;  ///< #nodes or empty: 1 where the node is fixed

    // Mass added by the bake (Treatment::hybrid; empty when none): part of node_mass, which is
    // the inertia the runtime steps with; body loads (gravity) act on node_mass − added_mass only.
    std::vector<double> added_mass;  ///< #nodes or empty, kg, 0 ≤ added_mass < node_mass

    std::size_t node_count() const { return node_mass.size(); }
    std::size_t tet_count() const { return tets.size() / 4; }
};

/// What check_model() found wrong: the array (the Model field's name, which is also the cache's
/// section name; empty for the bake settings in `info`), the flat index into it when one entry
/// is at fault, and a sentence saying what.
struct ModelProblem {
    std::string_view array;   ///< "node_mass", "tets", ...; empty: `info`
    std::uint64_t index = 0;  ///< flat index into `array`, when has_index
    bool has_index = false;
    std::string what;
};

/// The rules every model obeys, checked by the cache's writer and loader and by the runtime
/// before it steps one: counts of the arrays against each other, indices and codes in range,
/// finite values, positive masses and rest measures, `filtered` ascending and listing exactly
/// the elements with clamped modes. Cheapest checks first; the first problem found is returned.
/// Does not check the hashes (the cache does, against its header).
[[nodiscard]] std::optional<ModelProblem> check_model(const Model& model);

/// Σ added_mass / Σ (node_mass − added_mass): the mass the bake added relative to the physical
/// mass of the whole mesh (0 when `added_mass` is empty).
double added_mass_fraction(const Model& model) noexcept;

/// "<array>, entry <index>: <what>" (or "info: <what>"): a problem as one line for a message.
std::string describe(const ModelProblem& problem);

/// xxh64 (seed 0) identifying a mesh, independent of the machine's byte order: the hash of
/// rest_positions.size() and tets.size() as little-endian uint64, then the positions as
/// little-endian IEEE-754 binary64, then the tets as little-endian int32.
/// rest_positions: #nodes × 3, m; tets: #tets × 4, node indices.
std::uint64_t mesh_hash(std::span<const double> rest_positions, std::span<const std::int32_t> tets) noexcept;

/// xxh64 (seed 0) of the bake settings in `info` (E, ν, ρ, dt, stability_radius, safety,
/// omega2_limit, typical_edge, in this order, as little-endian binary64) followed by `extra`
/// (further bake options, as little-endian binary64: encode flags and integers as doubles).
/// `info.mesh_hash` and `info.settings_hash` are not part of it.
std::uint64_t settings_hash(const BakeInfo& info, std::span<const double> extra = {}) noexcept;

/// As above with `extra` taken as raw bytes (the caller fixes their byte order).
std::uint64_t settings_hash(const BakeInfo& info, std::span<const std::byte> extra) noexcept;

}  // namespace stab
