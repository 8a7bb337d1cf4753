// SPDX-License-Identifier: MIT
// The tools' scene keys (tools/common/scene_keys.hpp): a default tools scene is the libraries'
// defaults except for the overrides the key table names, and the help text lists every key
// with the default a run actually uses.

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <optional>
#include <sstream>
#include <set>
#include <string>
#include <vector>

#include "scene.hpp"
#include "scene_keys.hpp"
#include "stab/core/error.hpp"

using namespace stab;
namespace keys = stab::tools::scene_keys;

namespace {

/// Runs of white space as one space: Boost wraps the help at 80 columns.
std::string squeeze(const std::string& text) {
    std::string out;
    for (char ch : text) {
        const bool space = std::isspace(static_cast<unsigned char>(ch)) != 0;
        if (space && !out.empty() && out.back() == ' ')
            continue;
        out += space ? ' ' : ch;
    }
    return out;
}

void expect_same(const runtime::Scene& a, const runtime::Scene& b) {
    EXPECT_EQ(a.integrator, b.integrator);
    EXPECT_EQ(a.dt, b.dt);
    EXPECT_EQ(a.force_dt, b.force_dt);
    EXPECT_EQ(a.damping, b.damping);
    EXPECT_EQ(a.gravity, b.gravity);
    EXPECT_EQ(a.weigh_added_mass, b.weigh_added_mass);
    EXPECT_EQ(a.fixed.size(), b.fixed.size());
    EXPECT_EQ(a.loads.size(), b.loads.size());
    EXPECT_EQ(a.initial_velocity, b.initial_velocity);
    EXPECT_EQ(a.initial_angular_velocity, b.initial_angular_velocity);
    EXPECT_EQ(a.corotational, b.corotational);
    EXPECT_EQ(a.rotation_iterations, b.rotation_iterations);
    EXPECT_EQ(a.filtered_treatment, b.filtered_treatment);
    EXPECT_EQ(a.implicit.scheme, b.implicit.scheme);
    EXPECT_EQ(a.implicit.solver, b.implicit.solver);
    EXPECT_EQ(a.implicit.cg_tolerance, b.implicit.cg_tolerance);
    EXPECT_EQ(a.implicit.cg_max_iterations, b.implicit.cg_max_iterations);
    EXPECT_EQ(a.selective_mass.elements, b.selective_mass.elements);
    EXPECT_EQ(a.selective_mass.beta, b.selective_mass.beta);
    EXPECT_EQ(a.selective_mass.cg_tolerance, b.selective_mass.cg_tolerance);
    EXPECT_EQ(a.selective_mass.cg_max_iterations, b.selective_mass.cg_max_iterations);
    EXPECT_EQ(a.backward_euler.cg_tolerance, b.backward_euler.cg_tolerance);
    EXPECT_EQ(a.backward_euler.cg_max_iterations, b.backward_euler.cg_max_iterations);
    EXPECT_EQ(a.projection.tolerance, b.projection.tolerance);
    EXPECT_EQ(a.projection.max_iterations, b.projection.max_iterations);
    EXPECT_EQ(a.projection.regularization, b.projection.regularization);
    EXPECT_EQ(a.projection.factorization, b.projection.factorization);
    EXPECT_EQ(a.projection.dense_limit, b.projection.dense_limit);
    EXPECT_EQ(a.projection.reuse_factorization, b.projection.reuse_factorization);
    EXPECT_EQ(a.projection.refactor_ratio, b.projection.refactor_ratio);
    EXPECT_EQ(a.health.energy_factor, b.health.energy_factor);
    EXPECT_EQ(a.health.energy_floor, b.health.energy_floor);
    EXPECT_EQ(a.health.check_interval, b.health.check_interval);
    EXPECT_EQ(a.threads, b.threads);
    EXPECT_EQ(a.cuts.size(), b.cuts.size());
    EXPECT_EQ(a.blade.size(), b.blade.size());
    EXPECT_EQ(a.cut.snap, b.cut.snap);
    EXPECT_EQ(a.cut.filter, b.cut.filter);
}

void expect_same(const bake::Settings& a, const bake::Settings& b) {
    EXPECT_EQ(a.material.young_modulus, b.material.young_modulus);
    EXPECT_EQ(a.material.poisson_ratio, b.material.poisson_ratio);
    EXPECT_EQ(a.material.density, b.material.density);
    EXPECT_EQ(a.dt, b.dt);
    EXPECT_EQ(a.integrator, b.integrator);
    EXPECT_EQ(a.damping, b.damping);
    EXPECT_EQ(a.safety, b.safety);
    EXPECT_EQ(a.auto_step.filtered_fraction, b.auto_step.filtered_fraction);
    EXPECT_EQ(a.thresholds.short_edge_ratio, b.thresholds.short_edge_ratio);
    EXPECT_EQ(a.thresholds.flat_dihedral_deg, b.thresholds.flat_dihedral_deg);
    EXPECT_EQ(a.thresholds.sharp_dihedral_deg, b.thresholds.sharp_dihedral_deg);
    EXPECT_EQ(a.thresholds.small_size_ratio, b.thresholds.small_size_ratio);
    EXPECT_EQ(a.treatment, b.treatment);
    EXPECT_EQ(a.selection, b.selection);
    EXPECT_EQ(a.certify_margin, b.certify_margin);
    EXPECT_EQ(a.certify_max_elements, b.certify_max_elements);
    EXPECT_EQ(a.hybrid_mass_limit, b.hybrid_mass_limit);
    EXPECT_EQ(a.lanczos.tolerance, b.lanczos.tolerance);
    EXPECT_EQ(a.lanczos.subspace, b.lanczos.subspace);
    EXPECT_EQ(a.lanczos.max_restarts, b.lanczos.max_restarts);
    EXPECT_EQ(a.threads, b.threads);
}

std::optional<tools::Scene> parse(std::vector<const char*> args) {
    args.insert(args.begin(), "stab-run");
    std::string positional;
    return tools::parse_command_line(tools::Tool::run, static_cast<int>(args.size()), args.data(),
                                     positional);
}

}  // namespace

