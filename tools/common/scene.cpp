#include "scene.hpp"

#include "terminal.hpp"

#include <boost/program_options.hpp>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string_view>

#include "stab/config.hpp"
#include "stab/core/error.hpp"

namespace po = boost::program_options;

namespace stab::tools {
namespace {

/// One scene key: its name in a file ("material.young-modulus") and on the command line.
struct Key {
    const char* file;
    const char* cli;
    const char* help;
    bool multiple = false;
};

// The single table of scene keys; docs/scene-files.md mirrors it.
const Key keys[] = {
    {"mesh.file", "mesh", "mesh file (.vtu .vtk .msh .node/.ele .mesh), relative to the scene file"},
    {"material.young-modulus", "young-modulus", "Young's modulus E, Pa (default 1e4)"},
    {"material.poisson-ratio", "poisson-ratio", "Poisson ratio nu in (-1, 0.5) (default 0.3)"},
    {"material.density", "density", "density rho, kg/m^3 (default 1000)"},
    {"time.dt", "dt", "time step, s (default: the step at which auto-filtered-fraction of the elements is filtered)"},
    {"time.realtime-step-cost", "realtime-step-cost", "expected compute time per step, s: for real time dt = this"},
    {"time.integrator", "integrator", "symplectic-euler | stormer-verlet | fourth-order (default symplectic-euler; c = 2, 2, sqrt(12); fourth-order: two stiffness products a step, docs/accuracy.md)"},
    {"time.damping", "damping", "mass-proportional damping alpha, 1/s (default 0)"},
    {"time.safety", "safety", "safety factor on the stable step, in (0, 1] (default 0.9)"},
    {"time.duration", "duration", "simulated time, s (default 1)"},
    {"bake.auto-filtered-fraction", "auto-filtered-fraction", "without dt: fraction of elements to filter (default 0.01)"},
    {"bake.treatment", "treatment", "implicit | class-constraints | modal-constraints | none: what replaces the filtered stiffness (default implicit; class-constraints is the paper's)"},
    {"bake.selection", "selection", "element-bound | certified: which elements are filtered (default element-bound, the paper)"},
    {"bake.certify-margin", "certify-margin", "certified selection: accept a Lanczos estimate up to (1 - margin) x the limit (default 0.01)"},
    {"bake.reorient", "reorient", "true: swap two vertices of inverted tets instead of failing (default false)"},
    {"loads.gravity", "gravity", "gravity 'gx gy gz', m/s^2 (default 0 0 0)"},
    {"loads.force", "force", "nodal force 'node fx fy fz', N (repeatable)", true},
    {"loads.initial-velocity", "initial-velocity", "initial velocity 'vx vy vz', m/s (default 0 0 0)"},
    {"fixed.box", "fixed-box", "fix the nodes inside 'xmin ymin zmin xmax ymax zmax', m"},
    {"fixed.plane", "fixed-plane", "fix the nodes with (x - p).n <= 0: 'px py pz nx ny nz'"},
    {"fixed.nodes", "fixed-nodes", "fix these node indices: 'i j k ...'"},
    {"fixed.velocity", "fixed-velocity", "fixed nodes move with this velocity 'vx vy vz', m/s (default 0 0 0)"},
    {"model.corotational", "corotational", "true: warped (corotational) stiffness; false: linear (default true)"},
    {"implicit.scheme", "implicit-scheme", "implicit treatment: automatic | midpoint | trapezoidal | backward (default automatic: midpoint when c >= sqrt(2), else trapezoidal; docs/accuracy.md)"},
    {"implicit.solver", "implicit-solver", "implicit treatment: cg | cholmod (default cg, measured faster)"},
    {"implicit.cg-tolerance", "implicit-cg-tolerance", "implicit treatment, CG: stop at this residual relative to the right-hand side's (default 1e-10)"},
    {"implicit.cg-max-iterations", "implicit-cg-iterations", "implicit treatment, CG: iteration cap per step (default 200)"},
    {"projection.tolerance", "projection-tolerance", "fast projection: largest relative violation (default 1e-6)"},
    {"projection.max-iterations", "projection-iterations", "fast projection: iteration cap (default 20)"},
    {"output.dir", "output-dir", "output folder (default: next to the input)"},
    {"output.every", "output-every", "stab-run: a frame every N steps (default: 60 frames per simulated second)"},
    {"run.threads", "threads", "threads (default 0: all)"},
    {"cut.plane", "cut-plane", "cut along a plane at a time: 't nx ny nz d' (n.X = d, rest coordinates; repeatable)", true},
    {"cut.plane-box", "cut-plane-box", "cut along a plane inside a box: 't nx ny nz d xmin ymin zmin xmax ymax zmax' (repeatable)", true},
    {"cut.blade", "cut-blade", "blade sample: 't ax ay az bx by bz', the blade segment at time t (repeatable, times increasing)", true},
    {"cut.snap", "cut-snap", "snap distance relative to the typical edge, in [0, 0.1] (default 1e-3)"},
    {"bench.sweep", "sweep", "stab-bench: multiples of the element-bound step for the method's sweep (default '1 2 5 10 20')"},
    {"bench.variants", "variants", "stab-bench: variant kinds to run, e.g. 'method implicit_certified' (default: all; reference, reference_half, unfiltered_global and unfiltered_method_dt always run)"},
    {"bench.repeats", "repeats", "stab-bench: timed runs per variant, median reported (default 3)"},
    {"bench.samples", "samples", "stab-bench: common sample times over the duration (default 100)"},
    {"bench.reference-fraction", "reference-fraction", "stab-bench: reference dt / the reference basis (default 0.25)"},
    {"bench.reference-basis", "reference-basis",
     "stab-bench: smallest (the smallest of the global critical step and every variant's dt) | global (the global critical step alone; for meshes whose element bound is tiny) (default smallest)"},
};

[[noreturn]] void bad(const std::string& where, const std::string& key, const std::string& value, const std::string& why) {
    // On the command line the option as typed comes first: `--gravity (loads.gravity)`.
    std::string shown = key;
    if (where == "command line")
        for (const auto& k : keys)
            if (key == k.file) shown = "--" + std::string(k.cli) + " (" + key + ")";
    throw UsageError(where + ": " + shown + " = '" + value + "': " + why);
}

double to_double(const std::string& where, const std::string& key, const std::string& text) {
    std::istringstream is(text);
    double v = 0;
    std::string rest;
    if (!(is >> v) || (is >> rest) || !std::isfinite(v)) bad(where, key, text, "expected one finite number");
    return v;
}

template <std::size_t N>
std::array<double, N> to_array(const std::string& where, const std::string& key, const std::string& text) {
    std::istringstream words(text);
    std::vector<std::string> tokens;
    for (std::string w; words >> w;) tokens.push_back(w);
    const std::string expected = "expected " + std::to_string(N) + " finite numbers";
    if (tokens.size() != N) bad(where, key, text, expected + ", got " + std::to_string(tokens.size()) + " values");
    std::array<double, N> a{};
    for (std::size_t i = 0; i < N; ++i) {
        std::istringstream is(tokens[i]);
        std::string rest;
        if (!(is >> a[i]) || (is >> rest) || !std::isfinite(a[i])) bad(where, key, text, expected + ": '" + tokens[i] + "' is not one");
    }
    return a;
}

/// True when `text` is one or more whitespace-separated numbers (a value of a vector option).
bool numbers_only(const std::string& text) {
    std::istringstream words(text);
    std::size_t count = 0;
    for (std::string w; words >> w; ++count) {
        char* end = nullptr;
        (void)std::strtod(w.c_str(), &end);
        if (end == w.c_str() || *end != '\0') return false;
    }
    return count > 0;
}

/// The options whose value is a list of numbers: on the command line each may take several
/// tokens (`--gravity 0 0 -9.81`) as well as one quoted string (`--gravity "0 0 -9.81"`).
bool is_vector_option(std::string_view cli) {
    for (const char* name : {"gravity", "initial-velocity", "fixed-box", "fixed-plane", "fixed-nodes", "fixed-velocity",
                             "force", "cut-plane", "cut-plane-box", "cut-blade", "sweep"})
        if (cli == name) return true;
    return false;
}

/// argv without the program name, each vector option's value tokens joined into one
/// `--name=v1 v2 ...` argument. Boost's multitoken values cannot do this: a negative number
/// (`-9.81`) reads as a short option there. The value is the token after the option (unless it
/// is another `--option`), then every following token made of numbers only.
std::vector<std::string> join_vector_values(int argc, const char* const* argv) {
    std::vector<std::string> out;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        const auto eq = arg.find('=');
        const std::string name = arg.rfind("--", 0) == 0 ? arg.substr(2, eq == std::string::npos ? std::string::npos : eq - 2) : "";
        if (name.empty() || !is_vector_option(name)) {
            out.push_back(arg);
            continue;
        }
        std::string value;
        bool have = false;
        if (eq != std::string::npos) {
            value = arg.substr(eq + 1);
            have = true;
        } else if (i + 1 < argc && std::string_view(argv[i + 1]).rfind("--", 0) != 0) {
            value = argv[++i];
            have = true;
        }
        if (!have) {  // Boost reports the missing value
            out.push_back(arg);
            continue;
        }
        while (i + 1 < argc && numbers_only(argv[i + 1])) value += std::string(" ") + argv[++i];
        out.push_back("--" + name + "=" + value);
    }
    return out;
}

int to_int(const std::string& where, const std::string& key, const std::string& text) {
    const double v = to_double(where, key, text);
    if (v != std::floor(v) || std::abs(v) > 2e9) bad(where, key, text, "expected an integer");
    return static_cast<int>(v);
}

bool to_bool(const std::string& where, const std::string& key, const std::string& text) {
    if (text == "true" || text == "1" || text == "yes" || text == "on") return true;
    if (text == "false" || text == "0" || text == "no" || text == "off") return false;
    bad(where, key, text, "expected true or false");
}

}  // namespace

