// SPDX-License-Identifier: MIT
#include "scene.hpp"

#include "scene_keys.hpp"
#include "terminal.hpp"

#include <boost/program_options.hpp>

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

using scene_keys::Arity;
using scene_keys::bad;
using scene_keys::Key;

const char* tool_name(Tool tool) {
    return tool == Tool::prep ? "stab-prep" : tool == Tool::run ? "stab-run" : "stab-bench";
}

const char* usage(Tool tool) {
    switch (tool) {
        case Tool::prep:
            return "usage: stab-prep [options] mesh-file\nClassifies, filters and caches a tetrahedral mesh "
                   "for a fixed time step.\n";
        case Tool::run:
            return "usage: stab-run [options] (model.stab | scene-file)\n"
                   "Runs a baked model (or a scene, baking it first) and writes a ParaView .pvd series.\n";
        case Tool::bench:
            break;
    }
    return "usage: stab-bench [options] scene-file\nMeasures error against run time for the variants of a "
           "scene.\n";
}

/// The options Boost parses, all made from the key table: the general ones, every scene key
/// under its command-line name (with the help and default the table gives) and under its file
/// name, and the positional input.
struct Options {
    po::options_description general{"General"};
    po::options_description scene_cli{"Scene (also as '[section] key = value' in a scene file)"};
    po::options_description scene_file;
    po::options_description all;
    po::positional_options_description positional;
};

void describe_options(Tool tool, Options& o) {
    o.general.add_options()("help,h", "show this help")("version", "show the version")(
        "scene", po::value<std::string>(), "scene file (key = value, [sections]); command-line options win")(
        "json", "print the summary as one JSON object on stdout")("quiet,q", "print no summary")(
        "verbose,v", "print debug messages");
    if (tool == Tool::bench)
        o.general.add_options()("quick", "1 repeat, a short duration and a small sweep (for CI)");
    const Scene defaults = default_scene();
    for (const auto& k : scene_keys::table()) {
        const std::string help = scene_keys::help(k, defaults);
        const std::string file = k.file_key();
        if (k.arity == Arity::repeatable) {
            o.scene_cli.add_options()(k.cli, po::value<std::vector<std::string>>()->composing(),
                                      help.c_str());
            o.scene_file.add_options()(file.c_str(), po::value<std::vector<std::string>>()->composing(),
                                       help.c_str());
        } else {
            o.scene_cli.add_options()(k.cli, po::value<std::string>(), help.c_str());
            o.scene_file.add_options()(file.c_str(), po::value<std::string>(), help.c_str());
        }
    }
    po::options_description hidden;
    hidden.add_options()("input", po::value<std::string>(), "input");
    o.positional.add("input", 1);
    o.all.add(o.general).add(o.scene_cli).add(hidden);
}

/// True when `text` is one or more whitespace-separated numbers (a value of a vector option).
bool numbers_only(const std::string& text) {
    std::istringstream words(text);
    std::size_t count = 0;
    for (std::string w; words >> w; ++count) {
        char* end = nullptr;
        (void)std::strtod(w.c_str(), &end);
        if (end == w.c_str() || *end != '\0')
            return false;
    }
    return count > 0;
}

/// The options whose value is a list of numbers: on the command line each may take several
/// tokens (`--gravity 0 0 -9.81`) as well as one quoted string (`--gravity "0 0 -9.81"`).
bool is_vector_option(std::string_view cli) {
    for (const auto& k : scene_keys::table())
        if (k.arity != Arity::one && cli == k.cli)
            return true;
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
        const std::string name = arg.rfind("--", 0) == 0
                                     ? arg.substr(2, eq == std::string::npos ? std::string::npos : eq - 2)
                                     : "";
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
        while (i + 1 < argc && numbers_only(argv[i + 1]))
            value += std::string(" ") + argv[++i];
        out.push_back("--" + name + "=" + value);
    }
    return out;
}

po::variables_map read_command_line(Tool tool, int argc, const char* const* argv, const Options& o) {
    po::variables_map cli;
    try {
        po::store(po::command_line_parser(join_vector_values(argc, argv))
                      .options(o.all)
                      .positional(o.positional)
                      .run(),
                  cli);
        po::notify(cli);
    } catch (const po::error& e) {
        throw UsageError(std::string("command line: ") + e.what() + " (see " + tool_name(tool) + " --help)");
    }
    return cli;
}

