// SPDX-License-Identifier: MIT
#pragma once
/// The runtime: a baked model plus a scene, stepped explicitly with fast projection.
///
/// Why this shape: an embedding program (a surgical simulator, a game) owns the loop and the
/// rendering, so the runtime is one object with load, step, read/write state and statistics,
/// no exceptions (Result on creation, a StepStatus from step()), no printing (stab::log), and
/// no work a scene does not need: the phases are composed once at creation from what the model
/// and the scene contain (phases()), and step() only runs those.
///
/// One step (symplectic Euler; Störmer-Verlet splits the kick around the drift):
///   forces f(xₙ) (warped or linear stiffness, gravity, loads, damping)
///   kick   v* = vₙ + Δt M⁻¹ f          (fixed nodes: the velocity of their path)
///   treatment.after_kick              (replaceable: e.g. an implicit solve on filtered nodes)
///   drift  x̃ = xₙ + Δt v*
///   treatment.after_drift             (rigid projection: x ← P(x̃), v ← (x − xₙ)/Δt)
///   health (finite state, energy bound)

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string_view>

#include "stab/core/model.hpp"
#include "stab/runtime/result.hpp"
#include "stab/runtime/scene.hpp"

namespace stab::runtime {

/// Outcome of one step. Anything but `ok` and `projection_not_converged` means the state can no
/// longer be trusted; step() keeps returning the same status without changing the state.
enum class StepStatus : std::uint8_t {
    ok = 0,
    projection_not_converged,  ///< the cap was reached above tolerance (state usable; see StepStats)
    projection_failed,         ///< CHOLMOD could not factorise J M⁻¹ Jᵀ (positions left unprojected)
    non_finite,                ///< a position or velocity became NaN or infinite
    energy_blow_up,            ///< kinetic + elastic energy broke the bound of HealthSettings
    cut_failed,  ///< a scheduled cut could not be made (out of memory, or its projection could not be
                 ///< analysed)
};

/// Name of a step status ("energy_blow_up").
std::string_view step_status_name(StepStatus s) noexcept;

/// True for the statuses after which the run should stop.
constexpr bool is_failure(StepStatus s) noexcept {
    return s != StepStatus::ok && s != StepStatus::projection_not_converged;
}

/// Which phases this simulation runs (fixed at creation, from the model and the scene).
struct Phases {
    bool rotation = false;            ///< rotation extraction (corotational scenes)
    bool matrix_free_forces = false;  ///< unfiltered elements from shape-function gradients
    bool filtered_forces = false;     ///< filtered elements from their stored K'e
    bool external_forces = false;     ///< gravity or nodal loads
    bool damping = false;             ///< mass-proportional damping
    bool prescribed_motion = false;   ///< fixed nodes moving along a path
    bool projection = false;  ///< fast projection (constraints present and the rigid treatment chosen)
    bool implicit = false;    ///< the implicit treatment of the removed stiffness (filtered elements present)
    bool cholmod = false;     ///< CHOLMOD set up (projection with a sparse factorisation, or the implicit
                              ///< treatment's solver)
    bool threads = false;     ///< the force loop runs on more than one thread
};

/// Wall time of the phases of one step, seconds.
struct PhaseTimes {
    double forces = 0;     ///< internal + external forces (and the fourth-order integrator's correction)
    double integrate = 0;  ///< kicks, drift, prescribed motion
    double treatment = 0;  ///< filtered treatment (projection)
    double health = 0;     ///< energy and finiteness checks
    double total = 0;      ///< the whole step
};

/// Statistics of one step.
struct StepStats {
    StepStatus status = StepStatus::ok;
    int projection_iterations =
        0;  ///< projection solves this step (0 when already within tolerance or no projection)
    int projection_factorizations =
        0;  ///< numeric factorisations this step (≤ iterations: factors are reused)
    bool projection_converged = true;  ///< false when the cap was hit above tolerance
    double max_violation = 0;          ///< largest relative violation max |Ck|/scale_k after the step
    double kinetic_energy = 0;         ///< J, ½ vᵀ M v after the step
    /// J, the implicit treatment's added inertia ½ σΔt² vᵀ ΔK_rot v after the step (0 for the
    /// other treatments): its scheme keeps kinetic + this + elastic bounded, and the health
    /// check counts it (docs/accuracy.md)
    double added_kinetic_energy = 0;
    double elastic_energy = 0;  ///< J, Σ ½ ueᵀ K'e ue at the start of the step (from the force pass)
    double energy_bound = 0;    ///< J, the bound the health check compared against
    PhaseTimes times;           ///< s
};

/// Totals over all steps since creation.
struct RunStats {
    std::int64_t steps = 0;
    std::int64_t projection_iterations = 0;
    std::int64_t projection_factorizations = 0;
    std::int64_t projection_not_converged = 0;  ///< steps that hit the cap
    double max_violation = 0;                   ///< worst relative violation seen after a step
    PhaseTimes times;                           ///< s, summed
};

/// A model stepped in a scene. Move-only. Not thread-safe: one thread calls step() at a time
/// (the force loop itself may use Scene::threads workers).
class Simulation {
public:
    /// Build a simulation from a model (taken by value: move it in) and a scene. Checks the
    /// model's arrays (stab::check_model, the cache's rules), the scene, and the step against
    /// the model's certificate (stab::certified_omega2).
    [[nodiscard]] static Result<Simulation> create(Model model, const Scene& scene = {}) noexcept;