std::string integrator_name(Integrator i) {
    switch (i) {
        case Integrator::stormer_verlet: return "stormer-verlet";
        case Integrator::fourth_order: return "fourth-order";
        case Integrator::backward_euler: return "backward-euler";
        case Integrator::symplectic_euler: break;
    }
    return "symplectic-euler";
}

std::optional<Scene> parse_command_line(Tool tool, int argc, const char* const* argv, std::string& positional) {
    const char* tool_name = tool == Tool::prep ? "stab-prep" : tool == Tool::run ? "stab-run" : "stab-bench";
    po::options_description general("General");
    general.add_options()("help,h", "show this help")("version", "show the version")(
        "scene", po::value<std::string>(), "scene file (key = value, [sections]); command-line options win")(
        "json", "print the summary as one JSON object on stdout")("quiet,q", "print no summary")(
        "verbose,v", "print debug messages");
    if (tool == Tool::bench) general.add_options()("quick", "1 repeat, a short duration and a small sweep (for CI)");
    po::options_description scene_cli("Scene (also as '[section] key = value' in a scene file)");
    po::options_description scene_file;
    for (const auto& k : keys) {
        if (k.multiple) {
            scene_cli.add_options()(k.cli, po::value<std::vector<std::string>>()->composing(), k.help);
            scene_file.add_options()(k.file, po::value<std::vector<std::string>>()->composing(), k.help);
        } else {
            scene_cli.add_options()(k.cli, po::value<std::string>(), k.help);
            scene_file.add_options()(k.file, po::value<std::string>(), k.help);
        }
    }
    po::options_description hidden;
    hidden.add_options()("input", po::value<std::string>(), "input");
    po::positional_options_description pos;
    pos.add("input", 1);
    po::options_description all;
    all.add(general).add(scene_cli).add(hidden);

    po::variables_map cli;
    try {
        po::store(po::command_line_parser(join_vector_values(argc, argv)).options(all).positional(pos).run(), cli);
        po::notify(cli);
    } catch (const po::error& e) {
        throw UsageError(std::string("command line: ") + e.what() + " (see " + tool_name + " --help)");
    }
    const char* usage = tool == Tool::prep  ? "usage: stab-prep [options] mesh-file\n"
                                              "Classifies, filters and caches a tetrahedral mesh for a fixed time step.\n"
                        : tool == Tool::run ? "usage: stab-run [options] (model.stab | scene-file)\n"
                                              "Runs a baked model (or a scene, baking it first) and writes a ParaView .pvd series.\n"
                                            : "usage: stab-bench [options] scene-file\n"
                                              "Measures error against run time for the variants of a scene.\n";
    if (cli.count("help")) {
        std::cout << usage << '\n' << general << '\n' << scene_cli << '\n';
        return std::nullopt;
    }
    if (cli.count("version")) {
        std::cout << tool_name << ' ' << STAB_VERSION << '\n';
        return std::nullopt;
    }

    Scene s;
    positional = cli.count("input") ? cli["input"].as<std::string>() : std::string();
    std::filesystem::path scene_path;
    if (cli.count("scene")) scene_path = cli["scene"].as<std::string>();
    const auto ext = std::filesystem::path(positional).extension().string();
    if (scene_path.empty() && (ext == ".scene" || ext == ".ini" || ext == ".cfg")) {
        scene_path = positional;
        positional.clear();
    }
    po::variables_map file;
    if (!scene_path.empty()) {
        std::ifstream in(scene_path);
        if (!in) throw Exception(scene_path.string() + ": cannot open the scene file");
        try {
            po::store(po::parse_config_file(in, scene_file, false), file);
            po::notify(file);
        } catch (const po::error& e) {
            throw UsageError(scene_path.string() + ": " + e.what());
        }
        s.scene_file = scene_path;
    }

    auto get = [&](const Key& k, std::string& where) -> std::optional<std::string> {
        if (cli.count(k.cli)) {
            where = "command line";
            return cli[k.cli].as<std::string>();
        }
        if (file.count(k.file)) {
            where = scene_path.string();
            return file[k.file].as<std::string>();
        }
        return std::nullopt;
    };
    const auto base = scene_path.empty() ? std::filesystem::path() : scene_path.parent_path();
    for (const auto& k : keys) {
        const std::string name = k.file;
        std::string where;
        if (k.multiple) {
            struct Value {
                std::string text, where;  // where: the scene file or the command line
            };
            std::vector<Value> values;
            if (file.count(k.file))
                for (const auto& v : file[k.file].as<std::vector<std::string>>()) values.push_back({v, scene_path.string()});
            if (cli.count(k.cli))
                for (const auto& v : cli[k.cli].as<std::vector<std::string>>())
                    values.push_back({v, "command line"});
            for (const auto& [v, at] : values) {
                if (name == "loads.force") {
                    const auto a = to_array<4>(at, name, v);
                    if (a[0] < 0 || a[0] != std::floor(a[0])) bad(at, name, v, "the node must be a non-negative integer");
                    s.loads.push_back({static_cast<std::int32_t>(a[0]), {a[1], a[2], a[3]}});
                } else if (name == "cut.plane" || name == "cut.plane-box") {
                    PlaneCut c;
                    if (name == "cut.plane") {
                        const auto a = to_array<5>(at, name, v);
                        c.time = a[0];
                        c.plane = {a[1], a[2], a[3], a[4]};
                    } else {
                        const auto a = to_array<11>(at, name, v);
                        c.time = a[0];
                        c.plane = {a[1], a[2], a[3], a[4]};
                        c.bounded = true;
                        c.box = {a[5], a[6], a[7], a[8], a[9], a[10]};
                        if (!(c.box[0] <= c.box[3] && c.box[1] <= c.box[4] && c.box[2] <= c.box[5])) bad(at, name, v, "the box's minimum exceeds its maximum");
                    }
                    if (c.plane[0] == 0 && c.plane[1] == 0 && c.plane[2] == 0) bad(at, name, v, "the plane's normal must not be zero");
                    if (!s.cuts.empty() && c.time < s.cuts.back().time) bad(at, name, v, "cuts must be given in order of time");
                    s.cuts.push_back(c);
                } else {  // cut.blade
                    const auto a = to_array<7>(at, name, v);
                    if (!s.blade.empty() && !(a[0] > s.blade.back().time)) bad(at, name, v, "blade sample times must increase strictly");
                    s.blade.push_back({a[0], {a[1], a[2], a[3], a[4], a[5], a[6]}});
                }
            }
            continue;
        }
        const auto value = get(k, where);
        if (!value) continue;
        const std::string& v = *value;
        if (name == "mesh.file") {
            std::filesystem::path p = v;
            s.mesh = (where != "command line" && p.is_relative()) ? base / p : p;
        } else if (name == "material.young-modulus") s.material.young_modulus = to_double(where, name, v);
        else if (name == "material.poisson-ratio") s.material.poisson_ratio = to_double(where, name, v);
        else if (name == "material.density") s.material.density = to_double(where, name, v);
        else if (name == "time.dt") s.dt = to_double(where, name, v);
        else if (name == "time.realtime-step-cost") s.realtime_step_cost = to_double(where, name, v);
        else if (name == "time.integrator") {
            if (v == "symplectic-euler") s.integrator = Integrator::symplectic_euler;
            else if (v == "stormer-verlet") s.integrator = Integrator::stormer_verlet;
            else if (v == "fourth-order") s.integrator = Integrator::fourth_order;
            else bad(where, name, v, "expected symplectic-euler, stormer-verlet or fourth-order");
        } else if (name == "time.damping") s.damping = to_double(where, name, v);
        else if (name == "time.safety") s.safety = to_double(where, name, v);
        else if (name == "time.duration") {
            s.duration = to_double(where, name, v);
            s.duration_on_command_line = where == "command line";
        }
        else if (name == "bake.auto-filtered-fraction") s.auto_filtered_fraction = to_double(where, name, v);
        else if (name == "bake.treatment") {
            if (v == "class-constraints") s.treatment = Treatment::class_constraints;
            else if (v == "modal-constraints") s.treatment = Treatment::modal_constraints;
            else if (v == "implicit") s.treatment = Treatment::implicit;
            else if (v == "none") s.treatment = Treatment::none;
            else bad(where, name, v, "expected class-constraints, modal-constraints, implicit or none");
        } else if (name == "bake.selection") {
            if (v == "element-bound") s.selection = FilterSelection::element_bound;
            else if (v == "certified") s.selection = FilterSelection::certified;
            else bad(where, name, v, "expected element-bound or certified");
        } else if (name == "bake.certify-margin") s.certify_margin = to_double(where, name, v);
        else if (name == "bake.reorient") s.reorient = to_bool(where, name, v);
        else if (name == "loads.gravity") s.gravity = to_array<3>(where, name, v);
        else if (name == "loads.initial-velocity") s.initial_velocity = to_array<3>(where, name, v);
        else if (name == "fixed.box") s.fixed_box = to_array<6>(where, name, v);
        else if (name == "fixed.plane") s.fixed_plane = to_array<6>(where, name, v);
        else if (name == "fixed.nodes") {
            std::istringstream is(v);
            std::string tok;
            while (is >> tok) {
                const int i = to_int(where, name, tok);
                if (i < 0) bad(where, name, v, "node indices are non-negative");
                s.fixed_nodes.push_back(i);
            }
        } else if (name == "fixed.velocity") s.fixed_velocity = to_array<3>(where, name, v);
        else if (name == "model.corotational") s.corotational = to_bool(where, name, v);
        else if (name == "implicit.scheme") {
            if (v == "automatic") s.implicit_scheme = runtime::ImplicitScheme::automatic;
            else if (v == "trapezoidal") s.implicit_scheme = runtime::ImplicitScheme::trapezoidal;
            else if (v == "midpoint") s.implicit_scheme = runtime::ImplicitScheme::midpoint;
            else if (v == "backward") s.implicit_scheme = runtime::ImplicitScheme::backward;
            else bad(where, name, v, "expected automatic, midpoint, trapezoidal or backward");
        } else if (name == "implicit.solver") {
            if (v == "cholmod") s.implicit_solver = runtime::ImplicitSolver::cholmod;
            else if (v == "cg") s.implicit_solver = runtime::ImplicitSolver::cg;
            else bad(where, name, v, "expected cholmod or cg");
        }
        else if (name == "implicit.cg-tolerance") s.implicit_cg_tolerance = to_double(where, name, v);
        else if (name == "implicit.cg-max-iterations") s.implicit_cg_iterations = to_int(where, name, v);
        else if (name == "projection.tolerance") s.projection_tolerance = to_double(where, name, v);
        else if (name == "projection.max-iterations") s.projection_iterations = to_int(where, name, v);
        else if (name == "output.dir") {
            std::filesystem::path p = v;
            s.output_dir = (where != "command line" && p.is_relative()) ? base / p : p;
        } else if (name == "output.every") s.output_every = to_int(where, name, v);
        else if (name == "run.threads") s.threads = to_int(where, name, v);
        else if (name == "cut.snap") {
            s.cut_snap = to_double(where, name, v);
            if (!(s.cut_snap >= 0 && s.cut_snap <= 0.1)) bad(where, name, v, "must be in [0, 0.1]");
        }
        else if (name == "bench.sweep") {
            std::istringstream is(v);
            std::string tok;
            while (is >> tok) {
                const double f = to_double(where, name, tok);
                if (!(f > 0)) bad(where, name, v, "sweep factors must be positive");
                s.bench_sweep.push_back(f);
            }
            if (s.bench_sweep.empty()) bad(where, name, v, "expected at least one factor");
        } else if (name == "bench.variants") {
            std::istringstream is(v);
            std::string tok;
            s.bench_variants.clear();
            while (is >> tok) s.bench_variants.push_back(tok);
            if (s.bench_variants.empty()) bad(where, name, v, "expected at least one variant kind");
        } else if (name == "bench.repeats") s.bench_repeats = to_int(where, name, v);
        else if (name == "bench.samples") s.bench_samples = to_int(where, name, v);
        else if (name == "bench.reference-fraction") s.bench_reference_fraction = to_double(where, name, v);
        else if (name == "bench.reference-basis") {
            if (v == "smallest") s.bench_reference_global = false;
            else if (v == "global") s.bench_reference_global = true;
            else bad(where, name, v, "expected smallest or global");
        }
    }
    if (s.bench_repeats < 1) bad("scene", "bench.repeats", std::to_string(s.bench_repeats), "must be >= 1");
    if (s.bench_samples < 2) bad("scene", "bench.samples", std::to_string(s.bench_samples), "must be >= 2");
    if (!(s.bench_reference_fraction > 0 && s.bench_reference_fraction <= 0.5))
        bad("scene", "bench.reference-fraction", std::to_string(s.bench_reference_fraction), "must be in (0, 0.5]");
    if (s.realtime_step_cost > 0 && s.dt == 0) s.dt = s.realtime_step_cost;
    if (s.realtime_step_cost < 0) bad("scene", "time.realtime-step-cost", std::to_string(s.realtime_step_cost), "must be >= 0");
    if (!(s.duration > 0)) bad("scene", "time.duration", std::to_string(s.duration), "must be positive");
    if (s.projection_iterations < 1) bad("scene", "projection.max-iterations", std::to_string(s.projection_iterations), "must be >= 1");
    if (!(s.implicit_cg_tolerance > 0 && s.implicit_cg_tolerance < 1))
        bad("scene", "implicit.cg-tolerance", std::to_string(s.implicit_cg_tolerance), "must be in (0, 1)");
    if (s.implicit_cg_iterations < 1) bad("scene", "implicit.cg-max-iterations", std::to_string(s.implicit_cg_iterations), "must be >= 1");
    if (!(s.projection_tolerance > 0)) bad("scene", "projection.tolerance", std::to_string(s.projection_tolerance), "must be positive");
    if (s.output_every < 0) bad("scene", "output.every", std::to_string(s.output_every), "must be >= 0");
    if (s.threads < 0) bad("scene", "run.threads", std::to_string(s.threads), "must be >= 0");
    if (s.fixed_plane) {
        const auto& p = *s.fixed_plane;
        if (p[3] == 0 && p[4] == 0 && p[5] == 0) bad("scene", "fixed.plane", "...", "the normal must not be zero");
    }
    s.json = cli.count("json") > 0;
    s.quiet = cli.count("quiet") > 0;
    s.verbose = cli.count("verbose") > 0;
    s.bench_quick = cli.count("quick") > 0;
    if (s.mesh.empty() && !positional.empty() && tool == Tool::prep) s.mesh = positional;
    return s;
}

