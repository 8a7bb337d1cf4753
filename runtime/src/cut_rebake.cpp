// SPDX-License-Identifier: MIT
// After a cut: the model's per-element data re-baked for the new and changed elements only
// (rebake), the simulation's element stores updated in place, and apply_cut, which runs the
// topology change of cut.cpp and then this, for the simulation (docs/cutting.md).

#include "cut.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "stab/element/element.hpp"

#include "element_store.hpp"

namespace stab::runtime::detail {

FilteredConstraints baked_constraints(const Model& model) {
    FilteredConstraints c;
    c.of_filtered.reserve(model.filtered.size());
    for (std::int32_t e : model.filtered)
        c.of_filtered.push_back(element::element_constraints(
            rest_corners(model, static_cast<std::size_t>(e)),
            static_cast<ConstraintKind>(model.constraint_kind[static_cast<std::size_t>(e)])));
    return c;
}

namespace {

// A re-baked element that the filter clamps: its K'e, constraints and clamped-mode count.
struct NewFiltered {
    std::int32_t e;
    std::size_t k;  // index into the re-baked list
    element::Filtered f;
    element::ElementConstraints c;
    int modes = 1;
};

// Position of element e in model.filtered, or −1.
std::ptrdiff_t filtered_position(const Model& model, std::int32_t e) {
    const auto it = std::lower_bound(model.filtered.begin(), model.filtered.end(), e);
    return it != model.filtered.end() && *it == e ? it - model.filtered.begin() : -1;
}

// The elements to re-bake (the changed ones, then the new), each with its parent's rotation as
// warm start (a piece has its parent's deformation gradient: new nodes were interpolated
// linearly along the edges).
void warm_starts(const Model& model, const TopologyChange& change, const ElementBlocks& blocks,
                 const FilteredElements& filtered, const std::vector<std::int32_t>& lane_of,
                 std::vector<std::int32_t>& rebaked, std::vector<std::array<double, 4>>& quat) {
    rebaked = change.changed;
    std::vector<std::int32_t> parents = change.changed;
    for (std::size_t k = 0; k < change.parent.size(); ++k) {
        rebaked.push_back(static_cast<std::int32_t>(change.old_tets + k));
        parents.push_back(change.parent[k]);
    }
    quat.resize(rebaked.size());
    for (std::size_t k = 0; k < rebaked.size(); ++k) {
        const auto p = parents[k];
        if (const auto lane = lane_of[static_cast<std::size_t>(p)]; lane >= 0) {
            const std::size_t b = static_cast<std::size_t>(lane) / lanes,
                              l = static_cast<std::size_t>(lane) % lanes;
            for (std::size_t i = 0; i < 4; ++i)
                quat[k][i] = blocks.quat[(b * 4 + i) * lanes + l];
        } else if (const auto f = filtered_position(model, p); f >= 0) {
            for (std::size_t i = 0; i < 4; ++i)
                quat[k][i] = filtered.quat[4 * static_cast<std::size_t>(f) + i];
        } else {
            quat[k] = {1, 0, 0, 0};
        }
    }
}

// Kernels of the re-baked elements: the bake's own per-element calls. Records which of them
// were filtered before (was_filtered) and which the filter clamps now (now_filtered).
void rebake_kernels(Model& model, const TopologyChange& change, const std::vector<std::int32_t>& rebaked,
                    double omega2_limit, bool filter, std::vector<NewFiltered>& now_filtered,
                    std::vector<std::uint8_t>& was_filtered) {
    const Material& mat = model.info.material;
    const Treatment treatment = model.info.treatment;
    was_filtered.assign(rebaked.size(), 0);
    for (std::size_t k = 0; k < rebaked.size(); ++k) {
        const auto e = static_cast<std::size_t>(rebaked[k]);
        was_filtered[k] = e < change.old_tets && filtered_position(model, rebaked[k]) >= 0;
        const element::Corners x = rest_corners(model, e);
        const element::ElementBound b = element::bound_element(x, mat, model.info.typical_edge, {});
        model.omega2[e] = b.omega2;
        model.shape_class[e] = static_cast<std::uint8_t>(b.shape_class);
        model.filtered_modes[e] = 0;
        model.constraint_kind[e] = static_cast<std::uint8_t>(ConstraintKind::none);
        if (filter && b.omega2 > omega2_limit) {
            NewFiltered nf{rebaked[k], k, element::filter_element(x, b, mat, omega2_limit), {}, 1};
            nf.modes = std::max(1, nf.f.clamped_modes);
            if (treatment == Treatment::class_constraints)
                nf.c = element::class_constraints(b.geometry, b.shape_class, nf.modes);
            model.filtered_modes[e] = static_cast<std::uint8_t>(std::min(nf.modes, 255));
            model.constraint_kind[e] = static_cast<std::uint8_t>(
                treatment == Treatment::modal_constraints ? ConstraintKind::modal : nf.c.local.kind);
            now_filtered.push_back(std::move(nf));
        }
    }
}

// Modal constraints: those of the elements kept, and the clamped modes of the new ones.
void merge_modal_constraints(Model& model, const std::vector<std::int32_t>& removed,
                             const std::vector<NewFiltered>& now_filtered) {
    std::vector<std::pair<std::int32_t, std::size_t>> order;  // element, source (old index or ~new index)
    for (std::size_t m = 0; m < model.modal_element.size(); ++m)
        if (!std::binary_search(removed.begin(), removed.end(), model.modal_element[m]))
            order.emplace_back(model.modal_element[m], m);
    std::vector<double> added;
    for (const NewFiltered& nf : now_filtered)
        for (int q = 0; q < nf.modes; ++q) {
            order.emplace_back(nf.e, ~(added.size() / 12));
            for (int row = 0; row < 12; ++row)
                added.push_back(nf.f.eigenvectors(row, 11 - q));
        }
    std::stable_sort(order.begin(), order.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<std::int32_t> elements;
    std::vector<double> vectors;
    for (const auto& [e, src] : order) {
        elements.push_back(e);
        const double* phi =
            src < model.modal_element.size() ? &model.modal_vectors[12 * src] : &added[12 * ~src];
        vectors.insert(vectors.end(), phi, phi + 12);
    }
    model.modal_element = std::move(elements);
    model.modal_vectors = std::move(vectors);
}

// The filtered list: the old entries that were not re-baked, merged with the new ones
// (ascending), with their stores (K'e, corners, rotations, constraints). Renamed corners are
// refreshed from the model's tets.
void merge_filtered(Model& model, const std::vector<std::int32_t>& rebaked,
                    const std::vector<std::uint8_t>& was_filtered, std::vector<NewFiltered>& now_filtered,
                    const std::vector<std::array<double, 4>>& quat, FilteredElements& filtered,
                    FilteredConstraints& constraints) {
    std::vector<std::int32_t> removed;
    for (std::size_t k = 0; k < rebaked.size(); ++k)
        if (was_filtered[k])
            removed.push_back(rebaked[k]);
    std::sort(removed.begin(), removed.end());
    std::sort(now_filtered.begin(), now_filtered.end(),
              [](const NewFiltered& a, const NewFiltered& b) { return a.e < b.e; });
    const std::size_t count = model.filtered.size() - removed.size() + now_filtered.size();
    std::vector<std::int32_t> list;
    std::vector<double> stiffness;
    FilteredElements fe;
    FilteredConstraints fc;
    list.reserve(count);
    stiffness.reserve(144 * count);
    fe.count = count;
    fe.nodes.reserve(4 * count);
    fe.grad.reserve(9 * count);
    fe.rest.reserve(12 * count);
    fe.volume.reserve(count);
    fe.quat.reserve(4 * count);
    fe.rotation.reserve(9 * count);
    fc.of_filtered.reserve(count);
    std::size_t i = 0, j = 0;
    while (i < model.filtered.size() || j < now_filtered.size()) {
        const bool take_old =
            j == now_filtered.size() || (i < model.filtered.size() && model.filtered[i] < now_filtered[j].e);
        if (take_old) {
            const std::int32_t e = model.filtered[i];
            if (!std::binary_search(removed.begin(), removed.end(), e)) {
                list.push_back(e);
                stiffness.insert(stiffness.end(),
                                 model.filtered_stiffness.begin() + 144 * static_cast<std::ptrdiff_t>(i),
                                 model.filtered_stiffness.begin() + 144 * static_cast<std::ptrdiff_t>(i + 1));
                for (std::size_t q = 0; q < 4; ++q)
                    fe.nodes.push_back(model.tets[4 * static_cast<std::size_t>(e) + q]);
                fe.grad.insert(fe.grad.end(), filtered.grad.begin() + 9 * static_cast<std::ptrdiff_t>(i),
                               filtered.grad.begin() + 9 * static_cast<std::ptrdiff_t>(i + 1));
                fe.rest.insert(fe.rest.end(), filtered.rest.begin() + 12 * static_cast<std::ptrdiff_t>(i),
                               filtered.rest.begin() + 12 * static_cast<std::ptrdiff_t>(i + 1));
                fe.volume.push_back(filtered.volume[i]);
                fe.quat.insert(fe.quat.end(), filtered.quat.begin() + 4 * static_cast<std::ptrdiff_t>(i),
                               filtered.quat.begin() + 4 * static_cast<std::ptrdiff_t>(i + 1));
                fe.rotation.insert(fe.rotation.end(),
                                   filtered.rotation.begin() + 9 * static_cast<std::ptrdiff_t>(i),
                                   filtered.rotation.begin() + 9 * static_cast<std::ptrdiff_t>(i + 1));
                fc.of_filtered.push_back(constraints.of_filtered[i]);
            }
            ++i;
        } else {
            const NewFiltered& nf = now_filtered[j++];
            const std::size_t at = list.size();
            list.push_back(nf.e);
            for (int r = 0; r < 12; ++r)
                for (int c = 0; c < 12; ++c)
                    stiffness.push_back(nf.f.stiffness(r, c));
            fe.nodes.resize(4 * (at + 1));
            fe.grad.resize(9 * (at + 1));
            fe.rest.resize(12 * (at + 1));
            fe.volume.resize(at + 1);
            fill_filtered(fe, at, model, static_cast<std::size_t>(nf.e));
            const auto& q = quat[nf.k];
            fe.quat.insert(fe.quat.end(), q.begin(), q.end());
            const Eigen::Matrix3d r =
                Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
            for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b)
                    fe.rotation.push_back(r(a, b));
            fc.of_filtered.push_back(nf.c);
        }
    }
    fe.stiffness = stiffness;
    symmetrize_stiffness(fe);
    if (model.info.treatment == Treatment::modal_constraints)
        merge_modal_constraints(model, removed, now_filtered);
    model.filtered = std::move(list);
    model.filtered_stiffness = std::move(stiffness);
    filtered = std::move(fe);
    constraints = std::move(fc);
}

// Lanes of the unfiltered elements: re-baked ones rewritten (or moved out when filtered),
// renumbered ones refreshed, new ones in free lanes or a new block. Returns, per re-baked
// element, whether it is filtered now.
std::vector<std::uint8_t> update_lanes(const Model& model, const TopologyChange& change,
                                       const std::vector<std::int32_t>& rebaked,
                                       const std::vector<NewFiltered>& now_filtered,
                                       const std::vector<std::array<double, 4>>& quat, ElementBlocks& blocks,
                                       std::vector<std::int32_t>& lane_of,
                                       std::vector<std::int32_t>& free_lanes) {
    auto take_lane = [&]() {
        if (free_lanes.empty()) {
            const std::size_t b = blocks.block_count++;
            blocks.nodes.resize(4 * lanes * blocks.block_count, 0);
            blocks.grad.resize(9 * lanes * blocks.block_count, 0.0);
            blocks.volume.resize(lanes * blocks.block_count, 0.0);
            blocks.quat.resize(4 * lanes * blocks.block_count, 0.0);
            blocks.element.resize(lanes * blocks.block_count, -1);
            for (std::size_t l = lanes; l-- > 0;) {
                blocks.quat[b * 4 * lanes + l] = 1.0;
                free_lanes.push_back(static_cast<std::int32_t>(b * lanes + l));
            }
        }
        const auto lane = free_lanes.back();
        free_lanes.pop_back();
        return lane;
    };
    std::vector<std::uint8_t> filtered_now(rebaked.size(), 0);
    for (const auto& nf : now_filtered)
        filtered_now[nf.k] = 1;
    for (std::size_t k = 0; k < rebaked.size(); ++k) {
        const auto e = static_cast<std::size_t>(rebaked[k]);
        if (filtered_now[k]) {
            if (lane_of[e] >= 0) {
                clear_lane(blocks, static_cast<std::size_t>(lane_of[e]));
                free_lanes.push_back(lane_of[e]);
                lane_of[e] = -1;
            }
            continue;
        }
        if (lane_of[e] < 0)
            lane_of[e] = take_lane();
        const auto lane = static_cast<std::size_t>(lane_of[e]);
        fill_lane(blocks, lane, model, e);
        const std::size_t b = lane / lanes, l = lane % lanes;
        for (std::size_t i = 0; i < 4; ++i)
            blocks.quat[(b * 4 + i) * lanes + l] = quat[k][i];
    }
    for (std::int32_t e : change.renumbered)
        if (const auto lane = lane_of[static_cast<std::size_t>(e)]; lane >= 0)
            fill_lane(blocks, static_cast<std::size_t>(lane), model, static_cast<std::size_t>(e));
    return filtered_now;
}

}  // namespace

bool rebake(Model& model, const TopologyChange& change, double omega2_limit, bool filter,
            ElementBlocks& blocks, FilteredElements& filtered, FilteredConstraints& constraints,
            std::vector<std::int32_t>& lane_of, std::vector<std::int32_t>& free_lanes, CutReport& report) {
    lane_of.resize(model.tet_count(), -1);
    std::vector<std::int32_t> rebaked;
    std::vector<std::array<double, 4>> quat;
    warm_starts(model, change, blocks, filtered, lane_of, rebaked, quat);

    std::vector<NewFiltered> now_filtered;
    std::vector<std::uint8_t> was_filtered;
    rebake_kernels(model, change, rebaked, omega2_limit, filter, now_filtered, was_filtered);
    report.rebaked_elements = rebaked.size();
    report.newly_filtered = now_filtered.size();

    bool renumbered_filtered = false;
    for (std::int32_t e : change.renumbered)
        renumbered_filtered = renumbered_filtered || filtered_position(model, e) >= 0;
    const bool any_was_filtered =
        std::any_of(was_filtered.begin(), was_filtered.end(), [](std::uint8_t w) { return w != 0; });
    const bool list_changed = !now_filtered.empty() || any_was_filtered;
    if (list_changed || renumbered_filtered)
        merge_filtered(model, rebaked, was_filtered, now_filtered, quat, filtered, constraints);
    report.filtered_elements = model.filtered.size();

    const std::vector<std::uint8_t> filtered_now =
        update_lanes(model, change, rebaked, now_filtered, quat, blocks, lane_of, free_lanes);
    double w2 = 0;
    for (std::size_t k = 0; k < rebaked.size(); ++k)
        if (!filtered_now[k])
            w2 = std::max(w2, model.omega2[static_cast<std::size_t>(rebaked[k])]);
    report.omega2_max_unfiltered = w2;

    // The constraint set of the filtered elements, built as the bake builds it. The filtered
    // treatment is rebuilt whenever the filtered elements changed (their K'e, corners or
    // constraints).
    if (!(list_changed || renumbered_filtered))
        return false;
    std::vector<std::array<std::int32_t, 4>> tets(model.filtered.size());
    for (std::size_t f = 0; f < model.filtered.size(); ++f)
        for (std::size_t q = 0; q < 4; ++q)
            tets[f][q] = model.tets[4 * static_cast<std::size_t>(model.filtered[f]) + q];
    element::build_constraint_set(tets, constraints.of_filtered, model.rest_positions, model);
    return true;
}

CutState::CutState(const Model& model, const ElementBlocks& blocks)
    : cutter(model), constraints(baked_constraints(model)), lane_of(model.tet_count(), -1) {
    for (std::size_t slot = 0; slot < blocks.block_count * lanes; ++slot) {
        if (blocks.element[slot] >= 0)
            lane_of[static_cast<std::size_t>(blocks.element[slot])] = static_cast<std::int32_t>(slot);
        else
            free_lanes.push_back(static_cast<std::int32_t>(slot));
    }
}

bool apply_cut(CutState& cs, SimulationState& s, const CutSurface& surface, const CutSettings& settings,
               double omega2_limit, CutReport& report) {
    Model& m = s.model;
    double typical = m.info.typical_edge;
    if (!(typical > 0)) {  // no baked typical edge: the edge of a tet of the mean volume
        double volume = 0;
        for (std::size_t t = 0; t < m.tet_count(); ++t)
            volume += std::abs(element::signed_volume(rest_corners(m, t)));
        typical = std::cbrt(6.0 * std::sqrt(2.0) * volume / static_cast<double>(m.tet_count()));
    }
    using Clock = std::chrono::steady_clock;
    const auto t0 = Clock::now();
    const TopologyChange ch = cs.cutter.cut(m, surface, settings.snap * typical);
    const std::size_t n = m.node_count();
    report.crossed_elements = ch.crossed;
    report.new_elements = m.tet_count() - ch.old_tets;
    report.edge_nodes = ch.edge_nodes;
    report.duplicated_nodes = ch.new_nodes.size() - ch.edge_nodes;
    report.separated_faces = ch.separated_faces;

    // State of the new nodes: interpolated along their edge (or copied), current frame.
    s.x.resize(3 * n, 0.0);
    s.v.resize(3 * n, 0.0);
    s.f.resize(3 * n, 0.0);
    s.mass.resize(n, 0.0);
    s.inv_mass.resize(n, 0.0);
    s.fixed.resize(n, 0);
    s.fixed_path_of.resize(n, -1);
    for (std::size_t k = 0; k < ch.new_nodes.size(); ++k) {
        const auto& nn = ch.new_nodes[k];
        const std::size_t i = ch.old_nodes + k, a = static_cast<std::size_t>(nn.a),
                          b = static_cast<std::size_t>(nn.b);
        for (std::size_t q = 0; q < 3; ++q) {
            s.x[3 * i + q] = (1 - nn.t) * s.x[3 * a + q] + nn.t * s.x[3 * b + q];
            s.v[3 * i + q] = (1 - nn.t) * s.v[3 * a + q] + nn.t * s.v[3 * b + q];
        }
        s.fixed[i] = s.fixed[a] && s.fixed[b] ? 1 : 0;
        // A fixed node on a path: the new node keeps its offset from the first end's path.
        if (s.fixed[i] && s.fixed_path_of[a] >= 0) {
            const auto j = static_cast<std::size_t>(s.fixed_path_of[a]);
            s.fixed_path_of[i] = static_cast<std::int32_t>(s.moving_nodes.size());
            s.moving_nodes.push_back(static_cast<std::int32_t>(i));
            s.moving_path.push_back(s.moving_path[j]);
            for (std::size_t q = 0; q < 3; ++q)
                s.moving_base.push_back(s.moving_base[3 * j + q] + s.x[3 * i + q] - s.x[3 * a + q]);
            s.moving_target.insert(s.moving_target.end(), 3, 0.0);
            s.moving_velocity.insert(s.moving_velocity.end(), 3, 0.0);
        }
    }
    auto set_mass = [&](std::size_t i) {
        s.mass[i] = m.node_mass[i];
        s.inv_mass[i] = s.fixed[i] ? 0.0 : 1.0 / s.mass[i];
    };
    for (std::int32_t i : ch.reweighed)
        set_mass(static_cast<std::size_t>(i));
    for (std::size_t i = ch.old_nodes; i < n; ++i)
        set_mass(i);

    const auto t1 = Clock::now();
    const bool rebuild = rebake(m, ch, omega2_limit, settings.filter, s.blocks, s.filtered, cs.constraints,
                                cs.lane_of, cs.free_lanes, report);
    report.seconds_topology = std::chrono::duration<double>(t1 - t0).count();
    report.seconds_kernels = std::chrono::duration<double>(Clock::now() - t1).count();
    return rebuild;
}

}  // namespace stab::runtime::detail
