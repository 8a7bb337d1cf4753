// SPDX-License-Identifier: MIT
#pragma once
// stab-bench's outputs: one Row per variant, written as bench.csv, bench.md (the paper's
// Table 1 with the errors added) and bench.svg (log-log error against run time).
// The column names are fixed and documented in docs/stab-bench.md; tests check them.

#include <filesystem>
#include <limits>
#include <string>
#include <vector>

namespace stab::bench {

inline constexpr double not_available = std::numeric_limits<double>::quiet_NaN();

/// One measured variant. NaN marks a value that does not apply (written as an empty CSV field).
struct Row {
    std::string variant;                  ///< unique name: "method_x5"
    std::string kind;                     ///< the variant table's entry: "method"
    std::string description;              ///< one line for the Markdown table
    double sweep_factor = not_available;  ///< Δt / element-bound step, for sweep entries
    double dt = 0;                        ///< s
    double dt_over_element_critical = 0;
    double dt_over_global_critical = 0;
    std::string
        status;  ///< ok | capped (a projection or solve hit its cap at some step) | diverged | refused
    std::string detail;   ///< the runtime's step status or error message
    long long steps = 0;  ///< steps run (in the recorded run)
    double trajectory_error = not_available;
    double final_error = not_available;
    double energy_drift = not_available;
    double max_violation = not_available;
    long long inverted_elements = 0;
    long long filtered_elements = 0;
    long long constraints = 0;
    double projection_iterations_per_step = 0;
    long long projection_not_converged_steps = 0;
    double added_mass_percent = not_available;
    double seconds_per_step = not_available;
    double seconds_per_simulated_second = not_available;
    double speedup_vs_unfiltered_global = not_available;
    double speedup_vs_unfiltered_element = not_available;
    int repeats = 0;
    double seconds_per_step_min = not_available;  ///< fastest of the timed runs
    double seconds_per_step_max = not_available;  ///< slowest of the timed runs
    /// √λmax(M̃⁻¹K) Δt / c by Lanczos for the mass-scaling rivals (≤ 1: the scaled model is stable).
    double certificate = not_available;
    bool on_front = false;  ///< Pareto-optimal in (t_second, trajectory error): mark_front
};

/// The rivals a user would pick instead of stab (the front summary compares against them).
bool is_rival_kind(const std::string& kind);

/// Sets on_front: among the finished runs ("ok", finite positive time per simulated second and
/// finite trajectory error; the references excluded), those that no other run matches or beats
/// in both time and error while beating it in one. Capped, diverged and refused runs are never on it.
void mark_front(std::vector<Row>& rows);

/// The Markdown summary that opens bench.md: for trajectory error ≤ 1 % and ≤ 0.1 %, the fastest
/// run and its speed-up over the unfiltered model at its global step, then the fastest rival
/// (is_rival_kind) at that error and its speed-up.
std::string front_summary(const std::vector<Row>& rows);

/// The two baselines of the speed-ups: the unfiltered model at its element-bound step (what
/// the paper compares against) and at its global (Lanczos) stable step.
inline constexpr const char* baseline_element = "unfiltered_element";
inline constexpr const char* baseline_global = "unfiltered_global";

/// Sets speedup_vs_unfiltered_element and speedup_vs_unfiltered_global of every finished row:
/// the baseline's seconds per simulated second divided by the row's. A row that did not finish
/// (diverged, refused), or whose baseline did not, keeps NaN.
void add_speedups(std::vector<Row>& rows);

/// The speed-up per simulated second at each Δt of the sweep, as a Markdown section: a line per
/// Δt (ascending) of the stabilised variants (every kind that is not a reference or an
/// unfiltered baseline), two columns per kind: its speed-up over each baseline.
std::string speedup_table(const std::vector<Row>& rows);

/// The CSV header, in column order.
const std::vector<std::string>& csv_columns();

void write_csv(const std::filesystem::path& file, const std::vector<Row>& rows);

/// Header lines (Markdown paragraphs) go before the table; the speed-up table follows it.
void write_markdown(const std::filesystem::path& file, const std::string& object, const std::string& header,
                    const std::vector<Row>& rows);
std::string markdown_table(const std::string& object, const std::vector<Row>& rows);

/// Log-log plot: x seconds per simulated second, y error (filled: trajectory, hollow: final
/// state); the entries of one kind joined in order of Δt.
void write_svg(const std::filesystem::path& file, const std::string& title, const std::vector<Row>& rows);

}  // namespace stab::bench