std::string describe(const Scene& s) {
    std::ostringstream os;
    os.precision(6);
    auto v3 = [](const std::array<double, 3>& a) {
        std::ostringstream o;
        o << a[0] << ' ' << a[1] << ' ' << a[2];
        return o.str();
    };
    os << "mesh.file = " << s.mesh.string() << '\n'
       << "material.young-modulus = " << s.material.young_modulus << '\n'
       << "material.poisson-ratio = " << s.material.poisson_ratio << '\n'
       << "material.density = " << s.material.density << '\n'
       << "time.dt = " << (s.dt > 0 ? std::to_string(s.dt) : std::string("auto")) << '\n'
       << "time.integrator = " << integrator_name(s.integrator) << '\n'
       << "time.damping = " << s.damping << '\n'
       << "time.safety = " << s.safety << '\n'
       << "time.duration = " << s.duration << '\n'
       << "bake.auto-filtered-fraction = " << s.auto_filtered_fraction << '\n'
       << "bake.treatment = " << treatment_name(s.treatment) << '\n'
       << "bake.selection = " << selection_name(s.selection) << '\n'
       << "bake.certify-margin = " << s.certify_margin << '\n'
       << "bake.reorient = " << (s.reorient ? "true" : "false") << '\n'
       << "loads.gravity = " << v3(s.gravity) << '\n'
       << "model.corotational = " << (s.corotational ? "true" : "false") << '\n'
       << "run.threads = " << s.threads << '\n';
    for (const auto& c : s.cuts) {
        os << (c.bounded ? "cut.plane-box = " : "cut.plane = ") << c.time << ' ' << c.plane[0] << ' ' << c.plane[1] << ' ' << c.plane[2] << ' ' << c.plane[3];
        if (c.bounded)
            for (double b : c.box) os << ' ' << b;
        os << '\n';
    }
    for (const auto& b : s.blade) {
        os << "cut.blade = " << b.time;
        for (double x : b.segment) os << ' ' << x;
        os << '\n';
    }
    if (!s.cuts.empty() || !s.blade.empty()) os << "cut.snap = " << s.cut_snap << '\n';
    return os.str();
}

