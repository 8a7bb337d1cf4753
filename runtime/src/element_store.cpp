// SPDX-License-Identifier: MIT
#include "element_store.hpp"

#include <algorithm>
#include <vector>

namespace stab::runtime::detail {

element::Corners rest_corners(const Model& model, std::size_t e) {
    element::Corners c;
    for (int k = 0; k < 4; ++k)
        for (int a = 0; a < 3; ++a)
            c(a, k) = model.rest_positions[3 * static_cast<std::size_t>(
                                                   model.tets[4 * e + static_cast<std::size_t>(k)]) +
                                           static_cast<std::size_t>(a)];
    return c;
}

bool fill_lane(ElementBlocks& blocks, std::size_t slot, const Model& model, std::size_t e) {
    const element::Corners c = rest_corners(model, e);
    const double vol = element::signed_volume(c);
    if (!(vol > 0))
        return false;
    const Eigen::Matrix<double, 4, 3> g = element::shape_gradients(c);
    const std::size_t b = slot / lanes, l = slot % lanes;
    for (std::size_t k = 0; k < 4; ++k)
        blocks.nodes[(b * 4 + k) * lanes + l] = model.tets[4 * e + k];
    for (std::size_t i = 0; i < 3; ++i)
        for (std::size_t a = 0; a < 3; ++a)
            blocks.grad[(b * 9 + 3 * i + a) * lanes + l] = g(static_cast<int>(i) + 1, static_cast<int>(a));
    blocks.volume[b * lanes + l] = vol;
    blocks.element[b * lanes + l] = static_cast<std::int32_t>(e);
    return true;
}

void clear_lane(ElementBlocks& blocks, std::size_t slot) {
    const std::size_t b = slot / lanes, l = slot % lanes;
    for (std::size_t k = 0; k < 4; ++k)
        blocks.nodes[(b * 4 + k) * lanes + l] = 0;
    for (std::size_t i = 0; i < 9; ++i)
        blocks.grad[(b * 9 + i) * lanes + l] = 0.0;
    blocks.volume[b * lanes + l] = 0.0;
    blocks.element[b * lanes + l] = -1;
    for (std::size_t i = 0; i < 4; ++i)
        blocks.quat[(b * 4 + i) * lanes + l] = i == 0 ? 1.0 : 0.0;
}

void fill_filtered(FilteredElements& filtered, std::size_t i, const Model& model, std::size_t e) {
    const element::Corners c = rest_corners(model, e);
    const Eigen::Matrix<double, 4, 3> g = element::shape_gradients(c);
    filtered.volume[i] = element::signed_volume(c);
    for (std::size_t k = 0; k < 4; ++k) {
        filtered.nodes[4 * i + k] = model.tets[4 * e + k];
        for (std::size_t a = 0; a < 3; ++a)
            filtered.rest[12 * i + 3 * k + a] = c(static_cast<int>(a), static_cast<int>(k));
    }
    for (std::size_t r = 0; r < 3; ++r)
        for (std::size_t a = 0; a < 3; ++a)
            filtered.grad[9 * i + 3 * r + a] = g(static_cast<int>(r) + 1, static_cast<int>(a));
}

void symmetrize_stiffness(FilteredElements& filtered) {
    for (std::size_t i = 0; i < filtered.count; ++i) {
        double* k = &filtered.stiffness[144 * i];
        for (int r = 0; r < 12; ++r)
            for (int c = r + 1; c < 12; ++c) {
                const double m = 0.5 * (k[12 * r + c] + k[12 * c + r]);
                k[12 * r + c] = k[12 * c + r] = m;
            }
    }
}

namespace {

// The fans of the nodes that are corners of a filtered element: star entry j (the element
// around[j] at its node) gets the index, within that node's star, of the face-connected piece of
// the star it lies in; other nodes' entries stay -1. In a manifold mesh every star is one fan
// (the link of a vertex is a sphere or a disk); a node where parts of the mesh touch only at a
// vertex or an edge has several, and the parts turn about it freely.
std::vector<std::int32_t> node_fans(const Model& model, const std::vector<std::uint32_t>& start,
                                    const std::vector<std::uint32_t>& around,
                                    const std::vector<std::int32_t>& filtered_nodes) {
    std::vector<std::int32_t> fan(around.size(), -1);
    std::vector<std::uint32_t> queue;
    auto shares_face = [&](std::uint32_t a, std::uint32_t b) {
        int common = 0;
        for (std::size_t i = 0; i < 4; ++i)
            for (std::size_t k = 0; k < 4; ++k)
                common += model.tets[4 * a + i] == model.tets[4 * b + k];
        return common >= 3;
    };
    for (std::int32_t corner : filtered_nodes) {
        const auto v = static_cast<std::size_t>(corner);
        if (start[v] == start[v + 1] || fan[start[v]] >= 0)
            continue;  // no elements, or done
        std::int32_t pieces = 0;
        for (std::uint32_t seed = start[v]; seed < start[v + 1]; ++seed) {
            if (fan[seed] >= 0)
                continue;
            fan[seed] = pieces;
            queue.assign(1, seed);
            for (std::size_t head = 0; head < queue.size(); ++head)
                for (std::uint32_t j = start[v]; j < start[v + 1]; ++j)
                    if (fan[j] < 0 && shares_face(around[queue[head]], around[j])) {
                        fan[j] = pieces;
                        queue.push_back(j);
                    }
            ++pieces;
        }
    }
    return fan;
}

// Append group k's patch (the nodes in `nodes`, in any order and with repeats) and its
// shape-match weights g = w (X − C)/ρ² (FilteredElements), and start every member of the group
// from its first member's quaternion. The group is the last one in group_offset.
void add_patch(FilteredElements& filtered, const Model& model, std::vector<std::int32_t>& nodes) {
    std::sort(nodes.begin(), nodes.end());
    nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
    // Positions relative to the patch's first node, so that the centroid's rounding is that
    // of the patch's size, not of its distance from the origin: a light tet hanging from a
    // heavy node has its centroid within 10⁻¹¹ of its size from that node, and Σ g = 0, on
    // which the shape match's independence of translation rests, would otherwise hold only to
    // the rounding of the absolute coordinates.
    const double* origin = &model.rest_positions[3 * static_cast<std::size_t>(nodes.front())];
    auto offset = [&](std::int32_t v, std::size_t a) {
        return model.rest_positions[3 * static_cast<std::size_t>(v) + a] - origin[a];
    };
    double total = 0, centroid[3] = {0, 0, 0};
    for (std::int32_t v : nodes) {
        const double w = model.node_mass[static_cast<std::size_t>(v)];
        total += w;
        for (std::size_t a = 0; a < 3; ++a)
            centroid[a] += w * offset(v, a);
    }
    for (double& c : centroid)
        c /= total;
    double spread = 0;  // Σ w|X − C|² / 3 with normalised w
    for (std::int32_t v : nodes) {
        const double w = model.node_mass[static_cast<std::size_t>(v)] / total;
        for (std::size_t a = 0; a < 3; ++a) {
            const double d = offset(v, a) - centroid[a];
            spread += w * d * d;
        }
    }
    spread /= 3;
    for (std::int32_t v : nodes) {
        const double w = model.node_mass[static_cast<std::size_t>(v)] / total;
        filtered.patch_node.push_back(v);
        for (std::size_t a = 0; a < 3; ++a)
            filtered.patch_g.push_back(w * (offset(v, a) - centroid[a]) / spread);
    }
    filtered.patch_offset.push_back(static_cast<std::uint32_t>(filtered.patch_node.size()));
    const std::size_t k = filtered.patch_offset.size() - 2;
    const auto lead = static_cast<std::size_t>(filtered.group_member[filtered.group_offset[k]]);
    for (std::uint32_t m = filtered.group_offset[k] + 1; m < filtered.group_offset[k + 1]; ++m)
        std::copy_n(&filtered.quat[4 * lead], 4,
                    &filtered.quat[4 * static_cast<std::size_t>(filtered.group_member[m])]);
}

}  // namespace

void build_rotation_patches(FilteredElements& filtered, const Model& model) {
    const std::size_t nn = model.node_mass.size(), nt = model.tets.size() / 4, nf = filtered.count;
    // Elements around each node (compressed rows), and filtered elements around each node.
    auto around_nodes = [nn](const std::int32_t* corners, std::size_t count,
                             std::vector<std::uint32_t>& start, std::vector<std::uint32_t>& list) {
        start.assign(nn + 1, 0);
        for (std::size_t i = 0; i < 4 * count; ++i)
            ++start[static_cast<std::size_t>(corners[i]) + 1];
        for (std::size_t i = 0; i < nn; ++i)
            start[i + 1] += start[i];
        std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
        list.resize(4 * count);
        for (std::size_t e = 0; e < count; ++e)
            for (std::size_t k = 0; k < 4; ++k)
                list[fill[static_cast<std::size_t>(corners[4 * e + k])]++] = static_cast<std::uint32_t>(e);
    };
    std::vector<std::uint32_t> start, around, fstart, faround;
    around_nodes(model.tets.data(), nt, start, around);
    around_nodes(filtered.nodes.data(), nf, fstart, faround);
    const std::vector<std::int32_t> fan = node_fans(model, start, around, filtered.nodes);
    // Each filtered element's fan at each of its corners, looked up once in the corner's star.
    std::vector<std::int32_t> corner_fan(4 * nf, -1);
    for (std::size_t i = 0; i < nf; ++i)
        for (std::size_t c = 0; c < 4; ++c) {
            const auto v = static_cast<std::size_t>(filtered.nodes[4 * i + c]);
            for (std::uint32_t j = start[v]; j < start[v + 1]; ++j)
                if (around[j] == static_cast<std::uint32_t>(model.filtered[i]))
                    corner_fan[4 * i + c] = fan[j];
        }
    // Filtered element i's fan at its corner v.
    auto fan_at = [&](std::size_t v, std::size_t i) {
        for (std::size_t c = 0; c < 4; ++c)
            if (static_cast<std::size_t>(filtered.nodes[4 * i + c]) == v)
                return corner_fan[4 * i + c];
        return std::int32_t{-1};
    };

    // Groups: breadth-first over filtered elements sharing a node (in the same fan of it), a new
    // group every group_cap elements, so that a piece is compact in the mesh.
    std::vector<std::int32_t> group_of(nf, -1);  // each element's group (-1: not reached yet)
    filtered.group_offset.assign(1, 0);
    filtered.group_member.clear();
    std::vector<std::int32_t> queue;
    for (std::size_t seed = 0; seed < nf; ++seed) {
        if (group_of[seed] >= 0)
            continue;
        queue.assign(1, static_cast<std::int32_t>(seed));
        auto group = static_cast<std::int32_t>(filtered.group_offset.size() - 1);
        std::size_t in_group = 0;
        group_of[seed] = group;
        for (std::size_t head = 0; head < queue.size(); ++head) {
            const auto e = static_cast<std::size_t>(queue[head]);
            if (in_group == group_cap) {  // close this piece; the rest of the component starts another
                filtered.group_offset.push_back(static_cast<std::uint32_t>(filtered.group_member.size()));
                ++group;
                in_group = 0;
            }
            group_of[e] = group;
            filtered.group_member.push_back(static_cast<std::int32_t>(e));
            ++in_group;
            for (std::size_t k = 0; k < 4; ++k) {
                const auto v = static_cast<std::size_t>(filtered.nodes[4 * e + k]);
                const std::int32_t own = corner_fan[4 * e + k];
                for (std::uint32_t j = fstart[v]; j < fstart[v + 1]; ++j) {
                    const std::uint32_t other = faround[j];
                    if (group_of[other] >= 0 || fan_at(v, other) != own)
                        continue;
                    group_of[other] = group;  // queued
                    queue.push_back(static_cast<std::int32_t>(other));
                }
            }
        }
        filtered.group_offset.push_back(static_cast<std::uint32_t>(filtered.group_member.size()));
    }

    // Each group's patch: the corners of every element around a member's corner, in its fan.
    const std::size_t ng = filtered.group_offset.size() - 1;
    filtered.patch_offset.assign(1, 0);
    filtered.patch_node.clear();
    filtered.patch_g.clear();
    std::vector<std::int32_t> nodes;
    for (std::size_t k = 0; k < ng; ++k) {
        nodes.clear();
        for (std::uint32_t m = filtered.group_offset[k]; m < filtered.group_offset[k + 1]; ++m) {
            const auto e = static_cast<std::size_t>(filtered.group_member[m]);
            for (std::size_t c = 0; c < 4; ++c) {
                const auto v = static_cast<std::size_t>(filtered.nodes[4 * e + c]);
                const std::int32_t own = corner_fan[4 * e + c];
                for (std::uint32_t j = start[v]; j < start[v + 1]; ++j)
                    if (fan[j] == own)
                        for (std::size_t q = 0; q < 4; ++q)
                            nodes.push_back(model.tets[4 * static_cast<std::size_t>(around[j]) + q]);
            }
        }
        add_patch(filtered, model, nodes);
    }
}

void build_corner_patches(FilteredElements& filtered, const Model& model) {
    filtered.group_offset.assign(1, 0);
    filtered.group_member.clear();
    filtered.patch_offset.assign(1, 0);
    filtered.patch_node.clear();
    filtered.patch_g.clear();
    std::vector<std::int32_t> nodes;
    for (std::size_t i = 0; i < filtered.count; ++i) {
        filtered.group_member.push_back(static_cast<std::int32_t>(i));
        filtered.group_offset.push_back(static_cast<std::uint32_t>(filtered.group_member.size()));
        nodes.assign(filtered.nodes.begin() + static_cast<std::ptrdiff_t>(4 * i),
                     filtered.nodes.begin() + static_cast<std::ptrdiff_t>(4 * i + 4));
        add_patch(filtered, model, nodes);
    }
}

}  // namespace stab::runtime::detail