// The libraries' defaults, with exactly the overrides the key table documents applied.
TEST(SceneKeys, DefaultsAreTheLibrariesBarTheDocumentedOverrides) {
    const tools::Scene tool = tools::default_scene();

    runtime::Scene runtime_expected;
    runtime_expected.threads = 0;  // run.threads: the tools use every core
    expect_same(tool.runtime, runtime_expected);

    bake::Settings bake_expected;
    bake_expected.treatment = Treatment::implicit;         // bake.treatment: the most accurate, measured
    bake_expected.selection = FilterSelection::certified;  // bake.selection: fewest filtered, measured
    bake_expected.certify_max_elements = 500000;           // bake.certify-max-elements: the bake's cost
    expect_same(tool.bake, bake_expected);

    EXPECT_EQ(tool.validate.reorient, bake::ValidateOptions{}.reorient);
    EXPECT_EQ(tool.validate.min_relative_volume, bake::ValidateOptions{}.min_relative_volume);

    // A value-initialised tools scene is the libraries' own, overrides and all left out.
    const tools::Scene plain{};
    expect_same(plain.runtime, runtime::Scene{});
    expect_same(plain.bake, bake::Settings{});
}

// The overrides are the four named above, each with a reason; every other key shows the
// library's default.
TEST(SceneKeys, OnlyTheDocumentedKeysOverrideTheLibrary) {
    const tools::Scene tool = tools::default_scene();
    const tools::Scene library{};
    std::set<std::string> overriding;
    for (const auto& k : keys::table()) {
        if (k.tool_default) {
            overriding.insert(k.file_key());
            ASSERT_NE(k.why, nullptr) << k.file_key();
            ASSERT_NE(k.show, nullptr) << k.file_key();
            EXPECT_NE(k.show(tool), k.show(library))
                << k.file_key() << ": an override equal to the library's default";
            EXPECT_EQ(k.show(tool), k.tool_default) << k.file_key();
        } else if (k.show) {
            EXPECT_EQ(k.show(tool), k.show(library))
                << k.file_key() << " differs from the library without saying so";
        }
    }
    EXPECT_EQ(overriding, (std::set<std::string>{"bake.certify-max-elements", "bake.selection",
                                                 "bake.treatment", "run.threads"}));
}

// The defaults that the help text once named wrongly are the runtime's.
TEST(SceneKeys, DriftedDefaultsAreTheRuntimes) {
    const tools::Scene tool = tools::default_scene();
    EXPECT_EQ(tool.runtime.projection.tolerance, runtime::ProjectionSettings{}.tolerance);
    EXPECT_EQ(tool.runtime.projection.max_iterations, runtime::ProjectionSettings{}.max_iterations);
    EXPECT_EQ(tool.runtime.implicit.solver, runtime::ImplicitSolver::automatic);
    const auto help = squeeze(tools::help_text(tools::Tool::run));
    EXPECT_NE(help.find("automatic | cg | cholmod (automatic: CG, measured faster, and CHOLMOD if CG fails) "
                        "(default automatic)"),
              std::string::npos)
        << help;
    EXPECT_NE(help.find("largest relative violation (default " +
                        keys::format_number(runtime::ProjectionSettings{}.tolerance) + ")"),
              std::string::npos);
    EXPECT_NE(help.find("iteration cap per step (default " +
                        std::to_string(runtime::ProjectionSettings{}.max_iterations) + ")"),
              std::string::npos);
}

