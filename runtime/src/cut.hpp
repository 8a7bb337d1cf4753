// SPDX-License-Identifier: MIT
#pragma once
// The runtime cut (docs/cutting.md): split the tets a cut surface crosses, separate the parts
// along it, and re-bake only the new and changed elements.
//
// Why this shape: a cut must cost what it changes, not what the mesh holds. The Cutter keeps,
// built once at the first cut, each node's star (the tets around it) and a uniform grid of the
// tets' rest bounding boxes; a cut visits the grid cells the surface passes through, the tets
// listed there, and the stars of the nodes it touches. Topology (Cutter::cut) and the element
// data (rebake) are separate steps so that the simulation updates its own stores in between.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "stab/core/model.hpp"
#include "stab/element/bake_element.hpp"
#include "stab/runtime/cut.hpp"

#include "forces.hpp"

namespace stab::runtime::detail {

/// A cut surface as the Cutter sees it: a plane, bounded or not, or a triangle.
struct CutSurface {
    enum class Kind : std::uint8_t { plane, bounded_plane, triangle } kind = Kind::plane;
    Vec3d normal{0, 0, 1};  // plane: n; triangle: (b − a) × (c − a)
    double offset = 0;      // plane: n·X = offset
    Vec3d box_min{}, box_max{};
    std::array<Vec3d, 3> triangle{};
};

/// What a cut changed in the mesh, for the simulation to update its state and stores.
struct TopologyChange {
    std::size_t old_nodes = 0;
    std::size_t old_tets = 0;
    std::vector<std::int32_t>
        changed;  // existing tets whose shape changed (a split keeps its first piece there)
    std::vector<std::int32_t>
        renumbered;  // existing tets with the same shape whose corners were renamed (node copies)
    std::vector<std::int32_t> parent;  // #tets − old_tets: the tet each appended piece came from
    struct NewNode {
        std::int32_t a = 0, b = 0;  // state x = (1 − t) x_a + t x_b; a node copy has b == a, t == 0
        double t = 0;
    };
    std::vector<NewNode> new_nodes;       // nodes old_nodes.. in order
    std::vector<std::int32_t> reweighed;  // existing nodes whose lumped mass changed
    std::size_t crossed = 0;
    std::size_t edge_nodes = 0;
    std::size_t separated_faces = 0;
};

class Cutter {
public:
    /// Stars and grid of the model's rest mesh: O(#tets), once.
    explicit Cutter(const Model& model);

    /// Split and separate along `surface`: appends nodes and tets to `model` (rest positions,
    /// tets, node masses, the fixed mask when present, and the per-tet arrays grown with
    /// zeros), changes the split tets in place. `snap` in m.
    TopologyChange cut(Model& model, const CutSurface& surface, double snap);

private:
    std::vector<std::vector<std::int32_t>> m_star;   // per node: tets around it
    std::vector<std::vector<std::int32_t>> m_cells;  // per grid cell: tets whose box meets it
    Vec3d m_origin{};
    double m_cell = 1;
    std::array<int, 3> m_dims{1, 1, 1};
    std::vector<std::uint32_t> m_tet_stamp, m_node_stamp;
    std::uint32_t m_stamp = 0;
    std::vector<signed char> m_side;  // per node, valid where m_node_stamp == m_stamp
    std::vector<double> m_distance;   // signed distance to the plane, m

    void add_to_grid(const Model& model, std::int32_t t);
    void star_remove(std::int32_t node, std::int32_t tet);

    // The passes of cut(), in its order; Work (cut.cpp) is what they hand each other.
    struct Work;
    void start(const Model& model);
    int side(const Model& model, const Work& work, std::int32_t node);
    std::vector<std::int32_t> candidate_tets(const CutSurface& surface, double snap);
    void select_crossed(Model& model, const std::vector<std::int32_t>& candidates, Work& work,
                        TopologyChange& change);
    void split_crossed(Model& model, Work& work, TopologyChange& change);
    void find_cut_faces(const Model& model, Work& work, TopologyChange& change);
    void find_copies(const Model& model, Work& work) const;
    void separate(Model& model, Work& work, TopologyChange& change);
    static std::vector<std::int32_t> touched_nodes(const Model& model, const Work& work);
    void reweigh(Model& model, const std::vector<std::int32_t>& touched, TopologyChange& change) const;
};

/// Element data the cut keeps between cuts: the constraints of each filtered element, in the
/// order of model.filtered (what filter_element chose; rebuilt from the baked kinds at the start).
struct FilteredConstraints {
    std::vector<element::ElementConstraints> of_filtered;
};

/// The constraints of the model's filtered elements as baked.
FilteredConstraints baked_constraints(const Model& model);

/// Re-bake the new and changed elements of `change` (kernels: bound, class, filter, constraint
/// choice) against `omega2_limit` (1/s²), update the model's per-element arrays, its filtered
/// list and K'e, the stores `blocks` (through `lane_of`, the lane of each unfiltered element,
/// and `free_lanes`) and `filtered` (rotations carried over from the parents), `constraints`
/// and the model's constraint set. Returns true when the filtered elements changed, so that
/// the filtered treatment must be rebuilt. Counts into `report`.
bool rebake(Model& model, const TopologyChange& change, double omega2_limit, bool filter,
            ElementBlocks& blocks, FilteredElements& filtered, FilteredConstraints& constraints,
            std::vector<std::int32_t>& lane_of, std::vector<std::int32_t>& free_lanes, CutReport& report);

/// What a cut changes in a simulation, by reference.
struct SimulationState {
    Model& model;
    std::vector<double>& x;
    std::vector<double>& v;
    std::vector<double>& f;
    std::vector<double>& mass;
    std::vector<double>& inv_mass;
    std::vector<std::uint8_t>& fixed;
    std::vector<std::int32_t>& fixed_path_of;
    std::vector<std::int32_t>& moving_nodes;
    std::vector<std::int32_t>& moving_path;
    std::vector<double>& moving_base;
    std::vector<double>& moving_target;
    std::vector<double>& moving_velocity;
    ElementBlocks& blocks;
    FilteredElements& filtered;
};

/// What the cut keeps between cuts of one simulation (built at the first cut).
struct CutState {
    CutState(const Model& model, const ElementBlocks& blocks);
    Cutter cutter;
    FilteredConstraints constraints;
    std::vector<std::int32_t> lane_of;     // per tet: its lane, or -1 (filtered)
    std::vector<std::int32_t> free_lanes;  // padding lanes to reuse
};

/// One cut of a simulation: topology, the new nodes' state and masses, the re-bake. Returns
/// true when the filtered treatment must be rebuilt (the caller's build_treatment()).
bool apply_cut(CutState& state, SimulationState& sim, const CutSurface& surface, const CutSettings& settings,
               double omega2_limit, CutReport& report);

}  // namespace stab::runtime::detail