std::vector<std::uint8_t> fixed_mask(const Scene& s, std::span<const double> points, std::span<const std::uint8_t> file_mask) {
    const std::size_t n = points.size() / 3;
    std::vector<std::uint8_t> mask(n, 0);
    if (file_mask.size() == n)
        for (std::size_t i = 0; i < n; ++i) mask[i] = file_mask[i] ? 1 : 0;
    // The box and the plane are selected by the runtime's own rule (runtime::select_fixed).
    auto select = [&](runtime::Selection how, const std::array<double, 6>& v) {
        runtime::FixedSet set;
        set.selection = how;
        set.a = {v[0], v[1], v[2]};
        set.b = {v[3], v[4], v[5]};
        auto picked = runtime::select_fixed(points, set);
        if (!picked.ok()) throw Exception("scene: fixed: " + picked.error().message);
        for (std::int32_t i : picked.value()) mask[static_cast<std::size_t>(i)] = 1;
    };
    if (s.fixed_box) select(runtime::Selection::box, *s.fixed_box);
    if (s.fixed_plane) select(runtime::Selection::half_space, *s.fixed_plane);
    for (auto i : s.fixed_nodes) {
        if (static_cast<std::size_t>(i) >= n)
            throw Exception("scene: fixed.nodes names node " + std::to_string(i) + " but the mesh has " + std::to_string(n) + " nodes");
        mask[static_cast<std::size_t>(i)] = 1;
    }
    for (const auto& l : s.loads)
        if (static_cast<std::size_t>(l.node) >= n)
            throw Exception("scene: loads.force names node " + std::to_string(l.node) + " but the mesh has " + std::to_string(n) + " nodes");
    return mask;
}

}  // namespace stab::tools
