// SPDX-License-Identifier: MIT
// Prescribed motion: which nodes are fixed (runtime::select_fixed, the one selection of the
// scene's fixed sets and the model's mask), the paths of the moving ones, and the velocity that
// takes a moving support to its path's position at the end of a step.

#include "impl.hpp"

#include <algorithm>
#include <string>

namespace stab::runtime {
namespace detail {

Vec3d path_offset(const Path& p, double t) {
    if (p.keyframes.empty())
        return {p.velocity[0] * t, p.velocity[1] * t, p.velocity[2] * t};
    const auto& k = p.keyframes;
    if (t <= k.front().time) {
        if (k.front().time <= 0)
            return k.front().offset;
        const double w = std::max(t, 0.0) / k.front().time;  // from 0 at t = 0 to the first keyframe
        return {w * k.front().offset[0], w * k.front().offset[1], w * k.front().offset[2]};
    }
    if (t >= k.back().time)
        return k.back().offset;
    std::size_t i = 1;
    while (k[i].time < t)
        ++i;
    const double w = (t - k[i - 1].time) / (k[i].time - k[i - 1].time);
    Vec3d o;
    for (int a = 0; a < 3; ++a)
        o[a] = (1 - w) * k[i - 1].offset[a] + w * k[i].offset[a];
    return o;
}

namespace {
bool path_moves(const Path& p) {
    if (!p.keyframes.empty()) {
        for (const Keyframe& k : p.keyframes)
            if (k.offset != Vec3d{0, 0, 0})
                return true;
        return false;
    }
    return p.velocity != Vec3d{0, 0, 0};
}
}  // namespace

}  // namespace detail

using detail::path_moves;
using detail::path_offset;

Result<std::vector<std::int32_t>> select_fixed(std::span<const double> rest, const FixedSet& fs,
                                               std::span<const std::uint8_t> model_mask) noexcept {
    if (rest.size() % 3 != 0)
        return Error{ErrorCode::invalid_scene, "select_fixed: rest positions are not #nodes × 3"};
    const std::size_t n = rest.size() / 3;
    if (!detail::finite3(fs.a) || !detail::finite3(fs.b))
        return Error{ErrorCode::invalid_scene, "select_fixed: the set's corners or plane are not finite"};
    try {
        std::vector<std::int32_t> out;
        switch (fs.selection) {
            case Selection::box:
                for (std::size_t i = 0; i < n; ++i) {
                    bool in = true;
                    for (int a = 0; a < 3; ++a)
                        in = in && rest[3 * i + a] >= fs.a[a] && rest[3 * i + a] <= fs.b[a];
                    if (in)
                        out.push_back(static_cast<std::int32_t>(i));
                }
                return out;
            case Selection::half_space:
                for (std::size_t i = 0; i < n; ++i) {
                    double d = 0;
                    for (int a = 0; a < 3; ++a)
                        d += (rest[3 * i + a] - fs.a[a]) * fs.b[a];
                    if (d <= 0)
                        out.push_back(static_cast<std::int32_t>(i));
                }
                return out;
            case Selection::nodes:
                for (std::int32_t i : fs.nodes) {
                    if (i < 0 || static_cast<std::size_t>(i) >= n)
                        return Error{ErrorCode::invalid_scene, "select_fixed: node " + std::to_string(i) +
                                                                   " is out of range (" + std::to_string(n) +
                                                                   " nodes)"};
                    out.push_back(i);
                }
                return out;
            case Selection::model_mask:
                if (!model_mask.empty() && model_mask.size() != n)
                    return Error{ErrorCode::invalid_scene,
                                 "select_fixed: the fixed mask has " + std::to_string(model_mask.size()) +
                                     " entries for " + std::to_string(n) + " nodes"};
                for (std::size_t i = 0; i < model_mask.size(); ++i)
                    if (model_mask[i])
                        out.push_back(static_cast<std::int32_t>(i));
                return out;
        }
        return Error{ErrorCode::invalid_scene,
                     "select_fixed: unknown selection " + std::to_string(static_cast<int>(fs.selection))};
    } catch (...) {
        return Error{ErrorCode::out_of_memory, {}};
    }
}

std::string Simulation::Impl::setup_fixed() {
    fixed.assign(n, 0);
    motion.index_of.assign(n, -1);
    std::vector<FixedSet> sets = scene.fixed;
    if (sets.empty() && !model.fixed.empty()) {
        FixedSet mask;
        mask.selection = Selection::model_mask;
        sets.push_back(mask);
    }
    for (const FixedSet& fs : sets) {
        auto selected = select_fixed(model.rest_positions, fs, model.fixed);
        if (!selected.ok()) {
            setup_error = selected.error().code;
            return selected.error().message;
        }
        const bool moves = path_moves(fs.path);
        if (moves)
            motion.paths.push_back(fs.path);
        const Vec3d o = path_offset(fs.path, 0);
        for (std::int32_t node : selected.value()) {
            const auto i = static_cast<std::size_t>(node);
            if (fixed[i])
                continue;  // the first set wins
            fixed[i] = 1;
            if (moves) {
                motion.index_of[i] = static_cast<std::int32_t>(motion.nodes.size());
                motion.nodes.push_back(node);
                motion.path.push_back(static_cast<std::int32_t>(motion.paths.size() - 1));
                for (int a = 0; a < 3; ++a)
                    motion.base.push_back(model.rest_positions[3 * i + a] - o[a]);
            }
        }
    }
    motion.target.assign(motion.base.size(), 0);
    return {};
}

// Moving fixed nodes get the velocity that takes them to their path's position at t_end.
void Simulation::Impl::prescribe(double t_end) {
    const double inv_dt = 1.0 / dt;
    for (std::size_t k = 0; k < motion.nodes.size(); ++k) {
        const auto i = static_cast<std::size_t>(motion.nodes[k]);
        Vec3d o{0, 0, 0};
        if (motion.path[k] >= 0)
            o = path_offset(motion.paths[static_cast<std::size_t>(motion.path[k])], t_end);
        for (int a = 0; a < 3; ++a) {
            motion.target[3 * k + a] = motion.base[3 * k + a] + o[a];
            v[3 * i + a] = (motion.target[3 * k + a] - x[3 * i + a]) * inv_dt;
        }
    }
}

void Simulation::Impl::finish_prescribed() {
    for (std::size_t k = 0; k < motion.nodes.size(); ++k) {
        const auto i = static_cast<std::size_t>(motion.nodes[k]);
        for (int a = 0; a < 3; ++a)
            x[3 * i + a] = motion.target[3 * k + a];
    }
}

void Simulation::Impl::rebase_motion() {
    for (std::size_t k = 0; k < motion.nodes.size(); ++k) {
        const auto i = static_cast<std::size_t>(motion.nodes[k]);
        Vec3d o{0, 0, 0};
        if (motion.path[k] >= 0)
            o = path_offset(motion.paths[static_cast<std::size_t>(motion.path[k])], time);
        for (int a = 0; a < 3; ++a)
            motion.base[3 * k + a] = x[3 * i + a] - o[a];
    }
}

}  // namespace stab::runtime
