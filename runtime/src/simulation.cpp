#include "stab/runtime/simulation.hpp"

#include "stab/core/stability.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <new>
#include <string>
#include <thread>
#include <unordered_map>

#include "stab/cache/cache.hpp"
#include "stab/config.hpp"
#include "stab/core/log.hpp"
#include "stab/element/element.hpp"

#include "cut.hpp"
#include "element_store.hpp"
#include "forces.hpp"
#include "projection.hpp"
#include "implicit.hpp"
#include "pcg.hpp"
#include "selective_mass.hpp"
#include "treatment.hpp"

#if STAB_WITH_TBB
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#endif

namespace stab::runtime {

std::string_view step_status_name(StepStatus s) noexcept {
    switch (s) {
        case StepStatus::ok: return "ok";
        case StepStatus::projection_not_converged: return "projection_not_converged";
        case StepStatus::projection_failed: return "projection_failed";
        case StepStatus::non_finite: return "non_finite";
        case StepStatus::energy_blow_up: return "energy_blow_up";
        case StepStatus::cut_failed: return "cut_failed";
    }
    return "unknown";
}

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

bool finite3(const Vec3d& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

}  // namespace

double stability_radius(Integrator integrator, double damping, double dt) noexcept {
    return stab::stability_radius(integrator, damping, dt);
}

struct Simulation::Impl {
    cache::Model model;
    Scene scene;
    Phases phases;
    double dt = 0;
    double radius = 2;
    std::size_t n = 0;

    std::vector<double> x, v, f;
    std::vector<double> mass, inv_mass;
    std::vector<std::uint8_t> fixed;

    // Fixed nodes that move: node, path index (-1: static at base), base position.
    std::vector<Path> paths;
    std::vector<std::int32_t> moving_nodes;
    std::vector<std::int32_t> moving_path;
    std::vector<double> moving_base;
    std::vector<double> moving_target;
    std::vector<double> moving_velocity;      // their velocity in the last step
    std::vector<std::int32_t> fixed_path_of;  // #nodes: index into moving_nodes, or -1

    Vec3d gravity{0, 0, 0};
    std::vector<NodalLoad> loads;

    detail::ElementBlocks blocks;
    detail::FilteredElements filtered;
    detail::Lame lame;
    std::unique_ptr<detail::FilteredTreatment> treatment;
    std::vector<std::vector<std::int32_t>> element_constraints;  // per filtered element (by position in model.filtered)

    int threads = 1;
    std::vector<std::size_t> partition;            // threads + 1 block offsets
    std::vector<std::vector<double>> thread_force; // threads - 1 buffers of #nodes × 3
    std::vector<double> thread_energy;
#if STAB_WITH_TBB
    std::unique_ptr<tbb::task_arena> arena;
#endif

    StepStats last;
    RunStats totals;
    StepStatus failure = StepStatus::ok;
    double time = 0;

    bool forces_valid = false;     // f holds f(x) for the current x (Störmer-Verlet reuses it)
    double elastic = 0;            // elastic energy of the last force pass
    bool energy_reference = false;
    double energy0 = 0;
    double work = 0;

    ErrorCode setup_error = ErrorCode::invalid_model;  // the code of a failed setup()
    std::string setup();
    std::string setup_fixed();
    std::string build_treatment();
    void partition_blocks();