/// The scene file: --scene, or the positional argument when it ends like one (it is then no
/// longer the positional input).
std::filesystem::path scene_file_named(const po::variables_map& cli, std::string& positional) {
    std::filesystem::path path;
    if (cli.count("scene"))
        path = cli["scene"].as<std::string>();
    const auto ext = std::filesystem::path(positional).extension().string();
    if (path.empty() && (ext == ".scene" || ext == ".ini" || ext == ".cfg")) {
        path = positional;
        positional.clear();
    }
    return path;
}

po::variables_map read_scene_file(const std::filesystem::path& path, const Options& o) {
    po::variables_map file;
    if (path.empty())
        return file;
    std::ifstream in(path);
    if (!in)
        throw Exception(path.string() + ": cannot open the scene file");
    try {
        po::store(po::parse_config_file(in, o.scene_file, false), file);
        po::notify(file);
    } catch (const po::error& e) {
        throw UsageError(path.string() + ": " + e.what());
    }
    return file;
}

/// Store every key given, in the table's order: a single value from the command line when
/// given there, else from the file; a repeatable key's values from the file, then the command
/// line's.
void apply_keys(Scene& s, const po::variables_map& cli, const po::variables_map& file,
                const std::filesystem::path& scene_path) {
    const std::string file_where = scene_path.string();
    const auto base = scene_path.empty() ? std::filesystem::path() : scene_path.parent_path();
    for (const auto& k : scene_keys::table()) {
        const std::string name = k.file_key();
        if (k.arity == Arity::repeatable) {
            if (file.count(name))
                for (const auto& v : file[name].as<std::vector<std::string>>())
                    k.store(s, k, {v, file_where, base});
            if (cli.count(k.cli))
                for (const auto& v : cli[k.cli].as<std::vector<std::string>>())
                    k.store(s, k, {v, "command line", base});
        } else if (cli.count(k.cli)) {
            k.store(s, k, {cli[k.cli].as<std::string>(), "command line", base});
        } else if (file.count(name)) {
            k.store(s, k, {file[name].as<std::string>(), file_where, base});
        }
    }
}

/// The ranges that a key's value alone cannot check when it is read, or that the tools refuse
/// before a library would (with the key's name).
void check_ranges(Scene& s) {
    const auto& b = s.bench;
    if (b.repeats < 1)
        bad("scene", "bench.repeats", std::to_string(b.repeats), "must be >= 1");
    if (b.samples < 2)
        bad("scene", "bench.samples", std::to_string(b.samples), "must be >= 2");
    if (!(b.reference_fraction > 0 && b.reference_fraction <= 0.5))
        bad("scene", "bench.reference-fraction", std::to_string(b.reference_fraction), "must be in (0, 0.5]");
    // realtime-step-cost stands in for a dt not given: the step that keeps up with real time
    if (s.realtime_step_cost > 0 && s.bake.dt == 0)
        s.bake.dt = s.runtime.dt = s.realtime_step_cost;
    if (s.realtime_step_cost < 0)
        bad("scene", "time.realtime-step-cost", std::to_string(s.realtime_step_cost), "must be >= 0");
    if (!(s.duration > 0))
        bad("scene", "time.duration", std::to_string(s.duration), "must be positive");
    const auto& r = s.runtime;
    if (r.projection.max_iterations < 1)
        bad("scene", "projection.max-iterations", std::to_string(r.projection.max_iterations),
            "must be >= 1");
    if (!(r.implicit.cg_tolerance > 0 && r.implicit.cg_tolerance < 1))
        bad("scene", "implicit.cg-tolerance", std::to_string(r.implicit.cg_tolerance), "must be in (0, 1)");
    if (r.implicit.cg_max_iterations < 1)
        bad("scene", "implicit.cg-max-iterations", std::to_string(r.implicit.cg_max_iterations),
            "must be >= 1");
    if (!(r.projection.tolerance > 0))
        bad("scene", "projection.tolerance", std::to_string(r.projection.tolerance), "must be positive");
    if (s.output.every < 0)
        bad("scene", "output.every", std::to_string(s.output.every), "must be >= 0");
    if (r.threads < 0)
        bad("scene", "run.threads", std::to_string(r.threads), "must be >= 0");
}

}  // namespace

void set_treatment(Scene& s, Treatment treatment) {
    s.bake.treatment = treatment;
    if (treatment == Treatment::hybrid)
        s.bake.selection = FilterSelection::certified;
    if (treatment == Treatment::class_constraints)  // the paper's method, whole
        s.bake.selection = FilterSelection::element_bound;
}

Scene default_scene() {
    Scene s;
    for (const auto& k : scene_keys::table())
        if (k.tool_default)
            k.store(s, k, {k.tool_default, "default", {}});
    return s;
}

