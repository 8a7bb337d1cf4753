// SPDX-License-Identifier: MIT
#pragma once
/// What a scene adds to a baked model: the integrator and its step, damping, gravity, fixed
/// nodes and their prescribed motion, loads, the initial velocity, and the solver settings.
/// `stab-run` parses scene files into this struct; an embedding program fills it directly.
/// Plain data, standard library only. Every field has a default; units on each field.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "stab/core/types.hpp"
#include "stab/runtime/cut.hpp"
#include "stab/runtime/result.hpp"

namespace stab::runtime {

/// The 3-vector of every field below is stab::Vec3d (stab/core/types.hpp); the name is kept
/// here too, since embedders and the Python module spell it stab::runtime::Vec3d.
using stab::Vec3d;

/// A point of a piecewise-linear translation path: at `time` the nodes are displaced by
/// `offset` from where they were at time 0.
struct Keyframe {
    double time = 0;        ///< s, strictly increasing along the path
    Vec3d offset{0, 0, 0};  ///< m
};

/// Prescribed motion of a set of fixed nodes, as a translation d(t) of their initial positions.
/// With keyframes, d is piecewise linear between them, d = 0 before the first when its time is
/// positive, and held at the last after it; without, d(t) = velocity · t.
struct Path {
    Vec3d velocity{0, 0, 0};          ///< m/s, used when `keyframes` is empty; 0: the nodes stay put
    std::vector<Keyframe> keyframes;  ///< overrides `velocity` when non-empty
};

/// Which nodes a FixedSet selects.
enum class Selection : std::uint8_t {
    box = 0,         ///< nodes with min ≤ x ≤ max componentwise (`a` = min, `b` = max)
    half_space = 1,  ///< nodes with (x − a)·b ≤ 0: `a` a point of the plane, `b` its outward normal
    nodes = 2,       ///< the node indices in `nodes`
    model_mask = 3,  ///< the model's baked `fixed` mask (empty mask: no node)
};

/// A set of fixed nodes (M⁻¹ = 0: forces do not move them) and the path they follow.
/// Rest positions are used for selection.
struct FixedSet {
    Selection selection = Selection::box;  ///< how nodes are chosen
    Vec3d a{0, 0, 0};                      ///< box: min corner, m; half-space: a point of the plane, m
    Vec3d b{0, 0, 0};                      ///< box: max corner, m; half-space: outward normal (any length)
    std::vector<std::int32_t> nodes;       ///< Selection::nodes: node indices
    Path path;                             ///< prescribed motion; default: at rest
};

/// The nodes `set` selects at the rest positions `rest_positions` (#nodes × 3, m), in the order
/// the runtime fixes them: ascending for a box, a half-space and the mask, the given order for
/// Selection::nodes. `model_mask` (#nodes or empty) is what Selection::model_mask reads. The one
/// selection of fixed nodes: the runtime's scene setup uses it, and so may a tool that bakes
/// a box or a plane into Model::fixed. Errors (invalid_scene): a node index out of range, a
/// mask of the wrong size, non-finite corners or normal; out_of_memory.
Result<std::vector<std::int32_t>> select_fixed(std::span<const double> rest_positions, const FixedSet& set,
                                               std::span<const std::uint8_t> model_mask = {}) noexcept;

/// A constant force on one node (added to gravity).
struct NodalLoad {
    std::int32_t node = 0;  ///< node index
    Vec3d force{0, 0, 0};   ///< N
};

/// Where a filtered element's rotation comes from under corotational forces.
enum class FilteredRotation : std::uint8_t {
    /// The polar rotation of the mass-weighted shape match of its patch: the corners of every
    /// element that shares a node with it (not across a node where the mesh's parts touch only
    /// at a vertex or an edge: a tet hanging by a node takes its own frame). Its well-shaped
    /// neighbours dominate, so the rotation does not follow the element's own stiff modes
    /// (docs/stability.md, "Rotations from the patch"); exact for rigid motion. The forces include
    /// the rotation's derivative (the reaction of each piece's torque on its patch nodes), so
    /// momentum and angular momentum are kept. It keeps the filter alone stable on extreme elements
    /// under white noise where `corners` does not always, but on the liver sample it costs accuracy
    /// and time (docs/runtime.md), so it is not the default.
    patch = 0,
    /// The polar rotation of its own deformation gradient, like every other element. Its
    /// derivative is of order one over the element's height, through the element's own stiff
    /// modes, and is not in the forces: the implicit treatment with it peaks at up to 21 times its
    /// initial energy on extreme elements and diverges on a tet hanging by a node.
    element = 1,
    /// The polar rotation of the mass-weighted shape match of its own four corners, with that
    /// rotation's derivative in the forces and in the implicit treatment's matrix, as for patch
    /// (default). It follows the element's motion as `element` does, but the shape match does not
    /// invert the rest shape, so a node's move by d turns it by about d over the element's
    /// longest edge where F's polar factor turns by d over its height (docs/stability.md,
    /// "Rotations from the corners").
    corners = 2,
};

/// How the runtime treats the filtered elements' removed stiffness ΔKe = Ke − K'e
/// (docs/design.md, docs/accuracy.md). One replaceable phase of the step.
enum class FilteredTreatmentKind : std::uint8_t {
    baked = 0,             ///< what the model was baked for (BakeInfo::treatment): the default
    rigid_projection = 1,  ///< the model's constraints (class or modal) enforced by fast projection
    none = 2,              ///< filter only, no constraints (ablation; stable but the filtered modes are soft)
    implicit = 3,          ///< full Ke in the forces, ΔK linearly implicit (beyond the paper)
};

/// Solver of the implicit treatment's (M + Δt²ΔK_rot) v⁺ = M v* on the filtered elements' nodes.
enum class ImplicitSolver : std::uint8_t {
    automatic = 0,  ///< the conjugate gradient (the faster one in docs/accuracy.md's measurements); CHOLMOD
                    ///< if CG fails (not in a build without CHOLMOD)
    cholmod = 1,    ///< sparse Cholesky: symbolic analysis once, numeric refactorisation per step (an error
                    ///< from create() without STAB_WITH_CHOLMOD)
    cg = 2,         ///< conjugate gradient, warm-started from v*, block-Jacobi preconditioned
};

/// How the removed stiffness enters the implicit step (docs/accuracy.md): the filtered elements'
/// velocities solve (M + σΔt²ΔK_rot)(v⁺ − θv₋) = M (v* − θv₋) with v* the kick of the full force
/// and v₋ the last step's corrected velocity: central differences with the mass
/// M + ½σ(1 + θ)Δt²ΔK and the damping σ(1 − θ)Δt ΔK. Stable when
/// λmax(M⁻¹(K' + (1 − σc²)ΔK)) ≤ (c/Δt)² (for θ = 1; θ < 1 only adds the damping).
enum class ImplicitScheme : std::uint8_t {
    automatic =
        0,  ///< damped when c ≥ √2 (every undamped or moderately damped scene) with symplectic Euler or
            ///< Störmer–Verlet, midpoint with the fourth-order integrator; else trapezoidal (default)
    midpoint = 1,  ///< σ = ½: certificate λmax(M⁻¹(K' + (1 − c²/2)ΔK)) ≤ (c/Δt)², implied by the filter's
                   ///< own; the stiff modes keep a margin (ω̃Δt → √2); needs c ≥ √2
    trapezoidal = 2,  ///< σ = 1/c² (Newmark's average acceleration on ΔK for c = 2): certificate exactly the
                      ///< filter's λmax(M⁻¹K') ≤ (c/Δt)²; half the added inertia, but very stiff modes sit on
                      ///< the stability boundary (ω̃Δt → c), which corotation's lagged rotations can break
    backward = 3,  ///< the scheme (M + Δt²ΔK) v⁺ = M vₙ + Δt f (σ = 1, θ = 0): the midpoint certificate plus
                   ///< the damping Δt ΔK; needs c ≥ √2
    damped = 4,  ///< σ = 1/(1 + θ), θ = ImplicitSettings::retention: the midpoint's mass M + ½Δt²ΔK and
                 ///< certificate plus the damping σ(1 − θ)Δt ΔK, which leaves a very stiff removed mode θ of
                 ///< its energy per step and slow modes almost untouched (docs/stability.md, "The removed
                 ///< modes' flywheel"); needs c ≥ √2
};

/// Preconditioner of the implicit treatment's CG.
enum class ImplicitPreconditioner : std::uint8_t {
    /// The rest-frame system M + σΔt²ΔK, factorised once (sparse Cholesky, Eigen) and applied in
    /// each node's rotation frame: R (M + σΔt²ΔK)⁻¹ Rᵀ. A piece of filtered elements that shares
    /// one rotation (FilteredRotation::patch) has exactly that system, so CG ends in one
    /// iteration there; elsewhere the rotations differ a little and it preconditions well.
    rest_frame = 0,
    block_jacobi = 1,  ///< the inverse of each node's 3 × 3 diagonal block, remade every step (default)
    /// The exact inverse of a step's system M + U Uᵀ by the Woodbury identity, from a sparse
    /// Cholesky factor (Eigen) of the capacitance matrix I + UᵀM⁻¹U, one row per removed mode,
    /// remade when a solve needs more than one CG iteration: one or two a step. Faster than the
    /// blocks where the filtered elements are scattered, much slower where they merge into one
    /// piece (docs/accuracy.md). Not with FilteredRotation::patch; a system with a node under a
    /// millionth of the mean mass keeps the blocks.
    capacitance = 2,
};

/// Settings of the implicit treatment.
struct ImplicitSettings {
    ImplicitScheme scheme = ImplicitScheme::automatic;
    ImplicitSolver solver = ImplicitSolver::automatic;
    ImplicitPreconditioner preconditioner =
        ImplicitPreconditioner::block_jacobi;  ///< rest_frame: fewer iterations, slower per step on the liver
                                               ///< (docs/accuracy.md)
    /// The damped scheme's θ, in (0, 1]: the share of its energy a very stiff removed mode keeps from
    /// one step to the next (1: the midpoint scheme).
    double retention = 0.8;
    double cg_tolerance = 1e-8;  ///< CG: stop when |r| ≤ tolerance · |b| (M-weighted)
    int cg_max_iterations =
        200;  ///< CG: cap; reaching it is reported like a projection that did not converge
};

/// Selective mass scaling (Olovsson, Simonsson & Unosson 2005): added mass on the deformation
/// modes of chosen elements only. Element e gets Λe = βe·me·(I₄ − 1·1ᵀ/4) ⊗ I₃ on its corners
/// (me its corner mass ρVe/4), which leaves rigid translations unchanged, so the total mass,
/// the linear momentum, free fall and the static answer under gravity stay exact. Its own bound
/// becomes ω²e/(1 + βe) (docs/stab-bench.md derives it). The mass matrix M + Λ is not diagonal:
/// every kick solves (M + Λ) a = f + M g by a warm-started, Jacobi-preconditioned CG on the
/// scaled elements' free nodes (iterations reported as the step's solver iterations). Damping
/// stays the decay −αv of every velocity. Runs with symplectic Euler and Störmer–Verlet on a
/// model without filtered elements (or with the treatment `none`).
struct SelectiveMassScaling {
    std::vector<std::int32_t> elements;  ///< tets that get added mass (each at most once)
    std::vector<double> beta;            ///< βe ≥ 0 per listed tet, dimensionless
    double cg_tolerance = 1e-12;         ///< stop when |r| ≤ tolerance · |b| (M⁻¹-weighted)
    int cg_max_iterations = 200;         ///< cap; reaching it marks the step not converged
};

/// Settings of Integrator::backward_euler's linear solve (one Newton step a time step).
struct BackwardEulerSettings {
    double cg_tolerance = 1e-8;    ///< stop when |r| ≤ tolerance · |b| (M⁻¹-weighted)
    int cg_max_iterations = 1000;  ///< cap; reaching it marks the step not converged
};

/// Factorisation of the projection's J M⁻¹ Jᵀ (docs/runtime.md has the measurements).
enum class Factorization : std::uint8_t {
    automatic = 0,   ///< dense below `dense_limit` constraints, else CHOLMOD's own choice (simplicial here);
                     ///< dense at any size without STAB_WITH_CHOLMOD
    simplicial = 1,  ///< CHOLMOD up-looking LDLᵀ: best for sparse constraint sets of any size (needs
                     ///< STAB_WITH_CHOLMOD)
    supernodal = 2,  ///< CHOLMOD dense BLAS blocks: only for large, well-connected sets with a fast BLAS
                     ///< (needs STAB_WITH_CHOLMOD)
    dense = 3,       ///< Eigen dense LLᵀ: no CHOLMOD at all; best for a few dozen constraints
};

/// Fast projection (Goldenthal et al. 2007) settings.
struct ProjectionSettings {
    double tolerance =
        1e-4;  ///< stop when max |Ck| / scale_k < tolerance (scale: l0², h0², 6V0); typical 1e-3..1e-6
    int max_iterations = 10;  ///< cap on iterations (solves) per step; reaching it is reported in StepStats
    double regularization = 1e-6;  ///< relative diagonal shift of J M⁻¹ Jᵀ: keeps redundant sets solvable
    Factorization factorization = Factorization::automatic;  ///< see Factorization
    int dense_limit = 160;  ///< automatic: dense factorisation up to this many constraints
    /// Reuse the last factorisation (from this or an earlier step) while it reduces the violation
    /// by at least `refactor_ratio` per iteration; refactorise otherwise. false: Newton, one
    /// factorisation per iteration.
    bool reuse_factorization = true;
    double refactor_ratio = 0.25;  ///< dimensionless in (0, 1)
};

/// Energy and finiteness checks that make step() report a diverging run.
struct HealthSettings {
    /// Blow-up when kinetic + elastic energy exceeds `energy_factor` × (the initial mechanical
    /// energy + a bound on the work done since: external forces and moving supports) + `energy_floor`.
    double energy_factor = 100.0;  ///< dimensionless; a stable run stays far below
    double energy_floor = 1e-12;   ///< J, absolute slack for scenes that start at rest without load
    int check_interval = 1;        ///< steps between energy checks (finiteness is checked every step)
};

/// A plane cut at a simulated time (docs/cutting.md).
struct ScheduledCut {
    double time = 0;  ///< s: made before the first step that starts after time − Δt/2
    CutPlane plane;   ///< rest coordinates
};

/// A sample of a cutting blade: the straight blade from `a` to `b` at `time` (rest coordinates).
/// Between two samples the blade sweeps the quad (a₀, b₀, b₁, a₁), cut as the two triangles
/// (a₀, b₀, b₁) and (a₀, b₁, a₁) at the later sample's time.
struct BladeSample {
    double time = 0;   ///< s, strictly increasing along the blade path
    Vec3d a{0, 0, 0};  ///< m
    Vec3d b{0, 0, 0};  ///< m
};

/// Everything a scene adds to a model. A default Scene steps the free, undamped body with the
/// model's baked Δt and symplectic Euler.
struct Scene {
    Integrator integrator =
        Integrator::symplectic_euler;  ///< c = 2 undamped (fourth_order: √12, two stiffness products a step)
    double dt = 0;                     ///< s; 0: the model's baked Δt (recommended)
    /// Accept a Δt that breaks the model's certificate ω²_limit Δt² ≤ c(α, Δt)². Off by default:
    /// create() returns ErrorCode::unstable_step. Unfiltered models are certified by their
    /// largest element bound. Used by tests and benchmarks that show divergence on purpose.
    bool force_dt = false;
    double damping = 0;  ///< α, 1/s: mass-proportional (viscous point) damping force −α m v; typical 0..10
    Vec3d gravity{0, 0, 0};  ///< m/s²; e.g. {0, 0, -9.81} with z up
    /// Whether the mass the bake added (treatment hybrid) carries gravity. False (default):
    /// gravity acts on the physical mass only, so the static answer is the physical one. True:
    /// on the whole mass, as crash codes load mass scaling, so free fall stays exact; a body
    /// released under gravity then errs less in its transient (docs/accuracy.md, "Hybrid").
    bool weigh_added_mass = false;
    std::vector<FixedSet> fixed;   ///< fixed node sets (a node in several sets follows the first); empty: the
                                   ///< model's baked mask, if any
    std::vector<NodalLoad> loads;  ///< constant nodal forces
    Vec3d initial_velocity{0, 0, 0};          ///< m/s, every free node
    Vec3d initial_angular_velocity{0, 0, 0};  ///< rad/s about the centre of mass, added to initial_velocity
    bool corotational = true;  ///< warped stiffness; false: linear (small-deformation) forces, no rotations
    int rotation_iterations =
        1;  ///< warm-started rotation-extraction iterations per step (Newton steps); 1..4
    FilteredRotation filtered_rotation =
        FilteredRotation::corners;  ///< see FilteredRotation (patch: stabler, less accurate)
    FilteredTreatmentKind filtered_treatment = FilteredTreatmentKind::baked;  ///< see FilteredTreatmentKind
    ImplicitSettings implicit;             ///< the implicit treatment's solver
    SelectiveMassScaling selective_mass;   ///< added mass on deformation modes; empty: none
    BackwardEulerSettings backward_euler;  ///< Integrator::backward_euler's CG
    ProjectionSettings projection;         ///< fast projection
    HealthSettings health;                 ///< divergence detection
    int threads = 1;  ///< worker threads for the force loop; 0: all hardware threads (needs STAB_WITH_TBB)
    std::vector<ScheduledCut> cuts;  ///< plane cuts, in order of time
    std::vector<BladeSample> blade;  ///< a blade path (at least two samples to cut anything)
    CutSettings cut;                 ///< snap and filtering of every cut, scheduled or by hand
};

/// Stability radius c of `integrator` with mass-proportional damping α (1/s) at step Δt (s):
/// a mode of frequency ω is stable when ω Δt ≤ c. Computed from the one-mode amplification
/// matrix of the scheme exactly as the runtime implements it (2 when α = 0; about
/// 2(√(ξ²+1) − ξ) with ξ = αΔt/4, the damping ratio at ω = 2/Δt).
double stability_radius(Integrator integrator, double damping, double dt) noexcept;

}  // namespace stab::runtime