// Every key is in every tool's help, under its option, with the default a run starts from.
TEST(SceneKeys, HelpListsEveryKeyWithItsDefault) {
    const tools::Scene defaults = tools::default_scene();
    for (auto tool : {tools::Tool::prep, tools::Tool::run, tools::Tool::bench}) {
        const auto help = squeeze(tools::help_text(tool));
        for (const auto& k : keys::table()) {
            const auto option = help.find("--" + std::string(k.cli) + " ");
            ASSERT_NE(option, std::string::npos) << k.cli;
            const auto text = squeeze(keys::help(k, defaults));
            EXPECT_NE(help.find(text, option), std::string::npos)
                << k.file_key() << ": '" << text << "' not in\n"
                << help;
            if (k.show) {
                EXPECT_NE(text.find("(default " + k.show(defaults)), std::string::npos) << text;
                if (k.tool_default) {
                    EXPECT_NE(text.find("the library's: " + k.show(tools::Scene{})), std::string::npos)
                        << text;
                }
            }
        }
    }
}

// A key shared by the bake and the run is stored in both, so the model and its run agree.
TEST(SceneKeys, SharedKeysReachTheBakeAndTheRun) {
    const auto s = parse({"--dt", "0.002", "--integrator", "stormer-verlet", "--damping", "0.5", "--threads",
                          "2", "--implicit-solver", "cg", "--projection-tolerance", "1e-6"});
    ASSERT_TRUE(s);
    EXPECT_EQ(s->bake.dt, 0.002);
    EXPECT_EQ(s->runtime.dt, 0.002);
    EXPECT_EQ(s->bake.integrator, Integrator::stormer_verlet);
    EXPECT_EQ(s->runtime.integrator, Integrator::stormer_verlet);
    EXPECT_EQ(s->bake.damping, 0.5);
    EXPECT_EQ(s->runtime.damping, 0.5);
    EXPECT_EQ(s->bake.threads, 2);
    EXPECT_EQ(s->runtime.threads, 2);
    EXPECT_EQ(s->runtime.implicit.solver, runtime::ImplicitSolver::cg);
    EXPECT_EQ(s->runtime.projection.tolerance, 1e-6);
    // the default shown is a value the parser takes
    const auto automatic = parse({"--implicit-solver", "automatic"});
    ASSERT_TRUE(automatic);
    EXPECT_EQ(automatic->runtime.implicit.solver, runtime::ImplicitSolver::automatic);
}

// The paper's method is one option away: class-constraints brings the element-bound selection
// with it, hybrid the certified one, and a selection given beside either wins.
TEST(SceneKeys, TreatmentsBringTheirSelectionAndAGivenSelectionWins) {
    const auto paper = parse({"--treatment", "class-constraints"});
    ASSERT_TRUE(paper);
    EXPECT_EQ(paper->bake.selection, FilterSelection::element_bound);
    const auto hybrid = parse({"--selection", "element-bound", "--treatment", "hybrid"});
    ASSERT_TRUE(hybrid);
    EXPECT_EQ(hybrid->bake.selection, FilterSelection::element_bound);
    const auto given = parse({"--selection", "certified", "--treatment", "class-constraints"});
    ASSERT_TRUE(given);
    EXPECT_EQ(given->bake.selection, FilterSelection::certified);
    const auto implicit = parse({"--treatment", "implicit"});
    ASSERT_TRUE(implicit);
    EXPECT_EQ(implicit->bake.selection, FilterSelection::certified);  // the tools' default stays
    const auto any = parse({"--certify-max-elements", "0"});
    ASSERT_TRUE(any);
    EXPECT_EQ(any->bake.certify_max_elements, 0u);
    for (const char* bad : {"-1", "2.5", "many"}) {
        try {
            parse({"--certify-max-elements", bad});
            ADD_FAILURE() << bad << " was taken";
        } catch (const stab::Exception& e) {
            EXPECT_NE(std::string(e.what()).find("certify-max-elements"), std::string::npos) << e.what();
        }
    }
}