    /// Load a `.stab` cache and create(). A damaged or mismatching file gives
    /// ErrorCode::corrupt_cache (or io) with the cache loader's message.
    [[nodiscard]] static Result<Simulation> load(const std::filesystem::path& path,
                                                 const Scene& scene = {}) noexcept;

    Simulation(Simulation&&) noexcept;
    Simulation& operator=(Simulation&&) noexcept;
    ~Simulation();

    /// Advance one step of dt(). Never throws. After a failure status the state is left as it
    /// was when the failure was found and further calls return the same status.
    StepStatus step() noexcept;

    /// Advance `count` steps; stops at the first failure and returns its status
    /// (projection_not_converged does not stop it; the last such status is returned).
    StepStatus advance(std::int64_t count) noexcept;

    /// Statistics of the last step, and totals.
    const StepStats& last_step() const noexcept;
    const RunStats& totals() const noexcept;

    /// The phases this simulation runs.
    const Phases& phases() const noexcept;

    /// Current positions (#nodes × 3, m) and velocities (#nodes × 3, m/s), node by node.
    std::span<const double> positions() const noexcept;
    std::span<const double> velocities() const noexcept;

    /// Overwrite the state (#nodes × 3 each). Rotations are re-extracted from scratch, the
    /// energy reference restarts and a failed status is cleared. False (and nothing changed)
    /// on a size mismatch or a non-finite value. Fixed nodes take the given positions as the
    /// start of their path.
    bool set_positions(std::span<const double> x) noexcept;
    bool set_velocities(std::span<const double> v) noexcept;

    /// Move fixed nodes by hand: each of `nodes` reaches `targets` (#nodes × 3, m) at the end of
    /// the next step, then stays there (its path is replaced). False if a node is not fixed,
    /// an index is out of range, or the sizes differ.
    bool move_fixed_nodes(std::span<const std::int32_t> nodes, std::span<const double> targets) noexcept;

    /// 1 where a node is fixed (#nodes).
    std::span<const std::uint8_t> fixed_mask() const noexcept;

    /// Internal elastic forces at the current positions (#nodes × 3, N): −Σ R K'e (Rᵀx − x0)
    /// (linear mode: −Σ K'e (x − x0)), rotations converged from the current warm start.
    /// False on a size mismatch. An observer: the stored rotations are left as they were, so the
    /// next step is the same bits whether this was called or not.
    bool internal_forces(std::span<double> out) noexcept;

    /// Relative constraint violation per element (#tets): the largest |Ck|/scale_k over the
    /// constraints on the element's edges or nodes, for filtered elements; 0 elsewhere.
    /// False on a size mismatch.
    bool element_violation(std::span<double> out) const noexcept;

    /// Mechanical energy now, J: kinetic, elastic (at the current positions), and the
    /// potential of gravity and the loads (−Σ f·x). Like internal_forces(), leaves the state
    /// (the stored rotations included) as it was.
    struct Energy {
        double kinetic = 0;
        double added_kinetic =
            0;  ///< the implicit treatment's ½ σΔt² vᵀ ΔK_rot v (StepStats::added_kinetic_energy)
        double elastic = 0;
        double potential = 0;
    };
    Energy energy() noexcept;

    /// Cut the body along a plane (optionally bounded by a box) or a blade triangle, in rest
    /// coordinates (docs/cutting.md): the crossed tets are split, the parts separate along the
    /// cut, and only the new and changed elements are bounded, classified, filtered and
    /// constrained again, against the same clamp limit: Δt does not change. Scheduled cuts
    /// (Scene::cuts, Scene::blade) are made by step(). Never throws. Errors: `invalid_scene`
    /// (a zero normal or a degenerate triangle), `out_of_memory`, `solver` (the rebuilt
    /// projection could not be analysed; the simulation is then failed with cut_failed).
    [[nodiscard]] Result<CutReport> cut(const CutPlane& plane) noexcept;
    [[nodiscard]] Result<CutReport> cut(const CutTriangle& triangle) noexcept;

    /// Make the scheduled cuts due before the coming step now (step() does it itself first), so
    /// that a host can react to the new mesh before stepping it (stab-bench's unfiltered
    /// references lower Δt here). Returns cut_failed when a cut failed, else ok.
    StepStatus make_due_cuts() noexcept;

    /// Reports of the cuts made so far, scheduled and by hand, in order.
    std::span<const CutReport> cut_reports() const noexcept;

    /// Change the step (s) for the steps that follow. Checked against the certificate by the
    /// same rule as create() (stab::certified_omega2: the certified λmax of a certified
    /// selection, else the largest unfiltered element bound and the clamp limit), unless the
    /// scene forces Δt; the error gives the largest stable step (stab::largest_stable_dt). For references
    /// that lower Δt after a cut; the paper's method never needs it.
    [[nodiscard]] Result<double> set_dt(double dt) noexcept;

    double dt() const noexcept;                ///< s
    double time() const noexcept;              ///< s simulated since creation
    double stability_radius() const noexcept;  ///< c of the scene's integrator and damping at dt()
    std::size_t node_count() const noexcept;
    std::size_t tet_count() const noexcept;
    std::size_t constraint_count()
        const noexcept;  ///< edge + height + volume + modal constraints of the model
    const Model& model() const noexcept;
    const Scene& scene() const noexcept;

private:
    struct Impl;
    explicit Simulation(std::unique_ptr<Impl> impl) noexcept;
    std::unique_ptr<Impl> m_impl;
};

}  // namespace stab::runtime