    // Cutting (docs/cutting.md): the cut's own state, built at the first cut, and the
    // scheduled cuts not yet made.
    std::unique_ptr<detail::CutState> cut_state;
    std::vector<CutReport> cut_reports;
    std::size_t next_cut = 0;
    std::size_t next_blade = 1;
    Result<CutReport> cut(const detail::CutSurface& surface) noexcept;
    StepStatus scheduled_cuts() noexcept;
    std::string finish_setup();
    void reset_rotations();
    // kernel(thread, first block, end block, buffer) over the blocks, one contiguous range per
    // thread, into out (zeroed here): thread 0 writes out, the others their own buffer, which
    // are then added into out by node range.
    template <class Kernel>
    void over_blocks(double* out, Kernel&& kernel);
    double internal(double* out, int iterations);  // internal forces into out (zeroed here)
    void stiffness_product(const double* w, double* out);  // out = K_rot w (the last force pass's rotations)
    // Fourth-order integrator: corr ← −(Δt²/12) M⁻¹ K_rot M̃⁻¹ (f + M g) on free nodes (0 when the
    // treatment's solve failed, which marks the step not converged).
    void fourth_order_correction(detail::StepState& state, detail::ProjectionReport& rep);
    std::vector<double> corr, corr_work;             // #nodes × 3, fourth-order integrator
    void damp();                                     // fourth-order: v ← e^(−αΔt/2) v on free nodes
    // Fourth-order: v is a true velocity (at creation, after set_positions/velocities, set_dt, a
    // cut), not yet the scheme's own; the next step starts with start_correction().
    bool start_velocity = true;
    void start_correction();                         // v ← v − (Δt²/6) M⁻¹ K_rot v on free nodes
    void forces();
    void kick(double h);
    // Selective mass scaling (scene.selective_mass): the kick's acceleration solves
    // (M + Λ) a = f + M g on the scaled elements' nodes; one solve per force pass.
    std::unique_ptr<detail::SelectiveMass> selective;
    std::vector<double> sms_acc;           // #nodes × 3: the accelerations of the last solve
    long long force_passes = 0, sms_pass = -1;
    void selective_kick(double h, detail::ProjectionReport& rep);
    // Linearly implicit backward Euler (Integrator::backward_euler): one Newton step a step.
    std::vector<double> be_inv_diag, be_rhs, be_dv, be_work, be_product;
    std::size_t be_diag_cuts = static_cast<std::size_t>(-1);  // cut count the diagonal was made for
    void backward_euler_diagonal();
    void backward_euler_kick(detail::ProjectionReport& rep);
    void prescribe(double t_end);
    void finish_prescribed();
    StepStatus do_step();
};

// ---------------------------------------------------------------------------------------------
// Creation

namespace {

std::string check_cuts(const Scene& s) {
    if (!(s.cut.snap >= 0 && s.cut.snap <= 0.1)) return "cut.snap must be in [0, 0.1], got " + std::to_string(s.cut.snap);
    for (std::size_t k = 0; k < s.cuts.size(); ++k) {
        const CutPlane& p = s.cuts[k].plane;
        if (!std::isfinite(s.cuts[k].time) || (k > 0 && s.cuts[k].time < s.cuts[k - 1].time)) return "cut times must be finite and in increasing order";
        if (!finite3(p.normal) || !std::isfinite(p.offset) || !finite3(p.box_min) || !finite3(p.box_max)) return "cut " + std::to_string(k) + " has non-finite values";
        if (p.normal == Vec3d{0, 0, 0}) return "cut " + std::to_string(k) + " has a zero normal";
    }
    for (std::size_t k = 0; k < s.blade.size(); ++k)
        if (!std::isfinite(s.blade[k].time) || !finite3(s.blade[k].a) || !finite3(s.blade[k].b) ||
            (k > 0 && !(s.blade[k].time > s.blade[k - 1].time)))
            return "blade sample " + std::to_string(k) + ": times must be finite and strictly increasing, points finite";
    return {};
}

std::string check_scene(const Scene& s, std::size_t n) {
    if (!(s.dt >= 0) || !std::isfinite(s.dt)) return "dt must be >= 0 (0: the model's), got " + std::to_string(s.dt);
    if (!(s.damping >= 0) || !std::isfinite(s.damping)) return "damping must be >= 0 1/s";
    if (static_cast<int>(s.integrator) > static_cast<int>(Integrator::backward_euler))
        return "integrator " + std::to_string(static_cast<int>(s.integrator)) + " is not one of the runtime's";
    if (!finite3(s.gravity) || !finite3(s.initial_velocity) || !finite3(s.initial_angular_velocity)) return "gravity and initial velocities must be finite";
    if (s.rotation_iterations < 1 || s.rotation_iterations > 16) return "rotation_iterations must be in 1..16";
    if (!(s.projection.tolerance > 0)) return "projection.tolerance must be > 0";
    if (s.projection.max_iterations < 1) return "projection.max_iterations must be >= 1";
    if (!(s.projection.regularization >= 0) || s.projection.regularization > 1e-2) return "projection.regularization must be in [0, 1e-2]";
    if (!(s.projection.refactor_ratio > 0 && s.projection.refactor_ratio < 1)) return "projection.refactor_ratio must be in (0, 1)";
    if (s.projection.dense_limit < 0) return "projection.dense_limit must be >= 0";
    if (!(s.health.energy_factor > 1) || !(s.health.energy_floor >= 0) || s.health.check_interval < 1) return "health settings out of range";
    if (s.threads < 0) return "threads must be >= 0";
    if (!(s.backward_euler.cg_tolerance > 0) || s.backward_euler.cg_max_iterations < 1)
        return "backward_euler.cg_tolerance must be > 0 and cg_max_iterations >= 1";
    if (!s.selective_mass.elements.empty() && s.integrator != Integrator::symplectic_euler &&
        s.integrator != Integrator::stormer_verlet)
        return "selective mass scaling runs with symplectic Euler or Störmer-Verlet only";
    if (!s.selective_mass.elements.empty() && (!s.cuts.empty() || s.blade.size() >= 2))
        return "selective mass scaling cannot be cut (its added mass is attached to the uncut elements): remove the "
               "scheduled cuts or the blade";
    for (const NodalLoad& l : s.loads)
        if (l.node < 0 || static_cast<std::size_t>(l.node) >= n || !finite3(l.force)) return "a nodal load refers to node " + std::to_string(l.node) + " or is not finite";
    if (auto e = check_cuts(s); !e.empty()) return e;
    for (const FixedSet& fs : s.fixed) {
        for (std::int32_t i : fs.nodes)
            if (fs.selection == Selection::nodes && (i < 0 || static_cast<std::size_t>(i) >= n)) return "a fixed node index " + std::to_string(i) + " is out of range";
        if (!finite3(fs.a) || !finite3(fs.b) || !finite3(fs.path.velocity)) return "a fixed set has non-finite values";
        for (std::size_t k = 0; k < fs.path.keyframes.size(); ++k)
            if (!std::isfinite(fs.path.keyframes[k].time) || !finite3(fs.path.keyframes[k].offset) ||
                (k > 0 && !(fs.path.keyframes[k].time > fs.path.keyframes[k - 1].time)))
                return "keyframe times must be finite and strictly increasing";
    }
    return {};
}

Vec3d path_offset(const Path& p, double t) {
    if (p.keyframes.empty()) return {p.velocity[0] * t, p.velocity[1] * t, p.velocity[2] * t};
    const auto& k = p.keyframes;
    if (t <= k.front().time) {
        if (k.front().time <= 0) return k.front().offset;
        const double w = std::max(t, 0.0) / k.front().time;  // from 0 at t = 0 to the first keyframe
        return {w * k.front().offset[0], w * k.front().offset[1], w * k.front().offset[2]};
    }
    if (t >= k.back().time) return k.back().offset;
    std::size_t i = 1;
    while (k[i].time < t) ++i;
    const double w = (t - k[i - 1].time) / (k[i].time - k[i - 1].time);
    Vec3d o;
    for (int a = 0; a < 3; ++a) o[a] = (1 - w) * k[i - 1].offset[a] + w * k[i].offset[a];
    return o;
}

bool path_moves(const Path& p) {
    if (!p.keyframes.empty()) {
        for (const Keyframe& k : p.keyframes)
            if (k.offset != Vec3d{0, 0, 0}) return true;
        return false;
    }
    return p.velocity != Vec3d{0, 0, 0};
}

}  // namespace

std::string Simulation::Impl::setup_fixed() {
    fixed.assign(n, 0);
    fixed_path_of.assign(n, -1);
    const auto& rest = model.rest_positions;
    std::vector<FixedSet> sets = scene.fixed;
    if (sets.empty() && !model.fixed.empty()) {
        FixedSet mask;
        mask.selection = Selection::model_mask;
        sets.push_back(mask);
    }
    for (std::size_t si = 0; si < sets.size(); ++si) {
        const FixedSet& fs = sets[si];
        const bool moves = path_moves(fs.path);
        if (moves) paths.push_back(fs.path);
        auto take = [&](std::size_t i) {
            if (fixed[i]) return;  // the first set wins
            fixed[i] = 1;
            if (moves) {
                fixed_path_of[i] = static_cast<std::int32_t>(moving_nodes.size());
                moving_nodes.push_back(static_cast<std::int32_t>(i));
                moving_path.push_back(static_cast<std::int32_t>(paths.size() - 1));
                const Vec3d o = path_offset(fs.path, 0);
                for (int a = 0; a < 3; ++a) moving_base.push_back(rest[3 * i + a] - o[a]);
            }
        };
        switch (fs.selection) {
            case Selection::box:
                for (std::size_t i = 0; i < n; ++i) {
                    bool in = true;
                    for (int a = 0; a < 3; ++a) in = in && rest[3 * i + a] >= fs.a[a] && rest[3 * i + a] <= fs.b[a];
                    if (in) take(i);
                }
                break;
            case Selection::half_space:
                for (std::size_t i = 0; i < n; ++i) {
                    double d = 0;
                    for (int a = 0; a < 3; ++a) d += (rest[3 * i + a] - fs.a[a]) * fs.b[a];
                    if (d <= 0) take(i);
                }
                break;
            case Selection::nodes:
                for (std::int32_t i : fs.nodes) take(static_cast<std::size_t>(i));
                break;
            case Selection::model_mask:
                for (std::size_t i = 0; i < model.fixed.size(); ++i)
                    if (model.fixed[i]) take(i);
                break;
        }
    }
    moving_target.assign(moving_base.size(), 0);
    return {};
}

std::string Simulation::Impl::setup() {
    n = model.node_count();
    const std::size_t t = model.tet_count();
    if (auto e = setup_fixed(); !e.empty()) return e;

    mass = model.node_mass;
    inv_mass.resize(n);
    for (std::size_t i = 0; i < n; ++i) inv_mass[i] = fixed[i] ? 0.0 : 1.0 / mass[i];
    x = model.rest_positions;
    v.assign(3 * n, 0.0);
    f.assign(3 * n, 0.0);

    // Initial velocity: uniform plus a rigid rotation about the centre of mass.
    Vec3d com{0, 0, 0};
    double total = 0;
    for (std::size_t i = 0; i < n; ++i) {
        total += mass[i];
        for (int a = 0; a < 3; ++a) com[a] += mass[i] * x[3 * i + a];
    }
    for (double& c : com) c /= total;
    const Vec3d& w = scene.initial_angular_velocity;
    for (std::size_t i = 0; i < n; ++i) {
        if (fixed[i]) continue;
        const double r0 = x[3 * i] - com[0], r1 = x[3 * i + 1] - com[1], r2 = x[3 * i + 2] - com[2];
        v[3 * i] = scene.initial_velocity[0] + w[1] * r2 - w[2] * r1;
        v[3 * i + 1] = scene.initial_velocity[1] + w[2] * r0 - w[0] * r2;
        v[3 * i + 2] = scene.initial_velocity[2] + w[0] * r1 - w[1] * r0;
    }

    gravity = scene.gravity;
    loads = scene.loads;
    const Material& mat = model.info.material;
    lame.mu = mat.young_modulus / (2 * (1 + mat.poisson_ratio));
    lame.lambda = mat.young_modulus * mat.poisson_ratio / ((1 + mat.poisson_ratio) * (1 - 2 * mat.poisson_ratio));
    if (!(lame.mu > 0) || !std::isfinite(lame.lambda)) return "the model's material (E, ν) is invalid";

    // Elements: filtered ones scalar from K'e, the others in SIMD blocks.
    std::vector<std::uint8_t> is_filtered(t, 0);
    for (std::int32_t e : model.filtered) is_filtered[static_cast<std::size_t>(e)] = 1;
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
        if (is_filtered[e]) continue;
        if (!detail::fill_lane(blocks, slot, model, e)) return "element " + std::to_string(e) + " has a non-positive rest volume";
        ++slot;
    }
    for (std::size_t b = 0; b < blocks.block_count; ++b)
        for (std::size_t l = 0; l < detail::lanes; ++l) blocks.quat[b * 4 * detail::lanes + l] = 1.0;