// The fixed sets are the runtime's: the model's mask first, then box, plane and nodes, all on
// the fixed velocity's path; without a [fixed] key the runtime's default (the baked mask).
TEST(SceneKeys, FixedSetsAreTheRuntimes) {
    const auto none = parse({});
    ASSERT_TRUE(none);
    EXPECT_TRUE(none->runtime.fixed.empty());
    const auto s = parse({"--fixed-nodes", "3", "4", "--fixed-box", "0", "0", "0", "1", "1", "1",
                          "--fixed-velocity", "0", "0", "-1"});
    ASSERT_TRUE(s);
    const auto& f = s->runtime.fixed;
    ASSERT_EQ(f.size(), 3u);
    EXPECT_EQ(f[0].selection, runtime::Selection::model_mask);
    EXPECT_EQ(f[1].selection, runtime::Selection::box);
    EXPECT_EQ(f[1].b, (runtime::Vec3d{1, 1, 1}));
    EXPECT_EQ(f[2].selection, runtime::Selection::nodes);
    EXPECT_EQ(f[2].nodes, (std::vector<std::int32_t>{3, 4}));
    for (const auto& set : f)
        EXPECT_EQ(set.path.velocity, (runtime::Vec3d{0, 0, -1}));
}

// Every value `show` writes is one the parser reads back to the same value.
TEST(SceneKeys, ShownValuesParseBack) {
    tools::Scene changed = tools::default_scene();
    changed.bake.material.young_modulus = 2.5e5;
    changed.runtime.projection.tolerance = 3e-7;
    changed.runtime.implicit.scheme = runtime::ImplicitScheme::trapezoidal;
    changed.runtime.implicit.preconditioner = runtime::ImplicitPreconditioner::capacitance;
    changed.bench.reference_global = true;
    changed.bake.dt = changed.runtime.dt = 1e-3;
    for (const auto& k : keys::table()) {
        if (!k.show)
            continue;
        tools::Scene s = tools::default_scene();
        k.store(s, k, {k.show(changed), "test", {}});
        EXPECT_EQ(k.show(s), k.show(changed)) << k.file_key();
    }
}

namespace {

/// The cells of the Markdown table rows of `file` (docs/...), each row's cells trimmed.
std::vector<std::vector<std::string>> table_rows(const std::string& file) {
    std::ifstream in(std::string(STAB_SOURCE_DIR) + "/" + file);
    std::vector<std::vector<std::string>> rows;
    for (std::string line; std::getline(in, line);) {
        if (line.rfind("| ", 0) != 0)
            continue;
        std::vector<std::string> cells;
        std::stringstream ss(line.substr(1));
        for (std::string cell; std::getline(ss, cell, '|');) {
            const auto a = cell.find_first_not_of(' '), b = cell.find_last_not_of(' ');
            cells.push_back(a == std::string::npos ? "" : cell.substr(a, b - a + 1));
        }
        rows.push_back(cells);
    }
    return rows;
}

std::string without_backticks(std::string s) {
    s.erase(std::remove(s.begin(), s.end(), '`'), s.end());
    return s;
}

}  // namespace

// The docs' tables of keys name every key of the table, with its option and the default the
// tools start from: docs/scene-files.md the scene keys, docs/stab-bench.md the [bench] ones.
TEST(SceneKeys, DocsListEveryKeyWithItsDefault) {
    const tools::Scene defaults = tools::default_scene();
    const auto scene_rows = table_rows("docs/scene-files.md");
    const auto bench_rows = table_rows("docs/stab-bench.md");
    ASSERT_FALSE(scene_rows.empty());
    ASSERT_FALSE(bench_rows.empty());
    for (const auto& k : keys::table()) {
        const std::string option = "`--" + std::string(k.cli);
        std::string shown_default;
        bool found = false;
        if (std::string(k.section) == "bench") {
            for (const auto& r : bench_rows)
                if (r.size() >= 3 && r[0].rfind(option, 0) == 0) {
                    found = true;
                    shown_default = without_backticks(r[1]);
                }
        } else {
            for (const auto& r : scene_rows)
                if (r.size() >= 5 && r[0] == k.section && r[1] == k.name) {
                    found = true;
                    EXPECT_NE(r[2].find(option + "`"), std::string::npos)
                        << k.file_key() << ": option column '" << r[2] << "'";
                    shown_default = without_backticks(r[3]);
                }
        }
        ASSERT_TRUE(found) << k.file_key() << " is not in the docs' table";
        if (k.show) {
            EXPECT_EQ(shown_default.rfind(k.show(defaults), 0), 0u)
                << k.file_key() << ": the docs say '" << shown_default << "', the tools start from '"
                << k.show(defaults) << "'";
        }
    }
}
