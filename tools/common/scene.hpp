// SPDX-License-Identifier: MIT
#pragma once
/// Scene files and command lines of the tools (docs/scene-files.md).
///
/// A scene is a text file in Boost.Program_options' config syntax (key = value, [sections]);
/// every key can also be given on the command line, where the command line wins. The key
/// `[material] young-modulus` in a file is `--young-modulus` on the command line.
///
/// Why the scene is made of the libraries' own settings: when the tools kept a mirror of them
/// with defaults of their own, the two drifted apart (the help text named one default, the code
/// used another). Now a key stores straight into `runtime::Scene`, `bake::Settings` or
/// `bake::ValidateOptions`, a default tools scene is the libraries' defaults plus the few
/// overrides that the key table (scene_keys.hpp) names with their reason, and the help text and
/// the defaults it shows are printed from that table.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "stab/bake/bake.hpp"
#include "stab/bake/validate.hpp"
#include "stab/core/types.hpp"
#include "stab/runtime/scene.hpp"

namespace stab::tools {

/// Where the tools write and what they print.
struct OutputOptions {
    std::filesystem::path dir;  ///< [output] dir; empty: next to the input
    int every = 0;              ///< [output] every: write a frame every N steps (0: 60 frames/s)
    bool json = false;          ///< --json only
    bool quiet = false;         ///< --quiet only
    bool verbose = false;       ///< --verbose only
};

/// stab-bench's own settings (docs/stab-bench.md).
struct BenchOptions {
    std::vector<double> sweep;  ///< [bench] sweep: multiples of the element-bound step (empty: 1 2 5 10 20)
    int repeats = 3;            ///< [bench] repeats: timed runs per variant, median reported
    int samples = 100;          ///< [bench] samples: common sample times over the duration
    double reference_fraction = 0.25;   ///< [bench] reference-fraction: Δt_ref / the reference basis
    bool reference_global = false;      ///< [bench] reference-basis = smallest | global
    std::vector<std::string> variants;  ///< [bench] variants: kinds to run (empty: all)
    bool quick = false;                 ///< --quick only: 1 repeat, short duration, small sweep
};

/// Everything a scene file can say: the libraries' settings and the tools' own. A
/// value-initialised Scene holds the libraries' defaults; `default_scene()` adds the tools'
/// documented overrides, and is where parse_command_line starts.
struct Scene {
    std::filesystem::path scene_file;  ///< the file read, if any
    std::filesystem::path mesh;        ///< [mesh] file; relative to the scene file
    double mesh_scale = 1.0;           ///< [mesh] scale: the mesh's coordinates times this are metres
    /// What the runtime steps with: integrator, dt (0: the model's), damping, loads, fixed sets
    /// (empty unless a [fixed] key is given: then the model's mask first, then box, plane and
    /// nodes, all on the [fixed] velocity path), implicit and projection settings, threads, cuts.
    runtime::Scene runtime;
    /// What the bake uses: material, dt (0: automatic), integrator, damping, safety, the
    /// automatic step, treatment, selection, certify margin, threads.
    bake::Settings bake;
    bake::ValidateOptions validate;  ///< [bake] reorient
    double realtime_step_cost =
        0;                  ///< [time] realtime-step-cost, s: sets dt for real time when dt is not given
    double duration = 1.0;  ///< [time] duration, s (stab-run, stab-bench)
    bool duration_on_command_line = false;  ///< true when --duration was given (stab-bench --quick keeps it)
    OutputOptions output;
    BenchOptions bench;
};

/// The tools' defaults: a value-initialised Scene with the key table's overrides applied.
Scene default_scene();

/// What a tool parses: its own extra options come first in the help text.
enum class Tool { prep, run, bench };

/// The text --help prints for `tool`: usage, the general options, then every scene key with
/// its default (and, where a tool's default differs from the library's, both and why).
std::string help_text(Tool tool);

/// Parse argv (and the scene file it names with --scene or as the positional argument when it
/// ends in .scene / .ini / .cfg). `positional` receives the positional argument (a mesh, a
/// cache or a scene). Prints --help / --version itself and returns std::nullopt then.
/// Throws stab::Exception (message names the option, the file and line where known) on bad options.
std::optional<Scene> parse_command_line(Tool tool, int argc, const char* const* argv,
                                        std::string& positional);

/// The effective options as "key = value" lines, the way a scene file would hold them.
std::string describe(const Scene& scene);

/// Set the bake's treatment. `hybrid` is certified as a whole, so it also selects `certified`;
/// `class-constraints`, the paper's method, also selects `element-bound`, the paper's selection.
/// The keys are stored in table order, treatment before selection, so a selection the scene or
/// the command line gives wins (with hybrid, the bake then refuses the pair).
void set_treatment(Scene& scene, Treatment treatment);

/// Name used in scene files: "symplectic-euler", "stormer-verlet", "fourth-order".
std::string integrator_name(Integrator integrator);

/// Per-node fixed mask from the scene's box, plane and node list over `points` (#nodes × 3);
/// combined with `file_mask` (the mesh's own `fixed` array, may be empty). Throws on a node
/// index out of range.
std::vector<std::uint8_t> fixed_mask(const Scene& scene, std::span<const double> points,
                                     std::span<const std::uint8_t> file_mask);

}  // namespace stab::tools
