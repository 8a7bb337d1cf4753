// SPDX-License-Identifier: MIT
#pragma once
// Simulation::Impl: the state behind the facade (simulation.cpp), made of named parts, each
// with one purpose and its own source file (docs/design.md, "The runtime's rooms"):
//
//   setup.cpp             scene checks, the model's elements in SIMD blocks, the treatment
//   force_loop.cpp        ForceLoop: the internal force pass, its threads and rotation state
//   integrators.cpp       the step: symplectic Euler, Störmer–Verlet, the fourth-order scheme
//                         (FourthOrder), backward Euler (BackwardEuler), selective mass
//                         scaling's kick (SelectiveKick)
//   prescribed_motion.cpp PrescribedMotion: fixed nodes, their paths and hand-moved targets
//   health.cpp            Health: finiteness and the energy bound after each step
//   cut_schedule.cpp      CutSchedule: the cuts a scene schedules and the cut API
//
// Why a struct of parts and not classes with private state: the step reads and writes the same
// arrays (x, v, f, the masses) from every part, in an order that decides the bits of the result;
// the parts group state and name it, the step (Impl::do_step) keeps the order in one place.

#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "stab/config.hpp"
#include "stab/core/model.hpp"
#include "stab/runtime/simulation.hpp"

#include "cut.hpp"
#include "forces.hpp"
#include "projection.hpp"
#include "selective_mass.hpp"
#include "treatment.hpp"

#if STAB_WITH_TBB
#include <tbb/task_arena.h>
#endif

namespace stab::runtime {
namespace detail {

using Clock = std::chrono::steady_clock;
inline double seconds_since(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}
inline bool finite3(const Vec3d& v) {
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

/// The force loop's threads: contiguous block ranges, one per thread, and a force buffer and an
/// energy per extra thread, added into the output by node range (the same sum for any run).
struct ForceLoop {
    int threads = 1;
    std::vector<std::size_t> partition;             ///< threads + 1 block offsets
    std::vector<std::vector<double>> thread_force;  ///< threads − 1 buffers of #nodes × 3
    std::vector<double> thread_energy;              ///< threads
#if STAB_WITH_TBB
    std::unique_ptr<tbb::task_arena> arena;
#endif
};

/// The rotation state a force pass refines (the elements' warm-start quaternions and the
/// filtered elements' rotations): saved by the observers (energy(), internal_forces()) and put
/// back, so that looking at a run does not change its next step.
struct RotationState {
    std::vector<double> block_quat, filtered_quat, filtered_rotation;
};

/// Fixed nodes that move: each one's base position and path (index into `paths`, −1: static at
/// its base, as move_fixed_nodes() leaves it), the target of the step in progress and the
/// velocity of the last step (health's support power). `index_of` maps a node to its entry.
struct PrescribedMotion {
    std::vector<Path> paths;
    std::vector<std::int32_t> nodes;
    std::vector<std::int32_t> path;
    std::vector<double> base;            ///< #moving × 3, m
    std::vector<double> target;          ///< #moving × 3, m
    std::vector<double> velocity;        ///< #moving × 3, m/s, in the last step
    std::vector<std::int32_t> index_of;  ///< #nodes: index into `nodes`, or −1
};

/// The energy reference of the health check: the energy at the first step after a reset, and
/// the work the loads and the supports did since.
struct Health {
    bool reference = false;
    double energy0 = 0;
    double work = 0;
};

/// Fourth-order integrator: the correction of the kick and its work array; `start_velocity`
/// marks v as a true velocity (at creation, after set_positions/velocities, set_dt, a cut), not
/// yet the scheme's own, so that the next step starts with Impl::start_correction().
struct FourthOrder {
    std::vector<double> corr, work;  ///< #nodes × 3
    bool start_velocity = true;
};

/// Linearly implicit backward Euler: the Jacobi preconditioner (remade after a cut or a change
/// of Δt) and the PCG's vectors; one Newton step a step.
struct BackwardEuler {
    std::vector<double> inv_diag, rhs, dv, work, product;
    std::size_t diag_cuts = static_cast<std::size_t>(-1);  ///< cut count the diagonal was made for
};

/// Selective mass scaling (scene.selective_mass): the kick's acceleration solves
/// (M + Λ) a = f + M g on the scaled elements' nodes; one solve per force pass.
struct SelectiveKick {
    std::unique_ptr<SelectiveMass> mass;
    long long pass = -1;  ///< the force pass its last solve was for
};

/// Cutting (docs/cutting.md): the cut's own state, built at the first cut, the reports, and
/// the scheduled cuts not yet made.
struct CutSchedule {
    std::unique_ptr<CutState> state;
    std::vector<CutReport> reports;
    std::size_t next_plane = 0;
    std::size_t next_blade = 1;
};

/// Scene checks (setup.cpp): empty when the scene is valid for a model of `nodes` nodes.
std::string check_scene(const Scene& scene, std::size_t nodes);
/// Δt against the model's certificate, the one rule of create() and set_dt() (setup.cpp).
std::string check_step(const Model& model, const Scene& scene, double dt);
/// The offset of a path at time t (prescribed_motion.cpp).
Vec3d path_offset(const Path& p, double t);

}  // namespace detail

struct Simulation::Impl {
    Model model;
    Scene scene;
    Phases phases;
    double dt = 0;
    double radius = 2;
    std::size_t n = 0;

