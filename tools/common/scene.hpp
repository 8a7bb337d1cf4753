#pragma once
/// Scene files and command lines of the tools (docs/scene-files.md).
///
/// A scene is a text file in Boost.Program_options' config syntax (key = value, [sections]);
/// every key can also be given on the command line, where the command line wins. The key
/// `[material] young-modulus` in a file is `--young-modulus` on the command line; the table in
/// docs/scene-files.md lists them all with units and defaults.

#include <array>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "stab/core/types.hpp"
#include "stab/runtime/scene.hpp"

namespace stab::tools {

/// A nodal load: a constant force on one node.
struct NodalLoad {
    std::int32_t node = 0;
    stab::Vec3d force{};            ///< N
};

/// A plane cut at a time: [cut] plane = t nx ny nz d, or plane-box = t nx ny nz d xmin ymin zmin xmax ymax zmax.
struct PlaneCut {
    double time = 0;                  ///< s
    std::array<double, 4> plane{};    ///< n·X = d, rest coordinates (n not zero)
    bool bounded = false;             ///< plane-box: only inside `box`
    std::array<double, 6> box{};      ///< xmin ymin zmin xmax ymax zmax, m
};

/// A blade sample: [cut] blade = t ax ay az bx by bz (the blade segment a–b at time t).
struct BladeSample {
    double time = 0;                  ///< s, strictly increasing
    std::array<double, 6> segment{};  ///< a then b, m, rest coordinates
};

/// Everything a scene file can say. Defaults are those documented in docs/scene-files.md.
struct Scene {
    std::filesystem::path scene_file;               ///< the file read, if any
    std::filesystem::path mesh;                     ///< [mesh] file; relative to the scene file
    Material material;                              ///< [material] young-modulus (Pa), poisson-ratio, density (kg/m³)
    double dt = 0;                                  ///< [time] dt, s; 0: choose one (stab-prep's rule)
    double realtime_step_cost = 0;                  ///< [time] realtime-step-cost, s: expected compute per step; sets dt for real time
    Integrator integrator = Integrator::symplectic_euler;  ///< [time] integrator: symplectic-euler | stormer-verlet | fourth-order
    double damping = 0;                             ///< [time] damping, 1/s (mass-proportional)
    double safety = 0.9;                            ///< [time] safety factor on the stable step
    double duration = 1.0;                          ///< [time] duration, s (stab-run, stab-bench)
    double auto_filtered_fraction = 0.01;           ///< [bake] auto-filtered-fraction
    /// [bake] treatment: the tools default to the implicit treatment, which stab-bench measured
    /// the most accurate on every sample (docs/accuracy.md); the library's bake::Settings keeps
    /// the paper's class constraints as its default.
    Treatment treatment = Treatment::implicit;
    FilterSelection selection = FilterSelection::element_bound;      ///< [bake] selection
    double certify_margin = 0.01;                        ///< [bake] certify-margin
    bool reorient = false;                          ///< [bake] reorient inverted tets instead of failing
    stab::Vec3d gravity{0, 0, 0};                   ///< [loads] gravity, m/s²
    std::vector<NodalLoad> loads;                   ///< [loads] force = node fx fy fz (repeatable)
    stab::Vec3d initial_velocity{0, 0, 0};          ///< [loads] initial-velocity, m/s
    std::optional<std::array<double, 6>> fixed_box; ///< [fixed] box = xmin ymin zmin xmax ymax zmax
    std::optional<std::array<double, 6>> fixed_plane;///< [fixed] plane = px py pz nx ny nz: nodes with (x−p)·n ≤ 0
    std::vector<std::int32_t> fixed_nodes;          ///< [fixed] nodes = i j k ...
    stab::Vec3d fixed_velocity{0, 0, 0};            ///< [fixed] velocity, m/s: fixed nodes move along this
    bool corotational = true;                       ///< [model] corotational = true | false (linear)
    runtime::ImplicitScheme implicit_scheme = runtime::ImplicitScheme::automatic;  ///< [implicit] scheme
    runtime::ImplicitSolver implicit_solver = runtime::ImplicitSolver::automatic;    ///< [implicit] solver
    double implicit_cg_tolerance = 1e-10;           ///< [implicit] cg-tolerance
    int implicit_cg_iterations = 200;               ///< [implicit] cg-max-iterations
    double projection_tolerance = 1e-6;             ///< [projection] tolerance (relative violation)
    int projection_iterations = 20;                 ///< [projection] max-iterations
    std::filesystem::path output_dir;               ///< [output] dir; empty: next to the input
    int output_every = 0;                           ///< [output] every: write a frame every N steps (0: 60 frames/s)
    int threads = 0;                                ///< [run] threads; 0: all
    std::vector<PlaneCut> cuts;                     ///< [cut] plane / plane-box (repeatable), in time order
    std::vector<BladeSample> blade;                 ///< [cut] blade (repeatable), in time order
    double cut_snap = 1e-3;                         ///< [cut] snap: relative to the typical edge (docs/cutting.md)
    std::vector<double> bench_sweep;                ///< [bench] sweep: multiples of the element-bound step (stab-bench; empty: 1 2 5 10 20)
    int bench_repeats = 3;                          ///< [bench] repeats: timed runs per variant, median reported (stab-bench)
    int bench_samples = 100;                        ///< [bench] samples: common sample times over the duration (stab-bench)
    double bench_reference_fraction = 0.25;         ///< [bench] reference-fraction: Δt_ref / the reference basis (stab-bench)
    bool bench_reference_global = false;            ///< [bench] reference-basis = smallest | global: Δt_ref relative to the smallest step or the global critical step
    std::vector<std::string> bench_variants;        ///< [bench] variants: kinds to run (stab-bench; empty: all)
    bool bench_quick = false;                       ///< --quick only (stab-bench): 1 repeat, short duration, small sweep
    bool duration_on_command_line = false;          ///< true when --duration was given (stab-bench --quick keeps it)
    bool json = false;                              ///< --json only
    bool quiet = false;                             ///< --quiet only
    bool verbose = false;                           ///< --verbose only
};

/// What a tool parses: its own extra options come first in the help text.
enum class Tool { prep, run, bench };

/// Parse argv (and the scene file it names with --scene or as the positional argument when it
/// ends in .scene / .ini / .cfg). `positional` receives the positional argument (a mesh, a
/// cache or a scene). Prints --help / --version itself and returns std::nullopt then.
/// Throws stab::Exception (message names the option, the file and line where known) on bad options.
std::optional<Scene> parse_command_line(Tool tool, int argc, const char* const* argv, std::string& positional);

/// The effective options as "key = value" lines, the way a scene file would hold them.
std::string describe(const Scene& scene);

/// Name used in scene files: "symplectic-euler", "stormer-verlet", "fourth-order".
std::string integrator_name(Integrator integrator);

/// Per-node fixed mask from the scene's box, plane and node list over `points` (#nodes × 3);
/// combined with `file_mask` (the mesh's own `fixed` array, may be empty). Throws on a node
/// index out of range.
std::vector<std::uint8_t> fixed_mask(const Scene& scene, std::span<const double> points,
                                     std::span<const std::uint8_t> file_mask);

}  // namespace stab::tools
