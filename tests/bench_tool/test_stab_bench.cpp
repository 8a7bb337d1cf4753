// SPDX-License-Identifier: MIT
// stab-bench end to end: a --quick run on the wedge sample writes the documented CSV, the
// reference is stable and the unfiltered model at the method's Δt diverges.
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "../tools/run_tool.hpp"

namespace {

using stab::test::run_tool;

std::vector<std::string> split_csv_line(const std::string& line) {
    std::vector<std::string> f(1);
    bool quoted = false;
    for (std::size_t i = 0; i < line.size(); ++i) {
        const char c = line[i];
        if (quoted) {
            if (c == '"' && i + 1 < line.size() && line[i + 1] == '"')
                f.back() += '"', ++i;
            else if (c == '"')
                quoted = false;
            else
                f.back() += c;
        } else if (c == '"')
            quoted = true;
        else if (c == ',')
            f.emplace_back();
        else
            f.back() += c;
    }
    return f;
}

// The documented columns of bench.csv (docs/stab-bench.md), in order.
const std::vector<std::string> documented = {"variant",
                                             "kind",
                                             "sweep_factor",
                                             "dt_s",
                                             "dt_over_element_critical",
                                             "dt_over_global_critical",
                                             "status",
                                             "detail",
                                             "steps",
                                             "trajectory_error",
                                             "final_error",
                                             "energy_drift",
                                             "max_violation",
                                             "inverted_elements",
                                             "filtered_elements",
                                             "constraints",
                                             "projection_iterations_per_step",
                                             "projection_not_converged_steps",
                                             "added_mass_percent",
                                             "seconds_per_step",
                                             "seconds_per_simulated_second",
                                             "speedup_vs_unfiltered_global",
                                             "speedup_vs_unfiltered_element",
                                             "repeats",
                                             "seconds_per_step_min",
                                             "seconds_per_step_max",
                                             "certificate",
                                             "on_front"};

class StabBench : public stab::test::TempDirTest {};

TEST_F(StabBench, QuickRunOnTheWedgeSample) {
    const std::string scene = std::string(STAB_SOURCE_DIR) + "/samples/wedges/wedges.scene";
    const auto r = run_tool(STAB_BENCH_EXE,
                            "'" + scene + "' --quick --duration 0.1 --samples 20 --threads 1 --output-dir '" +
                                dir().string() + "'");
    ASSERT_EQ(r.status, 0) << r.err << r.out;
    EXPECT_NE(r.out.find("Reference check"), std::string::npos) << r.out;

    std::ifstream in(dir() / "bench.csv");
    ASSERT_TRUE(in);
    std::string line;
    ASSERT_TRUE(std::getline(in, line));
    EXPECT_EQ(split_csv_line(line), documented);
    std::map<std::string, std::map<std::string, std::string>> rows;
    while (std::getline(in, line)) {
        const auto f = split_csv_line(line);
        ASSERT_EQ(f.size(), documented.size()) << line;
        for (std::size_t i = 0; i < f.size(); ++i)
            rows[f[0]][documented[i]] = f[i];
    }
    ASSERT_TRUE(rows.count("reference"));
    EXPECT_EQ(rows["reference"]["status"], "ok");
    EXPECT_EQ(rows["reference_half"]["status"], "ok");
    EXPECT_LT(std::stod(rows["reference_half"]["trajectory_error"]), 1e-2);
    ASSERT_TRUE(rows.count("unfiltered_method_dt"));
    EXPECT_EQ(rows["unfiltered_method_dt"]["status"], "diverged");
    EXPECT_EQ(rows["unfiltered_method_dt"]["trajectory_error"], "");
    // The method itself is stable at its Δt and its constraints hold.
    EXPECT_EQ(rows["method"]["status"], "ok");
    EXPECT_GT(std::stoll(rows["method"]["constraints"]), 0);
    EXPECT_FALSE(rows["method"]["trajectory_error"].empty());
    EXPECT_EQ(rows["mass_scaling"]["status"], "ok");
    EXPECT_GT(std::stod(rows["mass_scaling"]["added_mass_percent"]), 0.0);
    // Every rival finishes at the scene's Δt, and the mass-scaling ones are certified by Lanczos.
    for (const char* rival :
         {"mass_scaling", "mass_scaling_weighted", "selective_mass_scaling", "backward_euler"}) {
        EXPECT_EQ(rows[rival]["status"], "ok") << rival << ": " << rows[rival]["detail"];
        EXPECT_FALSE(rows[rival]["trajectory_error"].empty()) << rival;
    }
    for (const char* rival : {"mass_scaling", "mass_scaling_weighted", "selective_mass_scaling"})
        EXPECT_LE(std::stod(rows[rival]["certificate"]), 1.0 + 1e-9) << rival;
    EXPECT_GT(std::stod(rows["selective_mass_scaling"]["projection_iterations_per_step"]), 0.0);
    EXPECT_GT(std::stod(rows["backward_euler"]["projection_iterations_per_step"]), 0.0);
    std::size_t on_front = 0;
    for (auto& [name, row] : rows) {
        on_front += row["on_front"] == "1";
        if (row["on_front"] == "1") {
            EXPECT_EQ(row["status"], "ok") << name;
        }
    }
    EXPECT_GE(on_front, 1u);

    // The speed-up columns are the baselines' time per simulated second over the row's (both
    // columns printed to 6 significant digits, so equal to about 1e-5).
    const double element = std::stod(rows["unfiltered_element"]["seconds_per_simulated_second"]);
    const double global = std::stod(rows["unfiltered_global"]["seconds_per_simulated_second"]);
    std::size_t checked = 0;
    for (auto& [name, row] : rows) {
        if (row["status"] != "ok") {
            EXPECT_EQ(row["speedup_vs_unfiltered_element"], "") << name;
            EXPECT_EQ(row["speedup_vs_unfiltered_global"], "") << name;
            continue;
        }
        const double t = std::stod(row["seconds_per_simulated_second"]);
        EXPECT_NEAR(std::stod(row["speedup_vs_unfiltered_element"]), element / t, 2e-5 * element / t) << name;
        EXPECT_NEAR(std::stod(row["speedup_vs_unfiltered_global"]), global / t, 2e-5 * global / t) << name;
        ++checked;
    }
    EXPECT_GE(checked, 8u);
    EXPECT_NE(r.out.find("Speed-up per simulated second"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("| method ÷ elem | method ÷ glob |"), std::string::npos) << r.out;

    for (const char* f : {"bench.md", "bench.svg"})
        EXPECT_TRUE(std::filesystem::exists(dir() / f)) << f;
    std::ifstream svg(dir() / "bench.svg");
    std::stringstream ss;
    ss << svg.rdbuf();
    EXPECT_NE(ss.str().find("<svg"), std::string::npos);
    EXPECT_NE(ss.str().find("</svg>"), std::string::npos);
    // Hollow (final-state) markers are unfilled, so that a filled one at the same place shows:
    // the only white fill is the background.
    const std::string text = ss.str();
    std::size_t whites = 0;
    for (auto at = text.find("fill=\"white\""); at != std::string::npos;
         at = text.find("fill=\"white\"", at + 1))
        ++whites;
    EXPECT_EQ(whites, 1u);
}

TEST_F(StabBench, ReferenceBasisGlobalTakesAFractionOfTheGlobalCriticalStep) {
    const std::string scene = std::string(STAB_SOURCE_DIR) + "/samples/wedges/wedges.scene";
    const auto r =
        run_tool(STAB_BENCH_EXE, "'" + scene +
                                     "' --quick --duration 0.05 --samples 10 --sweep 10 --threads 1 "
                                     "--reference-basis global --reference-fraction 0.1 --output-dir '" +
                                     dir().string() + "'");
    ASSERT_EQ(r.status, 0) << r.err << r.out;
    EXPECT_NE(r.out.find("reference-fraction × the global critical step"), std::string::npos) << r.out;
    std::ifstream in(dir() / "bench.csv");
    std::string line;
    ASSERT_TRUE(std::getline(in, line));
    ASSERT_TRUE(std::getline(in, line));
    const auto f = split_csv_line(line);
    ASSERT_EQ(f.size(), documented.size());
    EXPECT_EQ(f[0], "reference");
    EXPECT_NEAR(std::stod(f[5]), 0.1, 1e-6);  // dt_over_global_critical
    EXPECT_EQ(f[6], "ok");
}

TEST_F(StabBench, BadOptionsExitWithUsage) {
    const std::string scene = std::string(STAB_SOURCE_DIR) + "/samples/wedges/wedges.scene";
    EXPECT_EQ(run_tool(STAB_BENCH_EXE, "'" + scene + "' --repeats 0").status, 2);
    EXPECT_EQ(run_tool(STAB_BENCH_EXE, "'" + scene + "' --sweep '2 -1'").status, 2);
    EXPECT_EQ(run_tool(STAB_BENCH_EXE, "").status, 2);
    const auto basis = run_tool(STAB_BENCH_EXE, "'" + scene + "' --reference-basis element");
    EXPECT_EQ(basis.status, 2);
    EXPECT_NE(basis.err.find("expected smallest or global"), std::string::npos) << basis.err;
}

}  // namespace
