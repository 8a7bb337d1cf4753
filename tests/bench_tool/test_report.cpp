// SPDX-License-Identifier: MIT
// stab-bench's report: the speed-ups per simulated second over the two unfiltered baselines and
// the Markdown table that sets them out at each Δt of the sweep.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "report.hpp"

namespace {

using stab::bench::Row;

Row row(const std::string& variant, const std::string& kind, double dt, double seconds_per_step,
        const std::string& status = "ok") {
    Row r;
    r.variant = variant;
    r.kind = kind;
    r.dt = dt;
    r.dt_over_element_critical = dt / 1e-4;
    r.dt_over_global_critical = dt / 4e-4;
    r.status = status;
    r.seconds_per_step = seconds_per_step;
    r.seconds_per_simulated_second = seconds_per_step / dt;
    return r;
}

// Baselines: unfiltered at Δt_elem = 0.09 ms, 1 ms a step (11.1 s per simulated second), and at
// Δt_glob = 0.36 ms, 1 ms a step (2.78 s); the method at 0.9 ms, 3 ms a step (3.33 s), at
// 0.18 ms 1 ms a step (5.56 s); mass scaling at 0.9 ms 1 ms a step (1.11 s).
std::vector<Row> table() {
    return {row("reference", "reference", 1e-5, 1e-3),
            row("unfiltered_global", "unfiltered_global", 3.6e-4, 1e-3),
            row("unfiltered_element", "unfiltered_element", 9e-5, 1e-3),
            row("unfiltered_method_dt", "unfiltered_method_dt", 9e-4, 1e-3, "diverged"),
            row("method", "method", 9e-4, 3e-3),
            row("method_x2", "method", 1.8e-4, 1e-3),
            row("mass_scaling", "mass_scaling", 9e-4, 1e-3),
            row("mass_scaling_x2", "mass_scaling", 1.8e-4, 1e-3, "diverged")};
}

TEST(BenchSpeedup, IsTheRatioOfTheBaselinesTimePerSimulatedSecondToTheRows) {
    auto rows = table();
    stab::bench::add_speedups(rows);
    const double element = rows[2].seconds_per_simulated_second,
                 global = rows[1].seconds_per_simulated_second;
    for (const Row& r : rows) {
        if (r.status != "ok") {
            EXPECT_TRUE(std::isnan(r.speedup_vs_unfiltered_element)) << r.variant;
            EXPECT_TRUE(std::isnan(r.speedup_vs_unfiltered_global)) << r.variant;
            continue;
        }
        EXPECT_DOUBLE_EQ(r.speedup_vs_unfiltered_element, element / r.seconds_per_simulated_second)
            << r.variant;
        EXPECT_DOUBLE_EQ(r.speedup_vs_unfiltered_global, global / r.seconds_per_simulated_second)
            << r.variant;
    }
    // The baselines against themselves, and a value worked by hand: (1 ms / 0.09 ms) / (3 ms / 0.9 ms) =
    // 10/3.
    EXPECT_DOUBLE_EQ(rows[2].speedup_vs_unfiltered_element, 1.0);
    EXPECT_DOUBLE_EQ(rows[1].speedup_vs_unfiltered_global, 1.0);
    EXPECT_NEAR(rows[4].speedup_vs_unfiltered_element, 10.0 / 3.0, 1e-12);
    EXPECT_NEAR(rows[4].speedup_vs_unfiltered_global, 2.5 / 3.0, 1e-12);
}

TEST(BenchSpeedup, ABaselineThatDidNotFinishGivesNoSpeedup) {
    auto rows = table();
    rows[2].status = "diverged";
    stab::bench::add_speedups(rows);
    EXPECT_TRUE(std::isnan(rows[4].speedup_vs_unfiltered_element));
    EXPECT_FALSE(std::isnan(rows[4].speedup_vs_unfiltered_global));
    const std::string md = stab::bench::speedup_table(rows);
    EXPECT_NE(md.find("`unfiltered_element` (did not finish: no speed-up)"), std::string::npos) << md;
}

TEST(BenchSpeedup, TheTableHasALinePerStepAndTwoColumnsPerStabilisedKind) {
    auto rows = table();
    stab::bench::add_speedups(rows);
    const std::string md = stab::bench::speedup_table(rows);
    EXPECT_NE(
        md.find("| Δt | Δt / Δt_elem | Δt / Δt_glob | method ÷ elem | method ÷ glob | mass_scaling ÷ elem | "
                "mass_scaling ÷ glob |"),
        std::string::npos)
        << md;
    // Ascending Δt; the method's 3.33 × and 0.833 × at 0.9 ms; a diverged entry says so.
    EXPECT_NE(md.find("| 180 µs | 1.8 | 0.45 | 2 × | 0.5 × | diverged | diverged |"), std::string::npos)
        << md;
    EXPECT_NE(md.find("| 900 µs | 9 | 2.25 | 3.33 × | 0.833 × | 10 × | 2.5 × |"), std::string::npos) << md;
    EXPECT_LT(md.find("| 180 µs"), md.find("| 900 µs"));
    // The baselines are not lines of their own, and the header names their times.
    EXPECT_EQ(md.find("| 90 µs"), std::string::npos) << md;
    EXPECT_NE(md.find("`unfiltered_element` (Δt = 90 µs, 11.1 s per simulated second)"), std::string::npos)
        << md;
    EXPECT_NE(md.find("`unfiltered_global` (Δt = 360 µs, 2.78 s per simulated second)"), std::string::npos)
        << md;
}

}  // namespace
