// SPDX-License-Identifier: MIT
#include "report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include "stab/core/error.hpp"

namespace stab::bench {
namespace {

std::string num(double v, const char* fmt = "%.6g") {
    if (!std::isfinite(v))
        return {};
    char buf[64];
    std::snprintf(buf, sizeof buf, fmt, v);
    return buf;
}

std::string csv_field(const std::string& s) {
    if (s.find_first_of(",\"\n") == std::string::npos)
        return s;
    std::string q = "\"";
    for (char c : s)
        q += c == '"' ? std::string("\"\"") : std::string(1, c == '\n' ? ' ' : c);
    return q + "\"";
}

std::ofstream open(const std::filesystem::path& file) {
    std::ofstream out(file);
    if (!out)
        throw Exception(file.string() + ": cannot write (check the output folder's permissions)");
    return out;
}

void close(std::ofstream& out, const std::filesystem::path& file) {
    out.close();
    if (!out)
        throw Exception(file.string() + ": write failed (disk full?)");
}

/// "0.7 ms", "12 µs", "1.3 s".
std::string seconds(double s) {
    if (!std::isfinite(s))
        return "–";
    if (s >= 1)
        return num(s, "%.3g") + " s";
    if (s >= 1e-3)
        return num(s * 1e3, "%.3g") + " ms";
    return num(s * 1e6, "%.3g") + " µs";
}

std::string percent(double v) { return std::isfinite(v) ? num(100 * v, "%.3g") + " %" : "–"; }

}  // namespace

const std::vector<std::string>& csv_columns() {
    static const std::vector<std::string> c = {"variant",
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
    return c;
}

void write_csv(const std::filesystem::path& file, const std::vector<Row>& rows) {
    auto out = open(file);
    const auto& cols = csv_columns();
    for (std::size_t i = 0; i < cols.size(); ++i)
        out << (i ? "," : "") << cols[i];
    out << '\n';
    for (const Row& r : rows) {
        const std::vector<std::string> f = {csv_field(r.variant),
                                            csv_field(r.kind),
                                            num(r.sweep_factor),
                                            num(r.dt, "%.9g"),
                                            num(r.dt_over_element_critical),
                                            num(r.dt_over_global_critical),
                                            r.status,
                                            csv_field(r.detail),
                                            std::to_string(r.steps),
                                            num(r.trajectory_error),
                                            num(r.final_error),
                                            num(r.energy_drift),
                                            num(r.max_violation),
                                            std::to_string(r.inverted_elements),
                                            std::to_string(r.filtered_elements),
                                            std::to_string(r.constraints),
                                            num(r.projection_iterations_per_step),
                                            std::to_string(r.projection_not_converged_steps),
                                            num(r.added_mass_percent),
                                            num(r.seconds_per_step),
                                            num(r.seconds_per_simulated_second),
                                            num(r.speedup_vs_unfiltered_global),
                                            num(r.speedup_vs_unfiltered_element),
                                            std::to_string(r.repeats),
                                            num(r.seconds_per_step_min),
                                            num(r.seconds_per_step_max),
                                            num(r.certificate),
                                            r.on_front ? "1" : "0"};
        for (std::size_t i = 0; i < f.size(); ++i)
            out << (i ? "," : "") << f[i];
        out << '\n';
    }
    close(out, file);
}

void add_speedups(std::vector<Row>& rows) {
    auto baseline = [&](const char* name) {
        for (const Row& r : rows)
            if (r.variant == name && r.status == "ok" && r.seconds_per_simulated_second > 0)
                return r.seconds_per_simulated_second;
        return not_available;
    };
    const double element = baseline(baseline_element), global = baseline(baseline_global);
    for (Row& r : rows) {
        const bool ok = r.status == "ok" && r.seconds_per_simulated_second > 0;
        r.speedup_vs_unfiltered_element = ok ? element / r.seconds_per_simulated_second : not_available;
        r.speedup_vs_unfiltered_global = ok ? global / r.seconds_per_simulated_second : not_available;
    }
}

bool is_rival_kind(const std::string& kind) {
    return kind == "mass_scaling" || kind == "mass_scaling_weighted" || kind == "selective_mass_scaling" ||
           kind == "backward_euler" || kind == baseline_global;
}

namespace {

bool front_candidate(const Row& r) {
    return r.status == "ok" && !r.kind.starts_with("reference") && std::isfinite(r.trajectory_error) &&
           std::isfinite(r.seconds_per_simulated_second) && r.seconds_per_simulated_second > 0;
}

}  // namespace

void mark_front(std::vector<Row>& rows) {
    for (Row& r : rows) {
        r.on_front = false;
        if (!front_candidate(r))
            continue;
        bool dominated = false;
        for (const Row& o : rows) {
            if (&o == &r || !front_candidate(o))
                continue;
            const bool no_worse = o.seconds_per_simulated_second <= r.seconds_per_simulated_second &&
                                  o.trajectory_error <= r.trajectory_error;
            const bool better = o.seconds_per_simulated_second < r.seconds_per_simulated_second ||
                                o.trajectory_error < r.trajectory_error;
            if (no_worse && better) {
                dominated = true;
                break;
            }
        }
        r.on_front = !dominated;
    }
}

namespace {

/// The fastest finished run with trajectory error ≤ bound among those `take` accepts.
template <class Take>
const Row* fastest_within(const std::vector<Row>& rows, double bound, Take take) {
    const Row* best = nullptr;
    for (const Row& r : rows)
        if (front_candidate(r) && r.trajectory_error <= bound && take(r) &&
            (!best || r.seconds_per_simulated_second < best->seconds_per_simulated_second))
            best = &r;
    return best;
}

}  // namespace

std::string front_summary(const std::vector<Row>& rows) {
    std::ostringstream os;
    auto speedup = [](const Row* r) {
        return r && std::isfinite(r->speedup_vs_unfiltered_global)
                   ? num(r->speedup_vs_unfiltered_global, "%.3g") + " ×"
                   : "–";
    };
    auto name = [](const Row* r) { return r ? "`" + r->variant + "`" : std::string("none"); };
    auto err = [](const Row* r) { return r ? percent(r->trajectory_error) : std::string("–"); };
    os << "| trajectory error | fastest run | its error | speed-up vs unfiltered_global | fastest rival | "
          "its error | "
          "speed-up vs unfiltered_global |\n|---|---|--:|--:|---|--:|--:|\n";
    for (double bound : {0.01, 0.001}) {
        const Row* best = fastest_within(rows, bound, [](const Row&) { return true; });
        const Row* rival = fastest_within(rows, bound, [](const Row& r) { return is_rival_kind(r.kind); });
        os << "| ≤ " << num(100 * bound, "%g") << " % | " << name(best) << " | " << err(best) << " | "
           << speedup(best) << " | " << name(rival) << " | " << err(rival) << " | " << speedup(rival)
           << " |\n";
    }
    os << "\nThe rivals are mass scaling (both load conventions), selective mass scaling, backward Euler and "
          "the "
          "unfiltered model at its global stable step. Only finished runs count: a capped run (a projection "
          "or solve "
          "at its cap) is not one. The runs on the front of error against run time are marked `on_front` in "
          "bench.csv "
          "and ★ below.\n";
    return os.str();
}

namespace {

bool is_baseline_kind(const std::string& kind) {
    return kind.starts_with("reference") || kind.starts_with("unfiltered");
}

const Row* find_ok(const std::vector<Row>& rows, const char* variant) {
    for (const Row& r : rows)
        if (r.variant == variant && r.status == "ok")
            return &r;
    return nullptr;
}

std::string speedup_cell(const Row* r, double speedup) {
    if (!r)
        return "";
    if (r->status != "ok")
        return r->status;
    return std::isfinite(speedup) ? num(speedup, "%.3g") + " ×" : "–";
}

}  // namespace

std::string speedup_table(const std::vector<Row>& rows) {
    std::vector<std::string> kinds;
    std::vector<double> steps;
    for (const Row& r : rows) {
        if (is_baseline_kind(r.kind))
            continue;
        if (std::find(kinds.begin(), kinds.end(), r.kind) == kinds.end())
            kinds.push_back(r.kind);
        if (std::none_of(steps.begin(), steps.end(),
                         [&](double dt) { return std::abs(dt - r.dt) <= 1e-9 * dt; }))
            steps.push_back(r.dt);
    }
    std::sort(steps.begin(), steps.end());
    const Row* element = find_ok(rows, baseline_element);
    const Row* global = find_ok(rows, baseline_global);
    auto baseline_text = [](const Row* b, const char* name) {
        return b ? "`" + std::string(name) + "` (Δt = " + seconds(b->dt) + ", " +
                       seconds(b->seconds_per_simulated_second) + " per simulated second)"
                 : "`" + std::string(name) + "` (did not finish: no speed-up)";
    };
    std::ostringstream os;
    os << "Speed-up per simulated second (the baseline's t_second / the variant's) over the unfiltered model "
          "at "
          "its element-bound step, "
       << baseline_text(element, baseline_element) << ", and at its global stable step, "
       << baseline_text(global, baseline_global) << ":\n\n";
    os << "| Δt | Δt / Δt_elem | Δt / Δt_glob |";
    for (const auto& k : kinds)
        os << ' ' << k << " ÷ elem | " << k << " ÷ glob |";
    os << "\n|--:|--:|--:|";
    for (std::size_t i = 0; i < kinds.size(); ++i)
        os << "--:|--:|";
    os << '\n';
    for (double dt : steps) {
        const Row* any = nullptr;
        std::vector<const Row*> at(kinds.size(), nullptr);
        for (const Row& r : rows) {
            if (is_baseline_kind(r.kind) || std::abs(r.dt - dt) > 1e-9 * dt)
                continue;
            const auto k =
                static_cast<std::size_t>(std::find(kinds.begin(), kinds.end(), r.kind) - kinds.begin());
            if (!at[k])
                at[k] = &r;
            if (!any)
                any = &r;
        }
        os << "| " << seconds(dt) << " | " << num(any->dt_over_element_critical, "%.3g") << " | "
           << num(any->dt_over_global_critical, "%.3g") << " |";
        for (const Row* r : at)
            os << ' ' << speedup_cell(r, r ? r->speedup_vs_unfiltered_element : not_available) << " | "
               << speedup_cell(r, r ? r->speedup_vs_unfiltered_global : not_available) << " |";
        os << '\n';
    }
    return os.str();
}

std::string markdown_table(const std::string& object, const std::vector<Row>& rows) {
    std::ostringstream os;
    os << "| Object | Variant | Δt | Δt / Δt_elem | Δt / Δt_glob | t_timestep, median (min–max) | t_second | "
          "speed-up vs unfiltered_global | "
          "trajectory error | final error | energy drift | max violation | inverted | filtered | constraints "
          "| "
          "added mass | iterations / step | status |\n";
    os << "|---|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|---|\n";
    for (const Row& r : rows) {
        const bool ok = r.status == "ok" ||
                        r.status == "capped";  // a capped run's numbers are shown, its status says capped
        os << "| " << object << " | " << r.variant << (r.on_front ? " ★" : "") << " | " << seconds(r.dt)
           << " | " << num(r.dt_over_element_critical, "%.3g") << " | "
           << num(r.dt_over_global_critical, "%.3g") << " | "
           << (ok ? seconds(r.seconds_per_step) + (r.repeats > 1
                                                       ? " (" + seconds(r.seconds_per_step_min) + "–" +
                                                             seconds(r.seconds_per_step_max) + ")"
                                                       : "")
                  : "–")
           << " | " << (ok ? seconds(r.seconds_per_simulated_second) : "–") << " | "
           << (ok && std::isfinite(r.speedup_vs_unfiltered_global)
                   ? num(r.speedup_vs_unfiltered_global, "%.3g")
                   : "–")
           << " | " << (ok ? percent(r.trajectory_error) : "–") << " | "
           << (ok ? percent(r.final_error) : "–") << " | " << (ok ? percent(r.energy_drift) : "–") << " | "
           << (std::isfinite(r.max_violation) ? num(r.max_violation, "%.2g") : "–") << " | "
           << r.inverted_elements << " | " << r.filtered_elements << " | " << r.constraints << " | "
           << (std::isfinite(r.added_mass_percent) ? num(r.added_mass_percent, "%.3g") + " %" : "–") << " | "
           << (r.projection_iterations_per_step > 0 ? num(r.projection_iterations_per_step, "%.3g") : "–")
           << " | " << r.status << (r.status == "ok" || r.detail.empty() ? "" : " (" + r.detail + ")")
           << " |\n";
    }
    return os.str();
}

void write_markdown(const std::filesystem::path& file, const std::string& object, const std::string& header,
                    const std::vector<Row>& rows) {
    auto out = open(file);
    // The title, then the summary of the front, then the rest of the header.
    const std::size_t title_end = header.find("\n\n");
    const std::string title =
        title_end == std::string::npos ? std::string() : header.substr(0, title_end + 2);
    out << title << front_summary(rows) << '\n'
        << header.substr(title.size()) << '\n'
        << markdown_table(object, rows) << '\n'
        << speedup_table(rows) << "\nVariants (a suffix _xF: F times the element-bound step):\n\n";
    std::vector<std::string> seen;
    for (const Row& r : rows) {
        if (std::find(seen.begin(), seen.end(), r.kind) != seen.end())
            continue;
        seen.push_back(r.kind);
        out << "- `" << r.kind << "`: " << r.description << '\n';
    }
    close(out, file);
}

// ---------------------------------------------------------------------------------------------
// SVG

namespace {

struct Axis {
    int lo = 0, hi = 1;  ///< decades: 10^lo .. 10^hi
    double px0 = 0, px1 = 1;
    double map(double v) const { return px0 + (std::log10(v) - lo) / (hi - lo) * (px1 - px0); }
};

Axis decades(const std::vector<double>& v, double px0, double px1) {
    double mn = 1e300, mx = -1e300;
    for (double x : v)
        if (x > 0 && std::isfinite(x))
            mn = std::min(mn, x), mx = std::max(mx, x);
    Axis a;
    a.px0 = px0;
    a.px1 = px1;
    if (mn > mx)
        return a;
    a.lo = static_cast<int>(std::floor(std::log10(mn)));
    a.hi = static_cast<int>(std::ceil(std::log10(mx)));
    if (a.hi <= a.lo)
        a.hi = a.lo + 1;
    return a;
}

std::string esc(const std::string& s) {
    std::string o;
    for (char c : s)
        o += c == '<' ? "&lt;" : c == '>' ? "&gt;" : c == '&' ? "&amp;" : std::string(1, c);
    return o;
}

const char* palette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                         "#8c564b", "#e377c2", "#17becf", "#7f7f7f"};
const char* shapes[] = {"circle", "square", "diamond", "triangle"};

std::string marker(const char* shape, double x, double y, const char* colour, bool filled) {
    std::ostringstream os;
    const std::string style = std::string("stroke=\"") + colour + "\" stroke-width=\"1.5\" fill=\"" +
                              (filled ? colour : "none") + "\"";
    const double r = 4.5;
    if (std::string(shape) == "circle")
        os << "<circle cx=\"" << x << "\" cy=\"" << y << "\" r=\"" << r << "\" " << style << "/>";
    else if (std::string(shape) == "square")
        os << "<rect x=\"" << x - r << "\" y=\"" << y - r << "\" width=\"" << 2 * r << "\" height=\"" << 2 * r
           << "\" " << style << "/>";
    else if (std::string(shape) == "diamond")
        os << "<polygon points=\"" << x << ',' << y - r * 1.3 << ' ' << x + r * 1.3 << ',' << y << ' ' << x
           << ',' << y + r * 1.3 << ' ' << x - r * 1.3 << ',' << y << "\" " << style << "/>";
    else
        os << "<polygon points=\"" << x << ',' << y - r * 1.3 << ' ' << x + r * 1.2 << ',' << y + r << ' '
           << x - r * 1.2 << ',' << y + r << "\" " << style << "/>";
    return os.str();
}

// What write_svg plots: the variants that finished with an error value, grouped by kind in
// table order, the values that set the axes, and the rows left out with the reason.
struct Plot {
    std::vector<std::string> kinds;
    std::map<std::string, std::vector<const Row*>> by_kind;
    std::vector<double> xs, ys;
    std::vector<std::string> left_out;
};

Plot plotted_rows(const std::vector<Row>& rows) {
    Plot p;
    for (const Row& r : rows) {
        const bool plotted = r.status == "ok" && std::isfinite(r.seconds_per_simulated_second) &&
                             r.seconds_per_simulated_second > 0 && std::isfinite(r.trajectory_error) &&
                             r.trajectory_error > 0;
        if (!plotted) {
            p.left_out.push_back(r.variant + (r.status != "ok"        ? " (" + r.status + ")"
                                              : r.kind == "reference" ? " (the truth)"
                                                                      : ""));
            continue;
        }
        if (!p.by_kind.count(r.kind))
            p.kinds.push_back(r.kind);
        p.by_kind[r.kind].push_back(&r);
        p.xs.push_back(r.seconds_per_simulated_second);
        p.ys.push_back(r.trajectory_error);
        if (std::isfinite(r.final_error) && r.final_error > 0)
            p.ys.push_back(r.final_error);
    }
    return p;
}

// The plot area, in pixels.
struct Frame {
    double width = 820, height = 560, left = 90, right = 600, top = 50, bottom = 480;
};

// The title, the decade grid with its ticks and labels (light minor ticks at 2..9), the frame
// and the axis titles.
void svg_axes(std::ostream& os, const Frame& f, const Axis& ax, const Axis& ay, const std::string& title) {
    os << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << f.width << "\" height=\"" << f.height
       << "\" viewBox=\"0 0 " << f.width << ' ' << f.height
       << "\" font-family=\"sans-serif\" font-size=\"13\">\n";
    os << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
    os << "<text x=\"" << (f.left + f.right) / 2 << "\" y=\"28\" text-anchor=\"middle\" font-size=\"15\">"
       << esc(title) << "</text>\n";
    for (int d = ax.lo; d <= ax.hi; ++d) {
        const double x = ax.map(std::pow(10.0, d));
        os << "<line x1=\"" << x << "\" y1=\"" << f.top << "\" x2=\"" << x << "\" y2=\"" << f.bottom
           << "\" stroke=\"#ddd\"/>\n";
        os << "<line x1=\"" << x << "\" y1=\"" << f.bottom << "\" x2=\"" << x << "\" y2=\"" << f.bottom + 6
           << "\" stroke=\"black\"/>\n";
        os << "<text x=\"" << x << "\" y=\"" << f.bottom + 22
           << "\" text-anchor=\"middle\">10<tspan dy=\"-6\" font-size=\"10\">" << d << "</tspan></text>\n";
        for (int m = 2; m <= 9 && d < ax.hi; ++m) {
            const double xm = ax.map(m * std::pow(10.0, d));
            os << "<line x1=\"" << xm << "\" y1=\"" << f.bottom << "\" x2=\"" << xm << "\" y2=\""
               << f.bottom + 3 << "\" stroke=\"black\"/>\n";
        }
    }
    for (int d = ay.lo; d <= ay.hi; ++d) {
        const double y = ay.map(std::pow(10.0, d));
        os << "<line x1=\"" << f.left << "\" y1=\"" << y << "\" x2=\"" << f.right << "\" y2=\"" << y
           << "\" stroke=\"#ddd\"/>\n";
        os << "<line x1=\"" << f.left - 6 << "\" y1=\"" << y << "\" x2=\"" << f.left << "\" y2=\"" << y
           << "\" stroke=\"black\"/>\n";
        os << "<text x=\"" << f.left - 10 << "\" y=\"" << y + 4
           << "\" text-anchor=\"end\">10<tspan dy=\"-6\" font-size=\"10\">" << d << "</tspan></text>\n";
        for (int m = 2; m <= 9 && d < ay.hi; ++m) {
            const double ym = ay.map(m * std::pow(10.0, d));
            os << "<line x1=\"" << f.left - 3 << "\" y1=\"" << ym << "\" x2=\"" << f.left << "\" y2=\"" << ym
               << "\" stroke=\"black\"/>\n";
        }
    }
    os << "<rect x=\"" << f.left << "\" y=\"" << f.top << "\" width=\"" << f.right - f.left << "\" height=\""
       << f.bottom - f.top << "\" fill=\"none\" stroke=\"black\"/>\n";
    os << "<text x=\"" << (f.left + f.right) / 2 << "\" y=\"" << f.bottom + 45
       << "\" text-anchor=\"middle\">run time per simulated second (s, median of repeats)</text>\n";
    os << "<text transform=\"translate(28 " << (f.top + f.bottom) / 2
       << ") rotate(-90)\" text-anchor=\"middle\">error relative to the reference's RMS "
          "displacement</text>\n";
}

// Curves and markers, one colour and shape per kind, with the kind's legend entry.
void svg_curves(std::ostream& os, const Frame& f, const Axis& ax, const Axis& ay, const Plot& p) {
    for (std::size_t k = 0; k < p.kinds.size(); ++k) {
        const char* colour = palette[k % std::size(palette)];
        const char* shape = shapes[k % std::size(shapes)];
        auto pts = p.by_kind.at(p.kinds[k]);
        std::stable_sort(pts.begin(), pts.end(), [](const Row* a, const Row* b) { return a->dt < b->dt; });
        if (pts.size() > 1) {
            os << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"1.5\" points=\"";
            for (const Row* r : pts)
                os << ax.map(r->seconds_per_simulated_second) << ',' << ay.map(r->trajectory_error) << ' ';
            os << "\"/>\n";
        }
        for (const Row* r : pts) {
            const double x = ax.map(r->seconds_per_simulated_second);
            os << marker(shape, x, ay.map(r->trajectory_error), colour, true) << "<title>" << esc(r->variant)
               << " trajectory error</title>\n";
            if (std::isfinite(r->final_error) && r->final_error > 0)
                os << marker(shape, x, ay.map(r->final_error), colour, false) << "\n";
        }
        const double ly = f.top + 10 + 22.0 * static_cast<double>(k);
        os << marker(shape, f.right + 25, ly, colour, true) << "\n<text x=\"" << f.right + 40 << "\" y=\""
           << ly + 4 << "\">" << esc(p.kinds[k]) << "</text>\n";
    }
}

// The front: the Pareto-optimal runs joined in order of time, dashed, each ringed.
void svg_front(std::ostream& os, const Axis& ax, const Axis& ay, const Plot& p) {
    std::vector<const Row*> front;
    for (const auto& k : p.kinds)
        for (const Row* r : p.by_kind.at(k))
            if (r->on_front)
                front.push_back(r);
    std::sort(front.begin(), front.end(), [](const Row* a, const Row* b) {
        return a->seconds_per_simulated_second < b->seconds_per_simulated_second;
    });
    if (front.empty())
        return;
    os << "<polyline fill=\"none\" stroke=\"black\" stroke-width=\"1\" stroke-dasharray=\"5,4\" "
          "points=\"";
    for (const Row* r : front)
        os << ax.map(r->seconds_per_simulated_second) << ',' << ay.map(r->trajectory_error) << ' ';
    os << "\"/>\n";
    for (const Row* r : front)
        os << "<circle cx=\"" << ax.map(r->seconds_per_simulated_second) << "\" cy=\""
           << ay.map(r->trajectory_error) << "\" r=\"8\" fill=\"none\" stroke=\"black\"><title>"
           << esc(r->variant) << " on the front</title></circle>\n";
}

// The key to the markers, and the rows not plotted.
void svg_notes(std::ostream& os, const Frame& f, const Plot& p) {
    double ly = f.top + 20 + 22.0 * static_cast<double>(p.kinds.size());
    os << "<text x=\"" << f.right + 20 << "\" y=\"" << ly
       << "\" font-size=\"11\">filled: trajectory error</text>\n";
    os << "<text x=\"" << f.right + 20 << "\" y=\"" << ly + 15
       << "\" font-size=\"11\">hollow: final-state error</text>\n";
    os << "<text x=\"" << f.right + 20 << "\" y=\"" << ly + 30
       << "\" font-size=\"11\">ringed, dashed: the front</text>\n";
    ly += 15;
    if (p.left_out.empty())
        return;
    os << "<text x=\"" << f.right + 20 << "\" y=\"" << ly + 40 << "\" font-size=\"11\">not plotted:</text>\n";
    for (std::size_t i = 0; i < p.left_out.size(); ++i)
        os << "<text x=\"" << f.right + 20 << "\" y=\"" << ly + 55 + 14.0 * static_cast<double>(i)
           << "\" font-size=\"11\">" << esc(p.left_out[i]) << "</text>\n";
}

}  // namespace

void write_svg(const std::filesystem::path& file, const std::string& title, const std::vector<Row>& rows) {
    const Plot p = plotted_rows(rows);
    const Frame f;
    const Axis ax = decades(p.xs, f.left, f.right), ay = decades(p.ys, f.bottom, f.top);
    std::ostringstream os;
    svg_axes(os, f, ax, ay, title);
    svg_curves(os, f, ax, ay, p);
    svg_front(os, ax, ay, p);
    svg_notes(os, f, p);
    os << "</svg>\n";
    auto out = open(file);
    out << os.str();
    close(out, file);
}

}  // namespace stab::bench