    std::vector<double> x, v, f;
    std::vector<double> mass, inv_mass;
    std::vector<std::uint8_t> fixed;

    Vec3d gravity{0, 0, 0};
    std::vector<NodalLoad> loads;

    detail::ElementBlocks blocks;
    detail::FilteredElements filtered;
    detail::Lame lame;
    std::unique_ptr<detail::FilteredTreatment> treatment;
    std::vector<std::vector<std::int32_t>>
        element_constraints;  // per filtered element (by position in model.filtered)

    detail::ForceLoop loop;
    detail::PrescribedMotion motion;
    detail::Health health;
    detail::FourthOrder fourth;
    detail::BackwardEuler backward;
    detail::SelectiveKick selective;
    detail::CutSchedule cutting;

    StepStats last;
    RunStats totals;
    StepStatus failure = StepStatus::ok;
    double time = 0;

    bool forces_valid = false;  // f holds f(x) for the current x (Störmer-Verlet reuses it)
    double elastic = 0;         // elastic energy of the last force pass
    long long force_passes = 0;

    // setup.cpp
    ErrorCode setup_error = ErrorCode::invalid_model;  // the code of a failed setup()
    std::string setup();
    std::string setup_elements();
    std::string build_treatment();
    std::string finish_setup();

    // force_loop.cpp
    void partition_blocks();
    void reset_rotations();
    // kernel(thread, first block, end block, buffer) over the blocks, one contiguous range per
    // thread, into out (zeroed here): thread 0 writes out, the others their own buffer, which
    // are then added into out by node range.
    template <class Kernel>
    void over_blocks(double* out, Kernel&& kernel);
    double internal(double* out, int iterations);          // internal forces into out (zeroed here)
    void forces();                                         // f ← f(x) + loads, one force pass
    void stiffness_product(const double* w, double* out);  // out = K_rot w (the last force pass's rotations)
    void save_rotations(detail::RotationState& saved) const;
    void restore_rotations(const detail::RotationState& saved) noexcept;

    // prescribed_motion.cpp
    std::string setup_fixed();
    void prescribe(double t_end);  // moving fixed nodes: the velocity that takes them to their path at t_end
    void finish_prescribed();      // ... and put them there exactly
    void rebase_motion();          // after set_positions: paths continue from the new positions

    // integrators.cpp
    void kick(double h);
    void selective_kick(double h, detail::ProjectionReport& rep);
    // Fourth-order integrator: corr ← −(Δt²/12) M⁻¹ K_rot M̃⁻¹ (f + M g) on free nodes (0 when the
    // treatment's solve failed, which marks the step not converged).
    void fourth_order_correction(detail::StepState& state, detail::ProjectionReport& rep);
    void damp();              // fourth-order: v ← e^(−αΔt/2) v on free nodes
    void start_correction();  // fourth-order: v ← v − (Δt²/6) M⁻¹ K_rot v on free nodes
    void backward_euler_diagonal();
    void backward_euler_kick(detail::ProjectionReport& rep);
    StepStatus do_step();

    // health.cpp
    StepStatus assess(StepStats& st, const detail::ProjectionReport& rep, double elastic_n);
    void record(const StepStats& st, const detail::ProjectionReport& rep);
    void reset_health();  // after a change of state that the energy reference does not cover

    // cut_schedule.cpp
    Result<CutReport> cut(const detail::CutSurface& surface) noexcept;
    StepStatus scheduled_cuts() noexcept;
};

}  // namespace stab::runtime