std::string help_text(Tool tool) {
    Options o;
    describe_options(tool, o);
    std::ostringstream os;
    os << usage(tool) << '\n' << o.general << '\n' << o.scene_cli << '\n';
    return os.str();
}

std::string integrator_name(Integrator i) {
    switch (i) {
        case Integrator::stormer_verlet:
            return "stormer-verlet";
        case Integrator::fourth_order:
            return "fourth-order";
        case Integrator::backward_euler:
            return "backward-euler";
        case Integrator::symplectic_euler:
            break;
    }
    return "symplectic-euler";
}

std::optional<Scene> parse_command_line(Tool tool, int argc, const char* const* argv,
                                        std::string& positional) {
    Options o;
    describe_options(tool, o);
    const auto cli = read_command_line(tool, argc, argv, o);
    if (cli.count("help")) {
        std::cout << help_text(tool);
        return std::nullopt;
    }
    if (cli.count("version")) {
        std::cout << tool_name(tool) << ' ' << STAB_VERSION << '\n';
        return std::nullopt;
    }

    Scene s = default_scene();
    positional = cli.count("input") ? cli["input"].as<std::string>() : std::string();
    const auto scene_path = scene_file_named(cli, positional);
    const auto file = read_scene_file(scene_path, o);
    s.scene_file = scene_path;
    apply_keys(s, cli, file, scene_path);
    check_ranges(s);
    s.output.json = cli.count("json") > 0;
    s.output.quiet = cli.count("quiet") > 0;
    s.output.verbose = cli.count("verbose") > 0;
    s.bench.quick = cli.count("quick") > 0;
    if (s.mesh.empty() && !positional.empty() && tool == Tool::prep)
        s.mesh = positional;
    return s;
}

std::string describe(const Scene& s) {
    // every key that has a value to show, as a scene file would hold it, and the events given
    std::ostringstream os;
    os << "mesh.file = " << s.mesh.string() << '\n';
    for (const auto& k : scene_keys::table())
        if (k.show)
            os << k.file_key() << " = " << k.show(s) << '\n';
    auto numbers = [&](const auto& list) {
        for (double x : list)
            os << ' ' << scene_keys::format_number(x);
    };
    for (const auto& c : s.runtime.cuts) {
        os << (c.plane.bounded ? "cut.plane-box = " : "cut.plane = ") << scene_keys::format_number(c.time);
        numbers(c.plane.normal);
        os << ' ' << scene_keys::format_number(c.plane.offset);
        if (c.plane.bounded) {
            numbers(c.plane.box_min);
            numbers(c.plane.box_max);
        }
        os << '\n';
    }
    for (const auto& b : s.runtime.blade) {
        os << "cut.blade = " << scene_keys::format_number(b.time);
        numbers(b.a);
        numbers(b.b);
        os << '\n';
    }
    return os.str();
}

std::vector<std::uint8_t> fixed_mask(const Scene& s, std::span<const double> points,
                                     std::span<const std::uint8_t> file_mask) {
    const std::size_t n = points.size() / 3;
    std::vector<std::uint8_t> mask(n, 0);
    if (file_mask.size() == n)
        for (std::size_t i = 0; i < n; ++i)
            mask[i] = file_mask[i] ? 1 : 0;
    // The box and the plane are selected by the runtime's own rule (runtime::select_fixed); the
    // node list is checked here, so that the message names the scene's key.
    for (const auto& set : s.runtime.fixed) {
        if (set.selection == runtime::Selection::model_mask)
            continue;  // the mask being made
        if (set.selection == runtime::Selection::nodes) {
            for (auto i : set.nodes) {
                if (static_cast<std::size_t>(i) >= n)
                    throw Exception("scene: fixed.nodes names node " + std::to_string(i) +
                                    " but the mesh has " + std::to_string(n) + " nodes");
                mask[static_cast<std::size_t>(i)] = 1;
            }
            continue;
        }
        auto picked = runtime::select_fixed(points, set);
        if (!picked.ok())
            throw Exception("scene: fixed: " + picked.error().message);
        for (std::int32_t i : picked.value())
            mask[static_cast<std::size_t>(i)] = 1;
    }
    for (const auto& l : s.runtime.loads)
        if (static_cast<std::size_t>(l.node) >= n)
            throw Exception("scene: loads.force names node " + std::to_string(l.node) + " but the mesh has " +
                            std::to_string(n) + " nodes");
    return mask;
}

}  // namespace stab::tools