    filtered.count = model.filtered.size();
    filtered.nodes.resize(4 * filtered.count);
    filtered.grad.resize(9 * filtered.count);
    filtered.rest.resize(12 * filtered.count);
    filtered.stiffness = model.filtered_stiffness;
    filtered.quat.assign(4 * filtered.count, 0.0);
    filtered.rotation.assign(9 * filtered.count, 0.0);
    for (std::size_t i = 0; i < filtered.count; ++i) {
        detail::fill_filtered(filtered, i, model, static_cast<std::size_t>(model.filtered[i]));
        filtered.quat[4 * i] = 1.0;
        filtered.rotation[9 * i] = filtered.rotation[9 * i + 4] = filtered.rotation[9 * i + 8] = 1.0;
    }

    if (auto e = build_treatment(); !e.empty()) return e;
    if (!scene.selective_mass.elements.empty()) {
        if (filtered.count > 0 &&
            detail::effective_treatment(scene.filtered_treatment, model.info.treatment) != FilteredTreatmentKind::none) {
            setup_error = ErrorCode::invalid_scene;
            return "selective mass scaling needs a model without filtered elements (or the treatment none): it replaces "
                   "the filter";
        }
        std::string err;
        selective = detail::SelectiveMass::create(model, scene.selective_mass, mass, inv_mass, err);
        if (!selective) {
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
    const Material& mat = model.info.material;
    // The treatment of the removed stiffness.
    const detail::TreatmentChoice choice = detail::effective_treatment(scene.filtered_treatment, model.info.treatment);
    if (choice == FilteredTreatmentKind::implicit && filtered.count > 0) {
        if (scene.integrator == Integrator::backward_euler) {
            setup_error = ErrorCode::invalid_scene;
            return "implicit treatment: backward Euler already integrates every element implicitly; run the unfiltered "
                   "model, or a filtered one with the treatment none";
        }
        if (scene.integrator == Integrator::fourth_order && scene.implicit.scheme == ImplicitScheme::backward) {
            setup_error = ErrorCode::invalid_scene;
            return "implicit treatment: the fourth-order integrator needs the midpoint or trapezoidal scheme (backward "
                   "drops the last step's velocity, which the fourth-order step is built on)";
        }
        // The forces use the full Ke (ΔKe = Ke − K'e is added back implicitly after the kick).
        std::vector<double> removed(144 * filtered.count);
        for (std::size_t i = 0; i < filtered.count; ++i) {
            const element::Mat12 k = element::stiffness(detail::rest_corners(model, static_cast<std::size_t>(model.filtered[i])), mat);
            for (int r = 0; r < 12; ++r)
                for (int col = 0; col < 12; ++col) {
                    const std::size_t q = 144 * i + static_cast<std::size_t>(12 * r + col);
                    removed[q] = k(r, col) - model.filtered_stiffness[q];
                    filtered.stiffness[q] = k(r, col);
                }
        }
        std::string err;
        auto imp = detail::ImplicitRemovedStiffness::create(filtered, std::move(removed), mass, inv_mass, scene.implicit,
                                                            radius, err);
        if (!imp) {
            setup_error = ErrorCode::solver;
            return err;
        }
        phases.implicit = true;
        phases.cholmod = imp->uses_cholmod();
        treatment = std::move(imp);
        return {};
    }
    const std::size_t constraints = model.edge_rest.size() + model.height_rest.size() + model.volume_rest.size() +
                                    model.modal_element.size();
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
                const auto a = static_cast<std::uint64_t>(std::min(nd[0], nd[1])), b = static_cast<std::uint64_t>(std::max(nd[0], nd[1]));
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
                const auto a = static_cast<std::uint64_t>(std::min(tn[en[0]], tn[en[1]])), b = static_cast<std::uint64_t>(std::max(tn[en[0]], tn[en[1]]));
                if (auto it = edge_of.find((a << 32) | b); it != edge_of.end()) element_constraints[i].push_back(it->second);
            }
            std::array<std::int32_t, 4> key{tn[0], tn[1], tn[2], tn[3]};
            std::sort(key.begin(), key.end());
            if (auto it = tuple_of.find(key); it != tuple_of.end())
                element_constraints[i].insert(element_constraints[i].end(), it->second.begin(), it->second.end());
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
    threads = scene.threads;
#if STAB_WITH_TBB
    if (threads == 0) threads = tbb::this_task_arena::max_concurrency();
#else
    if (threads != 1) {
        stab::log(LogLevel::warning, "stab::runtime: built without TBB, the force loop runs on one thread");
        threads = 1;
    }
#endif
    threads = static_cast<int>(std::max<std::size_t>(1, std::min<std::size_t>(static_cast<std::size_t>(threads), blocks.block_count)));
    partition_blocks();
#if STAB_WITH_TBB
    if (threads > 1) arena = std::make_unique<tbb::task_arena>(threads);
#endif

    phases.rotation = scene.corotational;
    phases.matrix_free_forces = blocks.block_count > 0;
    phases.filtered_forces = filtered.count > 0;
    phases.external_forces = gravity != Vec3d{0, 0, 0} || !loads.empty();
    phases.damping = scene.damping > 0;
    phases.prescribed_motion = !moving_nodes.empty();
    phases.threads = threads > 1;
    return {};
}

// Contiguous block ranges, one per thread, and a force buffer per extra thread.
void Simulation::Impl::partition_blocks() {
    partition.resize(static_cast<std::size_t>(threads) + 1);
    for (int i = 0; i <= threads; ++i) partition[static_cast<std::size_t>(i)] = blocks.block_count * static_cast<std::size_t>(i) / static_cast<std::size_t>(threads);
    thread_force.assign(static_cast<std::size_t>(threads - 1), std::vector<double>(3 * n, 0.0));
    thread_energy.assign(static_cast<std::size_t>(threads), 0.0);
}

void Simulation::Impl::reset_rotations() {
    if (!scene.corotational) return;
    for (std::size_t b = 0; b < blocks.block_count; ++b)
        for (std::size_t i = 0; i < 4; ++i)
            for (std::size_t l = 0; l < detail::lanes; ++l) blocks.quat[(b * 4 + i) * detail::lanes + l] = i == 0 ? 1.0 : 0.0;
    for (std::size_t e = 0; e < filtered.count; ++e)
        for (std::size_t i = 0; i < 4; ++i) filtered.quat[4 * e + i] = i == 0 ? 1.0 : 0.0;
    detail::block_rotations(blocks, x.data(), 40);
    detail::filtered_rotations(filtered, x.data(), 40);
}

template <class Kernel>
void Simulation::Impl::over_blocks(double* out, Kernel&& kernel) {
    if (threads == 1) {
        std::fill_n(out, 3 * n, 0.0);
        kernel(std::size_t{0}, std::size_t{0}, blocks.block_count, out);
        return;
    }
#if STAB_WITH_TBB
    arena->execute([&] {
        tbb::parallel_for(0, threads, [&](int i) {
            double* buf = i == 0 ? out : thread_force[static_cast<std::size_t>(i - 1)].data();
            std::fill_n(buf, 3 * n, 0.0);
            const auto k = static_cast<std::size_t>(i);
            kernel(k, partition[k], partition[k + 1], buf);
        }, tbb::static_partitioner());
        // Reduce the buffers into out, in node ranges.
        const std::size_t len = 3 * n;
        tbb::parallel_for(0, threads, [&](int i) {
            const std::size_t b = len * static_cast<std::size_t>(i) / static_cast<std::size_t>(threads);
            const std::size_t e = len * static_cast<std::size_t>(i + 1) / static_cast<std::size_t>(threads);
            for (const auto& buf : thread_force)
                for (std::size_t j = b; j < e; ++j) out[j] += buf[j];
        }, tbb::static_partitioner());
    });
#endif
}

double Simulation::Impl::internal(double* out, int iterations) {
    const bool corot = scene.corotational;
    over_blocks(out, [&](std::size_t k, std::size_t begin, std::size_t end, double* buf) {
        thread_energy[k] = detail::block_forces(blocks, begin, end, x.data(), buf, lame, corot, iterations);
    });
    double e = 0;
    for (double te : thread_energy) e += te;
    return e + detail::filtered_forces(filtered, x.data(), out, corot, iterations);
}

void Simulation::Impl::forces() {
    elastic = internal(f.data(), scene.rotation_iterations);
    ++force_passes;
    for (const NodalLoad& l : loads)
        for (int a = 0; a < 3; ++a) f[3 * static_cast<std::size_t>(l.node) + a] += l.force[a];
    forces_valid = true;
}

void Simulation::Impl::stiffness_product(const double* w, double* out) {
    const bool corot = scene.corotational;
    over_blocks(out, [&](std::size_t, std::size_t begin, std::size_t end, double* buf) {
        detail::block_product(blocks, begin, end, w, buf, lame, corot);
    });
    detail::filtered_product(filtered, w, out, corot);
}

// The modified-equation correction of central differences: the exact step of ü = −Au + b
// satisfies δ²u = Δt² ü + (Δt⁴/12) u⁽⁴⁾ + O(Δt⁶) with u⁽⁴⁾ = −A ü, so kicking with
// â = ü − (Δt²/12) A ü makes the scheme fourth order (docs/accuracy.md). With the implicit
// treatment the kick's mass is M̃ = M + σΔt²ΔK_rot, so ü is M̃⁻¹r and the correction force
// −(Δt²/12) K M̃⁻¹ r: then the step reads M̃ δ²u = Δt²(r − (Δt²/12) K M̃⁻¹ r), symmetric in
// M̃^(-1/2) K M̃^(-1/2) and stable while λmax(M̃⁻¹K) Δt² ≤ 12.
void Simulation::Impl::fourth_order_correction(detail::StepState& state, detail::ProjectionReport& rep) {
    corr.resize(3 * n);
    corr_work.resize(3 * n);
    for (std::size_t i = 0; i < n; ++i) {
        const double w = inv_mass[i];
        for (int a = 0; a < 3; ++a) corr_work[3 * i + a] = w == 0 ? 0.0 : w * f[3 * i + a] + gravity[a];
    }
    if (!treatment->solve_added_mass(state, corr_work, rep)) {
        rep.converged = false;
        std::fill(corr.begin(), corr.end(), 0.0);
        return;
    }
    stiffness_product(corr_work.data(), corr.data());
    const double c = -dt * dt / 12.0;
    for (std::size_t i = 0; i < n; ++i) {
        const double w = inv_mass[i];
        for (int a = 0; a < 3; ++a) corr[3 * i + a] *= c * w;
    }
}

// The scheme's positions satisfy M̃ δ²x = Δt²(…) from x₀ and x₁, so x₁ must be right to O(Δt⁵):
// x₁ = x₀ + Δt v₀ + ½Δt² â₀ + (Δt³/6) ȧ₀ with ȧ₀ = −M⁻¹K v₀ (the ½Δt²â₀ term already holds the
// Δt⁴ one). Without the Δt³ term the start alone makes the run second order. The stored velocity
// after a step is the scheme's (vₙ₋½ + ½Δt âₙ), which the next step continues exactly.
void Simulation::Impl::start_correction() {
    corr_work.resize(3 * n);
    stiffness_product(v.data(), corr_work.data());
    const double c = -dt * dt / 6.0;
    for (std::size_t i = 0; i < n; ++i) {
        const double w = inv_mass[i];
        if (w == 0) continue;
        for (int a = 0; a < 3; ++a) v[3 * i + a] += c * w * corr_work[3 * i + a];
    }
}

void Simulation::Impl::damp() {
    const double d = std::exp(-0.5 * dt * scene.damping);
    for (std::size_t i = 0; i < n; ++i)
        if (inv_mass[i] != 0)
            for (int a = 0; a < 3; ++a) v[3 * i + a] *= d;
}

// v ← v + h (M⁻¹f + g − α v) on free nodes; the fourth-order integrator adds its correction and
// leaves damping to damp().
void Simulation::Impl::kick(double h) {
    const bool fourth = scene.integrator == Integrator::fourth_order;
    if (fourth) {
        for (std::size_t i = 0; i < n; ++i) {
            const double w = inv_mass[i];
            if (w == 0) continue;
            for (int a = 0; a < 3; ++a) v[3 * i + a] += h * (w * f[3 * i + a] + gravity[a] + corr[3 * i + a]);
        }
        return;
    }
    const double keep = 1.0 - h * scene.damping;
    const double g0 = h * gravity[0], g1 = h * gravity[1], g2 = h * gravity[2];
    // (Selective mass scaling adds its correction after this loop: selective_kick.)
    for (std::size_t i = 0; i < n; ++i) {
        const double w = inv_mass[i];
        if (w == 0) continue;
        const double hw = h * w;
        v[3 * i] = keep * v[3 * i] + hw * f[3 * i] + g0;
        v[3 * i + 1] = keep * v[3 * i + 1] + hw * f[3 * i + 1] + g1;
        v[3 * i + 2] = keep * v[3 * i + 2] + hw * f[3 * i + 2] + g2;
    }
}

// kick() added h (M⁻¹f + g); on the nodes that selective mass scaling couples, the kick is
// h a with (M + Λ) a = f + M g instead. Störmer–Verlet's two half kicks around one force pass
// share one solve.
void Simulation::Impl::selective_kick(double h, detail::ProjectionReport& rep) {
    if (!selective) return;
    if (sms_pass != force_passes) {
        sms_acc.resize(3 * n);
        for (std::size_t i = 0; i < n; ++i) {
            const double w = inv_mass[i];
            for (int a = 0; a < 3; ++a) sms_acc[3 * i + a] = w == 0 ? 0.0 : w * f[3 * i + a] + gravity[a];
        }
        int iterations = 0;
        if (!selective->solve(sms_acc, iterations)) rep.converged = false;
        rep.iterations += iterations;
        sms_pass = force_passes;
    }
    for (std::size_t i = 0; i < n; ++i) {
        const double w = inv_mass[i];
        if (w == 0) continue;
        for (int a = 0; a < 3; ++a) v[3 * i + a] += h * (sms_acc[3 * i + a] - (w * f[3 * i + a] + gravity[a]));
    }
}

// Backward Euler's Jacobi preconditioner: (1 + αΔt) mᵢ + Δt² kᵢ per free node, with kᵢ a third
// of the trace of node i's diagonal 3×3 block of K. The trace does not change under rotation
// (tr R B Rᵀ = tr B), so the rest-frame value serves every step; it is remade after a cut or
// a change of Δt.
void Simulation::Impl::backward_euler_diagonal() {
    std::vector<double> k(n, 0.0);
    std::vector<std::int64_t> slot(model.tet_count(), -1);
    for (std::size_t i = 0; i < model.filtered.size(); ++i) slot[static_cast<std::size_t>(model.filtered[i])] = static_cast<std::int64_t>(i);
    const Material& mat = model.info.material;
    for (std::size_t e = 0; e < model.tet_count(); ++e) {
        element::Mat12 ke;
        if (slot[e] >= 0) {
            for (int r = 0; r < 12; ++r)
                for (int c = 0; c < 12; ++c) ke(r, c) = filtered.stiffness[144 * static_cast<std::size_t>(slot[e]) + static_cast<std::size_t>(12 * r + c)];
        } else {
            ke = element::stiffness(detail::rest_corners(model, e), mat);
        }
        for (int j = 0; j < 4; ++j)
            k[static_cast<std::size_t>(model.tets[4 * e + static_cast<std::size_t>(j)])] +=
                (ke(3 * j, 3 * j) + ke(3 * j + 1, 3 * j + 1) + ke(3 * j + 2, 3 * j + 2)) / 3.0;
    }
    const double s1 = 1.0 + dt * scene.damping, h2 = dt * dt;
    be_inv_diag.assign(3 * n, 0.0);
    for (std::size_t i = 0; i < n; ++i)
        if (inv_mass[i] != 0)
            for (int a = 0; a < 3; ++a) be_inv_diag[3 * i + a] = 1.0 / (s1 * mass[i] + h2 * k[i]);
    be_dv.assign(3 * n, 0.0);
    be_diag_cuts = cut_reports.size();
}

// One Newton step of implicit Euler, M(v⁺ − v) = Δt (f(x⁺) − αMv⁺ + Mg), x⁺ = x + Δt v⁺, with
// f(x⁺) ≈ f(x) − Δt K_rot v⁺ on the tangent of the force pass just made (its rotations held):
//     (M(1 + αΔt) + Δt²K_rot) Δv = Δt (f − Δt K_rot v − αMv + Mg),   v⁺ = v + Δv.
// Moving supports already carry their prescribed velocity in v; Δv is 0 on every fixed node.
void Simulation::Impl::backward_euler_kick(detail::ProjectionReport& rep) {
    if (be_diag_cuts != cut_reports.size() || be_inv_diag.size() != 3 * n) backward_euler_diagonal();
    const double h = dt, s1 = 1.0 + h * scene.damping, h2 = h * h;
    be_rhs.resize(3 * n);
    be_product.resize(3 * n);
    stiffness_product(v.data(), be_product.data());
    for (std::size_t i = 0; i < n; ++i)
        for (int a = 0; a < 3; ++a) {
            const std::size_t j = 3 * i + static_cast<std::size_t>(a);
            if (inv_mass[i] == 0) {
                be_rhs[j] = 0;
                be_dv[j] = 0;
                continue;
            }
            be_rhs[j] = h * (f[j] - h * be_product[j] - scene.damping * mass[i] * v[j] + mass[i] * gravity[a]);
        }
    const auto apply = [&](const double* p, double* q) {
        stiffness_product(p, q);
        for (std::size_t i = 0; i < n; ++i)
            for (std::size_t a = 0; a < 3; ++a) q[3 * i + a] = s1 * mass[i] * p[3 * i + a] + h2 * q[3 * i + a];
    };
    const detail::PcgResult r = detail::pcg(apply, be_inv_diag, be_rhs, be_dv, scene.backward_euler.cg_tolerance,
                                            scene.backward_euler.cg_max_iterations, be_work);
    rep.iterations += r.iterations;
    if (!r.converged) rep.converged = false;
    for (std::size_t j = 0; j < 3 * n; ++j) v[j] += be_dv[j];
}

// Moving fixed nodes get the velocity that takes them to their path's position at t_end.
void Simulation::Impl::prescribe(double t_end) {
    const double inv_dt = 1.0 / dt;
    for (std::size_t k = 0; k < moving_nodes.size(); ++k) {
        const auto i = static_cast<std::size_t>(moving_nodes[k]);
        Vec3d o{0, 0, 0};
        if (moving_path[k] >= 0) o = path_offset(paths[static_cast<std::size_t>(moving_path[k])], t_end);
        for (int a = 0; a < 3; ++a) {
            moving_target[3 * k + a] = moving_base[3 * k + a] + o[a];
            v[3 * i + a] = (moving_target[3 * k + a] - x[3 * i + a]) * inv_dt;
        }
    }
}

void Simulation::Impl::finish_prescribed() {
    for (std::size_t k = 0; k < moving_nodes.size(); ++k) {
        const auto i = static_cast<std::size_t>(moving_nodes[k]);
        for (int a = 0; a < 3; ++a) x[3 * i + a] = moving_target[3 * k + a];
    }
}

StepStatus Simulation::Impl::do_step() {
    const auto t0 = Clock::now();
    StepStats st;
    detail::ProjectionReport rep;
    detail::StepState state{x, v, mass, inv_mass, &filtered, dt};
    const bool fourth = scene.integrator == Integrator::fourth_order;
    const bool verlet = scene.integrator == Integrator::stormer_verlet || fourth;
    const bool backward = scene.integrator == Integrator::backward_euler;

    auto tp = Clock::now();
    treatment->before_kick(state);
    st.times.treatment += seconds_since(tp);

    tp = Clock::now();
    if (!verlet || !forces_valid) {
        forces();
        if (fourth) fourth_order_correction(state, rep);
    }
    st.times.forces += seconds_since(tp);
    const double elastic_n = elastic;

    tp = Clock::now();
    if (fourth) {
        damp();
        if (start_velocity) start_correction();
        start_velocity = false;
    }
    if (backward) {
        if (!moving_nodes.empty()) prescribe(time + dt);
        backward_euler_kick(rep);
    } else {
        kick(verlet ? 0.5 * dt : dt);
        selective_kick(verlet ? 0.5 * dt : dt, rep);
        if (!moving_nodes.empty()) prescribe(time + dt);
    }
    st.times.integrate += seconds_since(tp);

    tp = Clock::now();
    treatment->after_kick(state, rep);
    st.times.treatment += seconds_since(tp);

    tp = Clock::now();
    for (std::size_t j = 0; j < 3 * n; ++j) x[j] += dt * v[j];
    if (!moving_nodes.empty()) finish_prescribed();
    st.times.integrate += seconds_since(tp);

    tp = Clock::now();
    treatment->after_drift(state, rep);
    st.times.treatment += seconds_since(tp);

    if (verlet) {
        tp = Clock::now();
        forces();
        if (fourth) fourth_order_correction(state, rep);
        st.times.forces += seconds_since(tp);
        tp = Clock::now();
        kick(0.5 * dt);
        selective_kick(0.5 * dt, rep);
        if (fourth) damp();
        st.times.integrate += seconds_since(tp);
    } else {
        forces_valid = false;
    }
    time += dt;

    // Health: finiteness every step, the energy bound every check_interval steps.
    tp = Clock::now();
    double ke = 0, nan_probe = 0;
    Vec3d momentum{0, 0, 0};
    for (std::size_t i = 0; i < n; ++i) {
        const double m = inv_mass[i] > 0 ? mass[i] : 0.0;
        const double v0 = v[3 * i], v1 = v[3 * i + 1], v2 = v[3 * i + 2];
        ke += m * (v0 * v0 + v1 * v1 + v2 * v2);
        momentum[0] += m * v0;
        momentum[1] += m * v1;
        momentum[2] += m * v2;
        nan_probe += 0.0 * (x[3 * i] + x[3 * i + 1] + x[3 * i + 2]);
    }
    ke *= 0.5;
    const double ke_added = treatment->added_kinetic_energy(v, dt) + (selective ? selective->added_kinetic_energy(v) : 0.0);
    double power = std::abs(gravity[0] * momentum[0] + gravity[1] * momentum[1] + gravity[2] * momentum[2]);
    for (const NodalLoad& l : loads) {
        const auto i = 3 * static_cast<std::size_t>(l.node);
        power += std::abs(l.force[0] * v[i] + l.force[1] * v[i + 1] + l.force[2] * v[i + 2]);
    }
    // Supports: their force times their velocity, this step's and the last one's (with
    // symplectic Euler the force a support's move causes shows only at the next force pass).
    moving_velocity.resize(3 * moving_nodes.size(), 0.0);
    for (std::size_t k = 0; k < moving_nodes.size(); ++k) {
        const auto i = 3 * static_cast<std::size_t>(moving_nodes[k]);
        double* vp = &moving_velocity[3 * k];
        power += std::abs(f[i] * v[i] + f[i + 1] * v[i + 1] + f[i + 2] * v[i + 2]) +
                 std::abs(f[i] * vp[0] + f[i + 1] * vp[1] + f[i + 2] * vp[2]);
        for (int a = 0; a < 3; ++a) vp[a] = v[i + static_cast<std::size_t>(a)];
    }
    work += dt * power;
    if (!energy_reference) {
        energy0 = ke + ke_added + elastic_n;
        energy_reference = true;
    }
    st.kinetic_energy = ke;
    st.added_kinetic_energy = ke_added;
    st.elastic_energy = elastic_n;
    st.energy_bound = scene.health.energy_factor * (energy0 + work) + scene.health.energy_floor;
    st.projection_iterations = rep.iterations;
    st.projection_factorizations = rep.factorizations;
    st.projection_converged = rep.converged;
    st.max_violation = rep.max_violation;

    StepStatus status = StepStatus::ok;
    if (!std::isfinite(ke + ke_added + nan_probe + elastic_n)) status = StepStatus::non_finite;
    else if (rep.failed) status = StepStatus::projection_failed;
    else if ((totals.steps + 1) % scene.health.check_interval == 0 && ke + ke_added + elastic_n > st.energy_bound)
        status = StepStatus::energy_blow_up;
    else if (!rep.converged) status = StepStatus::projection_not_converged;
    st.times.health = seconds_since(tp);
    st.status = status;
    st.times.total = seconds_since(t0);

    last = st;
    ++totals.steps;
    totals.projection_iterations += rep.iterations;
    totals.projection_factorizations += rep.factorizations;
    if (!rep.converged) ++totals.projection_not_converged;
    totals.max_violation = std::max(totals.max_violation, rep.max_violation);
    totals.times.forces += st.times.forces;
    totals.times.integrate += st.times.integrate;
    totals.times.treatment += st.times.treatment;
    totals.times.health += st.times.health;
    totals.times.total += st.times.total;
    if (is_failure(status)) {
        failure = status;
        stab::log(LogLevel::warning, "stab::runtime: step " + std::to_string(totals.steps) + " at t = " +
                                         std::to_string(time) + " s: " + std::string(step_status_name(status)));
    }
    return status;
}

// ---------------------------------------------------------------------------------------------
// Cutting (docs/cutting.md; the work is in cut.cpp)

Result<CutReport> Simulation::Impl::cut(const detail::CutSurface& surface) noexcept {
    if (selective)
        return Error{ErrorCode::invalid_scene, "cut: a simulation with selective mass scaling cannot be cut (its "
                                               "added mass is attached to the uncut elements)"};
    try {
        if (!cut_state) cut_state = std::make_unique<detail::CutState>(model, blocks);
        // The clamp limit the model was filtered against, certified at this Δt.
        double limit = (model.info.safety * radius / dt) * (model.info.safety * radius / dt);
        if (model.info.omega2_limit > 0) limit = std::min(limit, model.info.omega2_limit);
        CutReport r;
        detail::SimulationState state{model, x, v, f, mass, inv_mass, fixed, fixed_path_of, moving_nodes, moving_path,
                                      moving_base, moving_target, moving_velocity, blocks, filtered};
        const double* inv_mass_before = inv_mass.data();
        bool rebuild = detail::apply_cut(*cut_state, state, surface, scene.cut, limit, r);
        n = model.node_count();
        const auto t0 = Clock::now();
        // The treatment keeps views of the masses: rebuild it when they moved, too, and the
        // implicit one, which factorises M + Δt²ΔK with the masses the cut changed.
        if (rebuild || inv_mass.data() != inv_mass_before || phases.implicit) {
            if (auto e = build_treatment(); !e.empty()) {
                failure = StepStatus::cut_failed;
                return Error{ErrorCode::solver, "cut: " + e};
            }
            r.treatment_rebuilt = true;
        }
        partition_blocks();
        phases.matrix_free_forces = blocks.block_count > 0;
        phases.filtered_forces = filtered.count > 0;
        phases.prescribed_motion = !moving_nodes.empty();
        r.constraints = model.edge_rest.size() + model.height_rest.size() + model.volume_rest.size();
        r.seconds_treatment = seconds_since(t0);
        forces_valid = false;
        start_velocity = true;
        energy_reference = false;  // masses and elastic energy changed: restart the health reference
        work = 0;
        cut_reports.push_back(r);
        return r;
    } catch (const std::bad_alloc&) {
        failure = StepStatus::cut_failed;
        return Error{ErrorCode::out_of_memory, "out of memory while cutting"};
    } catch (const std::exception& e) {
        failure = StepStatus::cut_failed;
        return Error{ErrorCode::invalid_model, std::string("cut: ") + e.what()};
    }
}

namespace {
detail::CutSurface plane_surface(const CutPlane& p) {
    detail::CutSurface s;
    s.kind = p.bounded ? detail::CutSurface::Kind::bounded_plane : detail::CutSurface::Kind::plane;
    s.normal = p.normal;
    s.offset = p.offset;
    s.box_min = p.box_min;
    s.box_max = p.box_max;
    return s;
}
// False for a degenerate triangle (zero or non-finite area).
bool triangle_surface(const CutTriangle& t, detail::CutSurface& s) {
    s.kind = detail::CutSurface::Kind::triangle;
    s.triangle = {t.a, t.b, t.c};
    const Vec3d u{t.b[0] - t.a[0], t.b[1] - t.a[1], t.b[2] - t.a[2]}, w{t.c[0] - t.a[0], t.c[1] - t.a[1], t.c[2] - t.a[2]};
    s.normal = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    const double area2 = s.normal[0] * s.normal[0] + s.normal[1] * s.normal[1] + s.normal[2] * s.normal[2];
    const double scale = u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    return std::isfinite(area2) && area2 > 1e-24 * scale * scale;
}
}  // namespace

// Cuts due before the middle of the coming step.
StepStatus Simulation::Impl::scheduled_cuts() noexcept {
    const double due = time + 0.5 * dt;
    auto fail = [&](const Error& e) {
        stab::log(LogLevel::error, "stab::runtime: scheduled cut at t = " + std::to_string(time) + " s failed: " + e.message);
        failure = StepStatus::cut_failed;
        return failure;
    };
    for (; next_cut < scene.cuts.size() && scene.cuts[next_cut].time <= due; ++next_cut)
        if (auto r = cut(plane_surface(scene.cuts[next_cut].plane)); !r.ok()) return fail(r.error());
    for (; next_blade < scene.blade.size() && scene.blade[next_blade].time <= due; ++next_blade) {
        const BladeSample& p = scene.blade[next_blade - 1];
        const BladeSample& q = scene.blade[next_blade];
        for (const CutTriangle& t : {CutTriangle{p.a, p.b, q.b}, CutTriangle{p.a, q.b, q.a}}) {
            detail::CutSurface s;
            if (!triangle_surface(t, s)) continue;  // the blade did not sweep there
            if (auto r = cut(s); !r.ok()) return fail(r.error());
        }
    }
    return StepStatus::ok;
}

Result<CutReport> Simulation::cut(const CutPlane& plane) noexcept {
    if (is_failure(m_impl->failure)) return Error{ErrorCode::invalid_scene, "the simulation has failed; no cut"};
    if (!finite3(plane.normal) || !std::isfinite(plane.offset) || plane.normal == Vec3d{0, 0, 0})
        return Error{ErrorCode::invalid_scene, "cut: the plane needs a finite, non-zero normal and a finite offset"};
    return m_impl->cut(plane_surface(plane));
}

Result<CutReport> Simulation::cut(const CutTriangle& triangle) noexcept {
    if (is_failure(m_impl->failure)) return Error{ErrorCode::invalid_scene, "the simulation has failed; no cut"};
    detail::CutSurface s;
    if (!finite3(triangle.a) || !finite3(triangle.b) || !finite3(triangle.c) || !triangle_surface(triangle, s))
        return Error{ErrorCode::invalid_scene, "cut: the blade triangle is degenerate or not finite"};
    return m_impl->cut(s);
}

std::span<const CutReport> Simulation::cut_reports() const noexcept { return m_impl->cut_reports; }

StepStatus Simulation::make_due_cuts() noexcept {
    if (is_failure(m_impl->failure)) return m_impl->failure;
    return m_impl->scheduled_cuts();
}

Result<double> Simulation::set_dt(double dt) noexcept {
    Impl& s = *m_impl;
    if (!(dt > 0) || !std::isfinite(dt)) return Error{ErrorCode::invalid_scene, "set_dt: dt must be positive"};
    double bound = 0;
    for (std::size_t b = 0; b < s.blocks.block_count * detail::lanes; ++b)
        if (s.blocks.element[b] >= 0) bound = std::max(bound, s.model.omega2[static_cast<std::size_t>(s.blocks.element[b])]);
    if (!s.model.filtered.empty()) bound = std::max(bound, s.model.info.omega2_limit);
    const double radius = runtime::stability_radius(s.scene.integrator, s.scene.damping, dt);
    if (!(std::sqrt(bound) * dt <= radius) && !s.scene.force_dt)
        return Error{ErrorCode::unstable_step, "set_dt: Δt = " + std::to_string(dt) + " s breaks the certificate (largest stable: " +
                                                   std::to_string(radius / std::sqrt(bound)) + " s)"};
    s.dt = dt;
    s.radius = radius;
    s.be_inv_diag.clear();  // backward Euler's preconditioner depends on Δt
    s.forces_valid = false;
    s.start_velocity = true;
    return dt;
}

// ---------------------------------------------------------------------------------------------
// Public API

Simulation::Simulation(std::unique_ptr<Impl> impl) noexcept : m_impl(std::move(impl)) {}
Simulation::Simulation(Simulation&&) noexcept = default;
Simulation& Simulation::operator=(Simulation&&) noexcept = default;
Simulation::~Simulation() = default;

Result<Simulation> Simulation::create(cache::Model model, const Scene& scene) noexcept {
    try {
        if (auto p = stab::check_model(model)) return Error{ErrorCode::invalid_model, "model: " + describe(*p)};
        if (auto e = check_scene(scene, model.node_count()); !e.empty()) return Error{ErrorCode::invalid_scene, "scene: " + e};
        auto impl = std::make_unique<Impl>();
        impl->scene = scene;
        impl->dt = scene.dt > 0 ? scene.dt : model.info.dt;
        if (!(impl->dt > 0) || !std::isfinite(impl->dt))
            return Error{ErrorCode::invalid_scene, "scene: dt is 0 and the model records no baked dt"};
        impl->radius = runtime::stability_radius(scene.integrator, scene.damping, impl->dt);

        // Certificate: λmax(M⁻¹K') ≤ max over elements of their (filtered) bound; with the
        // certified selection, the bake's Lanczos estimate of λmax(M⁻¹K'), which holds for the
        // baked fixed nodes (a scene may fix more). Every treatment is stable under it (the
        // implicit schemes: docs/accuracy.md).
        double bound = 0;
        if (model.info.selection == FilterSelection::certified) {
            bound = model.info.certified_lambda;
        } else {
            std::vector<std::uint8_t> is_filtered(model.tet_count(), 0);
            for (std::int32_t e : model.filtered) is_filtered[static_cast<std::size_t>(e)] = 1;
            for (std::size_t e = 0; e < model.tet_count(); ++e)
                if (!is_filtered[e]) bound = std::max(bound, model.omega2[e]);
            if (!model.filtered.empty()) bound = std::max(bound, model.info.omega2_limit);
        }
        const double need = std::sqrt(bound) * impl->dt;
        if (!(need <= impl->radius)) {
            const std::string msg = "Δt = " + std::to_string(impl->dt) + " s gives ω_max Δt = " + std::to_string(need) +
                                    " above the stability radius " + std::to_string(impl->radius) +
                                    " of the integrator with this damping (largest stable Δt by the model's certificate: " +
                                    std::to_string(impl->radius / std::sqrt(bound)) + " s)";
            if (!scene.force_dt) return Error{ErrorCode::unstable_step, msg + "; re-bake for this Δt or set force_dt"};
            stab::log(LogLevel::warning, "stab::runtime: " + msg + " (forced)");
        }
        impl->model = std::move(model);
        if (auto e = impl->setup(); !e.empty()) return Error{impl->setup_error, e};
        if (impl->model.info.selection == FilterSelection::certified && !impl->model.fixed.empty()) {
            // The certificate removed the baked fixed nodes from the spectrum: fixing fewer breaks it.
            for (std::size_t i = 0; i < impl->model.fixed.size(); ++i)
                if (impl->model.fixed[i] && !impl->fixed[i]) {
                    const std::string msg = "node " + std::to_string(i) +
                                            " is fixed in the bake, whose certified selection relies on it, but free in the scene";
                    if (!scene.force_dt) return Error{ErrorCode::unstable_step, "scene: " + msg + "; re-bake or set force_dt"};
                    stab::log(LogLevel::warning, "stab::runtime: " + msg + " (forced)");
                    break;
                }
        }
        impl->reset_rotations();
        return Simulation(std::move(impl));
    } catch (const std::bad_alloc&) {
        return Error{ErrorCode::out_of_memory, "out of memory while setting up the simulation"};
    } catch (...) {
        return Error{ErrorCode::invalid_model, "unexpected failure while setting up the simulation"};
    }
}

Result<Simulation> Simulation::load(const std::filesystem::path& path, const Scene& scene) noexcept {
    cache::LoadResult r = cache::read(path);
    if (!r.ok()) {
        const ErrorCode code = r.status == cache::LoadStatus::io_error        ? ErrorCode::io
                               : r.status == cache::LoadStatus::out_of_memory ? ErrorCode::out_of_memory
                                                                               : ErrorCode::corrupt_cache;
        try {
            return Error{code, r.message.empty() ? std::string(cache::load_status_name(r.status)) : r.message};
        } catch (...) {
            return Error{ErrorCode::out_of_memory, {}};
        }
    }
    return create(std::move(*r.model), scene);
}

StepStatus Simulation::step() noexcept {
    if (is_failure(m_impl->failure)) return m_impl->failure;
    if (const StepStatus c = m_impl->scheduled_cuts(); is_failure(c)) return c;
    return m_impl->do_step();
}

StepStatus Simulation::advance(std::int64_t count) noexcept {
    StepStatus s = StepStatus::ok;
    for (std::int64_t i = 0; i < count; ++i) {
        const StepStatus r = step();
        if (is_failure(r)) return r;
        if (r != StepStatus::ok) s = r;
    }
    return s;
}

const StepStats& Simulation::last_step() const noexcept { return m_impl->last; }
const RunStats& Simulation::totals() const noexcept { return m_impl->totals; }
const Phases& Simulation::phases() const noexcept { return m_impl->phases; }
std::span<const double> Simulation::positions() const noexcept { return m_impl->x; }
std::span<const double> Simulation::velocities() const noexcept { return m_impl->v; }
std::span<const std::uint8_t> Simulation::fixed_mask() const noexcept { return m_impl->fixed; }

bool Simulation::set_positions(std::span<const double> x) noexcept {
    Impl& s = *m_impl;
    if (x.size() != s.x.size()) return false;
    for (double d : x)
        if (!std::isfinite(d)) return false;
    std::copy(x.begin(), x.end(), s.x.begin());
    // Fixed nodes continue their path from here.
    for (std::size_t k = 0; k < s.moving_nodes.size(); ++k) {
        const auto i = static_cast<std::size_t>(s.moving_nodes[k]);
        Vec3d o{0, 0, 0};
        if (s.moving_path[k] >= 0) o = path_offset(s.paths[static_cast<std::size_t>(s.moving_path[k])], s.time);
        for (int a = 0; a < 3; ++a) s.moving_base[3 * k + a] = x[3 * i + a] - o[a];
    }
    s.reset_rotations();
    s.treatment->state_changed();
    if (s.selective) s.selective->state_changed();
    s.forces_valid = false;
    s.start_velocity = true;
    s.energy_reference = false;
    s.work = 0;
    s.failure = StepStatus::ok;
    return true;
}

bool Simulation::set_velocities(std::span<const double> v) noexcept {
    Impl& s = *m_impl;
    if (v.size() != s.v.size()) return false;
    for (double d : v)
        if (!std::isfinite(d)) return false;
    std::copy(v.begin(), v.end(), s.v.begin());
    s.treatment->state_changed();
    if (s.selective) s.selective->state_changed();
    s.start_velocity = true;
    s.energy_reference = false;
    s.work = 0;
    s.failure = StepStatus::ok;
    return true;
}

bool Simulation::move_fixed_nodes(std::span<const std::int32_t> nodes, std::span<const double> targets) noexcept {
    Impl& s = *m_impl;
    if (targets.size() != 3 * nodes.size()) return false;
    for (std::size_t k = 0; k < nodes.size(); ++k) {
        if (nodes[k] < 0 || static_cast<std::size_t>(nodes[k]) >= s.n || !s.fixed[static_cast<std::size_t>(nodes[k])]) return false;
        for (int a = 0; a < 3; ++a)
            if (!std::isfinite(targets[3 * k + a])) return false;
    }
    try {
        for (std::size_t k = 0; k < nodes.size(); ++k) {
            const auto i = static_cast<std::size_t>(nodes[k]);
            std::int32_t j = s.fixed_path_of[i];
            if (j < 0) {
                j = static_cast<std::int32_t>(s.moving_nodes.size());
                s.fixed_path_of[i] = j;
                s.moving_nodes.push_back(nodes[k]);
                s.moving_path.push_back(-1);
                s.moving_base.insert(s.moving_base.end(), 3, 0.0);
                s.moving_target.insert(s.moving_target.end(), 3, 0.0);
            }
            s.moving_path[static_cast<std::size_t>(j)] = -1;
            for (int a = 0; a < 3; ++a) s.moving_base[3 * static_cast<std::size_t>(j) + a] = targets[3 * k + a];
        }
    } catch (...) {
        return false;
    }
    s.phases.prescribed_motion = !s.moving_nodes.empty();
    return true;
}

bool Simulation::internal_forces(std::span<double> out) noexcept {
    Impl& s = *m_impl;
    if (out.size() != s.x.size()) return false;
    s.internal(out.data(), 8);
    return true;
}

bool Simulation::element_violation(std::span<double> out) const noexcept {
    const Impl& s = *m_impl;
    if (out.size() != s.model.tet_count()) return false;
    std::fill(out.begin(), out.end(), 0.0);
    const detail::FastProjection* p = s.treatment->projection();
    if (!p) return true;
    std::vector<double> c;
    try {
        c.resize(p->constraint_count());
    } catch (...) {
        return false;
    }
    p->violations(s.x, c);
    for (std::size_t i = 0; i < s.element_constraints.size(); ++i) {
        double w = 0;
        for (std::int32_t k : s.element_constraints[i]) w = std::max(w, c[static_cast<std::size_t>(k)]);
        out[static_cast<std::size_t>(s.model.filtered[i])] = w;
    }
    return true;
}

Simulation::Energy Simulation::energy() noexcept {
    Impl& s = *m_impl;
    Energy e;
    std::vector<double> scratch;
    try {
        scratch.resize(3 * s.n);
    } catch (...) {
        return e;
    }
    e.elastic = s.internal(scratch.data(), s.scene.rotation_iterations);
    e.added_kinetic = s.treatment->added_kinetic_energy(s.v, s.dt) + (s.selective ? s.selective->added_kinetic_energy(s.v) : 0.0);
    for (std::size_t i = 0; i < s.n; ++i) {
        if (s.inv_mass[i] == 0) continue;
        for (int a = 0; a < 3; ++a) {
            e.kinetic += 0.5 * s.mass[i] * s.v[3 * i + a] * s.v[3 * i + a];
            e.potential -= s.mass[i] * s.gravity[static_cast<std::size_t>(a)] * s.x[3 * i + a];
        }
    }
    for (const NodalLoad& l : s.loads)
        for (int a = 0; a < 3; ++a) e.potential -= l.force[a] * s.x[3 * static_cast<std::size_t>(l.node) + a];
    return e;
}

double Simulation::dt() const noexcept { return m_impl->dt; }
double Simulation::time() const noexcept { return m_impl->time; }
double Simulation::stability_radius() const noexcept { return m_impl->radius; }
std::size_t Simulation::node_count() const noexcept { return m_impl->n; }
std::size_t Simulation::tet_count() const noexcept { return m_impl->model.tet_count(); }
std::size_t Simulation::constraint_count() const noexcept {
    const auto& m = m_impl->model;
    return m.edge_rest.size() + m.height_rest.size() + m.volume_rest.size() + m.modal_element.size();
}
const cache::Model& Simulation::model() const noexcept { return m_impl->model; }
const Scene& Simulation::scene() const noexcept { return m_impl->scene; }

}  // namespace stab::runtime
