// SPDX-License-Identifier: MIT
// Setting a simulation up: the scene's checks, the model's elements in SIMD blocks and the
// filtered ones apart, the filtered treatment (rebuilt by a cut through the same path), and the
// force loop's threads. The model itself was checked by stab::check_model (create()).

#include "impl.hpp"

#include <algorithm>
#include <array>
#include <map>
#include <unordered_map>

#include "stab/core/log.hpp"
#include "stab/core/stability.hpp"
#include "stab/element/element.hpp"

#include "element_store.hpp"
#include "implicit.hpp"

#if STAB_WITH_TBB
#include <tbb/task_arena.h>
#endif

namespace stab::runtime {
namespace detail {
namespace {

std::string check_cuts(const Scene& s) {
    if (!(s.cut.snap >= 0 && s.cut.snap <= 0.1))
        return "cut.snap must be in [0, 0.1], got " + std::to_string(s.cut.snap);
    for (std::size_t k = 0; k < s.cuts.size(); ++k) {
        const CutPlane& p = s.cuts[k].plane;
        if (!std::isfinite(s.cuts[k].time) || (k > 0 && s.cuts[k].time < s.cuts[k - 1].time))
            return "cut times must be finite and in increasing order";
        if (!finite3(p.normal) || !std::isfinite(p.offset) || !finite3(p.box_min) || !finite3(p.box_max))
            return "cut " + std::to_string(k) + " has non-finite values";
        if (p.normal == Vec3d{0, 0, 0})
            return "cut " + std::to_string(k) + " has a zero normal";
    }
    for (std::size_t k = 0; k < s.blade.size(); ++k)
        if (!std::isfinite(s.blade[k].time) || !finite3(s.blade[k].a) || !finite3(s.blade[k].b) ||
            (k > 0 && !(s.blade[k].time > s.blade[k - 1].time)))
            return "blade sample " + std::to_string(k) +
                   ": times must be finite and strictly increasing, points finite";
    return {};
}

}  // namespace

std::string check_scene(const Scene& s, std::size_t n) {
    if (!(s.dt >= 0) || !std::isfinite(s.dt))
        return "dt must be >= 0 (0: the model's), got " + std::to_string(s.dt);
    if (!(s.damping >= 0) || !std::isfinite(s.damping))
        return "damping must be >= 0 1/s";
    if (static_cast<int>(s.integrator) > static_cast<int>(Integrator::backward_euler))
        return "integrator " + std::to_string(static_cast<int>(s.integrator)) +
               " is not one of the runtime's";
    if (!finite3(s.gravity) || !finite3(s.initial_velocity) || !finite3(s.initial_angular_velocity))
        return "gravity and initial velocities must be finite";
    if (s.rotation_iterations < 1 || s.rotation_iterations > 16)
        return "rotation_iterations must be in 1..16";
    if (!(s.projection.tolerance > 0))
        return "projection.tolerance must be > 0";
    if (s.projection.max_iterations < 1)
        return "projection.max_iterations must be >= 1";
    if (!(s.projection.regularization >= 0) || s.projection.regularization > 1e-2)
        return "projection.regularization must be in [0, 1e-2]";
    if (!(s.projection.refactor_ratio > 0 && s.projection.refactor_ratio < 1))
        return "projection.refactor_ratio must be in (0, 1)";
    if (s.projection.dense_limit < 0)
        return "projection.dense_limit must be >= 0";
    if (!(s.health.energy_factor > 1) || !(s.health.energy_floor >= 0) || s.health.check_interval < 1)
        return "health settings out of range";
    if (s.threads < 0)
        return "threads must be >= 0";
    if (!(s.backward_euler.cg_tolerance > 0) || s.backward_euler.cg_max_iterations < 1)
        return "backward_euler.cg_tolerance must be > 0 and cg_max_iterations >= 1";
    if (!s.selective_mass.elements.empty() && s.integrator != Integrator::symplectic_euler &&
        s.integrator != Integrator::stormer_verlet)
        return "selective mass scaling runs with symplectic Euler or Störmer-Verlet only";
    if (!s.selective_mass.elements.empty() && (!s.cuts.empty() || s.blade.size() >= 2))
        return "selective mass scaling cannot be cut (its added mass is attached to the uncut elements): "
               "remove the "
               "scheduled cuts or the blade";
    for (const NodalLoad& l : s.loads)
        if (l.node < 0 || static_cast<std::size_t>(l.node) >= n || !finite3(l.force))
            return "a nodal load refers to node " + std::to_string(l.node) + " or is not finite";
    if (auto e = check_cuts(s); !e.empty())
        return e;
    for (const FixedSet& fs : s.fixed) {
        for (std::int32_t i : fs.nodes)
            if (fs.selection == Selection::nodes && (i < 0 || static_cast<std::size_t>(i) >= n))
                return "a fixed node index " + std::to_string(i) + " is out of range";
        if (!finite3(fs.a) || !finite3(fs.b) || !finite3(fs.path.velocity))
            return "a fixed set has non-finite values";
        for (std::size_t k = 0; k < fs.path.keyframes.size(); ++k)
            if (!std::isfinite(fs.path.keyframes[k].time) || !finite3(fs.path.keyframes[k].offset) ||
                (k > 0 && !(fs.path.keyframes[k].time > fs.path.keyframes[k - 1].time)))
                return "keyframe times must be finite and strictly increasing";
    }
    return {};
}

// Δt against the model's certificate (stab::certified_omega2: the certified λmax, or the
// element bound), the one rule of create() and set_dt(); every treatment is stable under it
// (the implicit schemes: docs/accuracy.md). Empty when Δt is stable, else why not.
std::string check_step(const Model& model, const Scene& scene, double dt) {
    const double bound = stab::certified_omega2(model);
    if (stab::step_is_stable(scene.integrator, scene.damping, bound, dt))
        return {};
    const double radius = stab::stability_radius(scene.integrator, scene.damping, dt);
    return "Δt = " + std::to_string(dt) + " s gives ω_max Δt = " + std::to_string(std::sqrt(bound) * dt) +
           " above the stability radius " + std::to_string(radius) +
           " of the integrator with this damping (largest stable Δt by the model's certificate: " +
           std::to_string(stab::largest_stable_dt(scene.integrator, scene.damping, bound)) + " s)";
}

}  // namespace detail

std::string Simulation::Impl::setup() {
    n = model.node_count();
    const std::size_t t = model.tet_count();
    if (auto e = setup_fixed(); !e.empty())
        return e;

    mass = model.node_mass;
    inv_mass.resize(n);
    for (std::size_t i = 0; i < n; ++i)
        inv_mass[i] = fixed[i] ? 0.0 : 1.0 / mass[i];
    x = model.rest_positions;
    v.assign(3 * n, 0.0);
    f.assign(3 * n, 0.0);

    // Initial velocity: uniform plus a rigid rotation about the centre of mass.
    Vec3d com{0, 0, 0};
    double total = 0;
    for (std::size_t i = 0; i < n; ++i) {
        total += mass[i];
        for (int a = 0; a < 3; ++a)
            com[a] += mass[i] * x[3 * i + a];
    }
    for (double& c : com)
        c /= total;
    const Vec3d& w = scene.initial_angular_velocity;
    for (std::size_t i = 0; i < n; ++i) {
        if (fixed[i])
            continue;
        const double r0 = x[3 * i] - com[0], r1 = x[3 * i + 1] - com[1], r2 = x[3 * i + 2] - com[2];
        v[3 * i] = scene.initial_velocity[0] + w[1] * r2 - w[2] * r1;
        v[3 * i + 1] = scene.initial_velocity[1] + w[2] * r0 - w[0] * r2;
        v[3 * i + 2] = scene.initial_velocity[2] + w[0] * r1 - w[1] * r0;
    }

    gravity = scene.gravity;
    loads = scene.loads;
    if (!model.added_mass.empty()) {
        // Mass the bake added (treatment hybrid) carries no weight unless the scene says so:
        // gravity becomes the nodal forces m_physical·g, so that the static answer stays the
        // physical one.
        if (!scene.cuts.empty() || scene.blade.size() >= 2)
            return "this model carries mass added by the bake (treatment hybrid), which a cut cannot split: "
                   "bake it with treatment implicit to cut it";
        if (gravity != Vec3d{0, 0, 0} && !scene.weigh_added_mass) {
            for (std::size_t i = 0; i < n; ++i)
                if (!fixed[i]) {
                    const double m = model.node_mass[i] - model.added_mass[i];
                    loads.push_back(
                        {static_cast<std::int32_t>(i), {m * gravity[0], m * gravity[1], m * gravity[2]}});
                }
            gravity = {0, 0, 0};
        }
    }
    const Material& mat = model.info.material;
    lame.mu = mat.young_modulus / (2 * (1 + mat.poisson_ratio));
    lame.lambda =
        mat.young_modulus * mat.poisson_ratio / ((1 + mat.poisson_ratio) * (1 - 2 * mat.poisson_ratio));
    if (!(lame.mu > 0) || !std::isfinite(lame.lambda))
        return "the model's material (E, ν) is invalid";

    // Elements: filtered ones scalar from K'e, the others in SIMD blocks.
    std::vector<std::uint8_t> is_filtered(t, 0);
    for (std::int32_t e : model.filtered)
        is_filtered[static_cast<std::size_t>(e)] = 1;
    const std::size_t nu = t - model.filtered.size();
    blocks.block_count = (nu + detail::lanes - 1) / detail::lanes;
    const std::size_t bl = blocks.block_count * detail::lanes;
    blocks.nodes.assign(4 * bl, 0);
    blocks.grad.assign(9 * bl, 0.0);
    blocks.volume.assign(bl, 0.0);
    blocks.quat.assign(4 * bl, 0.0);
    blocks.element.assign(bl, -1);
    std::size_t slot = 0;
    for (std::size_t e = 0; e < t; ++e) {
        if (is_filtered[e])
            continue;
        if (!detail::fill_lane(blocks, slot, model, e))
            return "element " + std::to_string(e) + " has a non-positive rest volume";
        ++slot;
    }
    for (std::size_t b = 0; b < blocks.block_count; ++b)
        for (std::size_t l = 0; l < detail::lanes; ++l)
            blocks.quat[b * 4 * detail::lanes + l] = 1.0;

    filtered.count = model.filtered.size();
    filtered.nodes.resize(4 * filtered.count);
    filtered.grad.resize(9 * filtered.count);
    filtered.rest.resize(12 * filtered.count);
    filtered.volume.resize(filtered.count);
    filtered.stiffness = model.filtered_stiffness;
    filtered.quat.assign(4 * filtered.count, 0.0);
    filtered.rotation.assign(9 * filtered.count, 0.0);
    for (std::size_t i = 0; i < filtered.count; ++i) {
        detail::fill_filtered(filtered, i, model, static_cast<std::size_t>(model.filtered[i]));
        filtered.quat[4 * i] = 1.0;
        filtered.rotation[9 * i] = filtered.rotation[9 * i + 4] = filtered.rotation[9 * i + 8] = 1.0;
    }

    if (auto e = build_treatment(); !e.empty())
        return e;
    if (!scene.selective_mass.elements.empty()) {
        if (filtered.count > 0 &&
            detail::effective_treatment(scene.filtered_treatment, model.info.treatment) !=
                FilteredTreatmentKind::none) {
            setup_error = ErrorCode::invalid_scene;
            return "selective mass scaling needs a model without filtered elements (or the treatment none): "
                   "it replaces "
                   "the filter";
        }
        std::string err;
        selective.mass = detail::SelectiveMass::create(model, scene.selective_mass, mass, inv_mass, err);
        if (!selective.mass) {
            setup_error = ErrorCode::invalid_scene;
            return err;
        }
    }
    return finish_setup();
}

// The one path that (re)builds the filtered treatment from the model's filtered elements, K'e
// and constraints: creation calls it, and so does a cut after changing them (docs/cutting.md,
// "The hook for filtered treatments"). Every treatment is made here from those arrays, so a cut
// rebuilds whichever is active without code of its own.
std::string Simulation::Impl::build_treatment() {
    element_constraints.clear();
    phases.projection = false;
    phases.implicit = false;
    phases.cholmod = false;
    filtered.stiffness = model.filtered_stiffness;  // K'e; the implicit treatment puts Ke back
    detail::symmetrize_stiffness(filtered);
    filtered.elastic_stiffness = false;
    filtered.lame = lame;
    if (scene.corotational && scene.filtered_rotation == FilteredRotation::patch) {
        detail::build_rotation_patches(filtered, model);
    } else if (scene.corotational && scene.filtered_rotation == FilteredRotation::corners) {
        detail::build_corner_patches(filtered, model);
    } else {
        for (auto* offsets : {&filtered.group_offset, &filtered.patch_offset})
            offsets->clear();
        for (auto* members : {&filtered.group_member, &filtered.patch_node})
            members->clear();
        filtered.patch_g.clear();
    }
    const Material& mat = model.info.material;
    // The treatment of the removed stiffness.
    const detail::TreatmentChoice choice =
        detail::effective_treatment(scene.filtered_treatment, model.info.treatment);
    if (choice == FilteredTreatmentKind::implicit && filtered.count > 0) {
        if (scene.integrator == Integrator::backward_euler) {
            setup_error = ErrorCode::invalid_scene;
            return "implicit treatment: backward Euler already integrates every element implicitly; run the "
                   "unfiltered "
                   "model, or a filtered one with the treatment none";
        }
        if (scene.integrator == Integrator::fourth_order &&
            (scene.implicit.scheme == ImplicitScheme::backward ||
             scene.implicit.scheme == ImplicitScheme::damped)) {
            setup_error = ErrorCode::invalid_scene;
            return "implicit treatment: the fourth-order integrator needs the midpoint or trapezoidal scheme "
                   "(backward and damped drop some or all of the last step's velocity, which the "
                   "fourth-order "
                   "step is built on)";
        }
        // The automatic scheme: damped, but midpoint with the fourth-order integrator (above).
        ImplicitSettings implicit = scene.implicit;
        if (implicit.scheme == ImplicitScheme::automatic && scene.integrator == Integrator::fourth_order)
            implicit.scheme = radius * radius >= 2 ? ImplicitScheme::midpoint : ImplicitScheme::trapezoidal;
        // The forces use the full Ke (ΔKe = Ke − K'e is added back implicitly after the kick),
        // computed matrix-free from the rest geometry (elastic_stiffness), so the stored K'e is
        // needed only for ΔKe and then freed: 1 152 bytes per filtered element.
        std::vector<double> removed(144 * filtered.count);
        for (std::size_t i = 0; i < filtered.count; ++i) {
            const element::Mat12 k = element::stiffness(
                detail::rest_corners(model, static_cast<std::size_t>(model.filtered[i])), mat);
            for (int r = 0; r < 12; ++r)
                for (int col = 0; col < 12; ++col) {
                    const std::size_t q = 144 * i + static_cast<std::size_t>(12 * r + col);
                    removed[q] = 0.5 * (k(r, col) + k(col, r)) - filtered.stiffness[q];
                }
        }
        filtered.elastic_stiffness = true;
        std::vector<double>().swap(filtered.stiffness);
        std::string err;
        auto imp = detail::ImplicitRemovedStiffness::create(filtered, std::move(removed), mass, inv_mass,
                                                            implicit, radius, err);
        if (!imp) {
            setup_error = ErrorCode::solver;
            return err;
        }
        phases.implicit = true;
        phases.cholmod = imp->uses_cholmod();
        treatment = std::move(imp);
        return {};
    }
    const std::size_t constraints = model.edge_rest.size() + model.height_rest.size() +
                                    model.volume_rest.size() + model.modal_element.size();
    if (constraints > 0 && choice == FilteredTreatmentKind::rigid_projection) {
        auto p = std::make_unique<detail::FastProjection>();
        if (auto e = p->build(model, inv_mass, scene.projection, &filtered); !e.empty()) {
            setup_error = ErrorCode::solver;
            return "projection: " + e;
        }
        // Constraints of each filtered element: those on its edges or on its four nodes.
        std::unordered_map<std::uint64_t, std::int32_t> edge_of;
        std::map<std::array<std::int32_t, 4>, std::vector<std::int32_t>> tuple_of;
        for (std::size_t k = 0; k < p->constraint_count(); ++k) {
            const std::int32_t* nd = p->nodes(k);
            if (p->kind(k) == 0) {
                const auto a = static_cast<std::uint64_t>(std::min(nd[0], nd[1])),
                           b = static_cast<std::uint64_t>(std::max(nd[0], nd[1]));
                edge_of[(a << 32) | b] = static_cast<std::int32_t>(k);
            } else {
                std::array<std::int32_t, 4> key{nd[0], nd[1], nd[2], nd[3]};
                std::sort(key.begin(), key.end());
                tuple_of[key].push_back(static_cast<std::int32_t>(k));
            }
        }
        element_constraints.resize(model.filtered.size());
        for (std::size_t i = 0; i < model.filtered.size(); ++i) {
            const std::int32_t* tn = &model.tets[4 * static_cast<std::size_t>(model.filtered[i])];
            for (const auto& en : element::edge_nodes) {
                const auto a = static_cast<std::uint64_t>(std::min(tn[en[0]], tn[en[1]])),
                           b = static_cast<std::uint64_t>(std::max(tn[en[0]], tn[en[1]]));
                if (auto it = edge_of.find((a << 32) | b); it != edge_of.end())
                    element_constraints[i].push_back(it->second);
            }
            std::array<std::int32_t, 4> key{tn[0], tn[1], tn[2], tn[3]};
            std::sort(key.begin(), key.end());
            if (auto it = tuple_of.find(key); it != tuple_of.end())
                element_constraints[i].insert(element_constraints[i].end(), it->second.begin(),
                                              it->second.end());
        }
        phases.projection = true;
        phases.cholmod = !p->dense();
        treatment = std::make_unique<detail::RigidProjection>(std::move(p));
    } else {
        treatment = std::make_unique<detail::FilteredTreatment>();
    }
    return {};
}

std::string Simulation::Impl::finish_setup() {
    // Threads: contiguous block ranges, one force buffer per extra thread.
    loop.threads = scene.threads;
#if STAB_WITH_TBB
    if (loop.threads == 0)
        loop.threads = tbb::this_task_arena::max_concurrency();
#else
    if (loop.threads != 1) {
        stab::log(LogLevel::warning, "stab::runtime: built without TBB, the force loop runs on one thread");
        loop.threads = 1;
    }
#endif
    loop.threads = static_cast<int>(std::max<std::size_t>(
        1, std::min<std::size_t>(static_cast<std::size_t>(loop.threads), blocks.block_count)));
    partition_blocks();
#if STAB_WITH_TBB
    if (loop.threads > 1)
        loop.arena = std::make_unique<tbb::task_arena>(loop.threads);
#endif

    phases.rotation = scene.corotational;
    phases.matrix_free_forces = blocks.block_count > 0;
    phases.filtered_forces = filtered.count > 0;
    phases.external_forces = gravity != Vec3d{0, 0, 0} || !loads.empty();
    phases.damping = scene.damping > 0;
    phases.prescribed_motion = !motion.nodes.empty();
    phases.threads = loop.threads > 1;
    return {};
}

// Contiguous block ranges, one per thread, and a force buffer per extra thread.

}  // namespace stab::runtime
