#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""Renders the README's error-against-run-time tables from stab-bench's bench.csv files.

    bench/readme_tables.py build/bench-readme            # every bench found there
    bench/readme_tables.py build/bench-readme camel      # one
    bench/readme_tables.py --summary build/bench-readme wedges camel   # a line per bench

For each bench: the front summary (fastest run and fastest rival at trajectory error <= 1 % and
<= 0.1 %), then one line per step with, for each variant kind, its speed-up over the unfiltered
model at its global stable step and its trajectory error. A speed-up carries its range from the
timed runs' min and max (the baseline's and the run's); a range that contains 1 is marked "≈"
and is not a gain. A star marks the front; capped, diverged and refused runs say so.
Standard library only.
"""
import csv
import math
import os
import sys

RIVALS = ["unfiltered_global", "mass_scaling", "mass_scaling_weighted", "selective_mass_scaling", "backward_euler"]
OURS = ["method", "no_projection", "implicit", "implicit_certified", "hybrid"]
SHORT = {"unfiltered_global": "unfiltered, global Δt", "unfiltered_element": "unfiltered, element Δt",
         "mass_scaling": "mass scaling", "mass_scaling_weighted": "mass scaling, weighted loads",
         "selective_mass_scaling": "selective mass scaling", "backward_euler": "backward Euler",
         "method": "paper's method", "no_projection": "filter alone", "implicit": "implicit",
         "implicit_certified": "implicit, certified", "hybrid": "hybrid"}


def num(s):
    try:
        v = float(s)
        return v if math.isfinite(v) else None
    except (TypeError, ValueError):
        return None


def g3(v):
    if v is None:
        return "–"
    if v >= 100:
        return f"{v:.0f}"
    return f"{v:.3g}"


def pct(v):
    return "–" if v is None else f"{100 * v:.2g} %" if 100 * v < 0.1 else f"{100 * v:.3g} %"


def seconds(s):
    if s is None:
        return "–"
    if s >= 1:
        return f"{s:.3g} s"
    if s >= 1e-3:
        return f"{s * 1e3:.3g} ms"
    return f"{s * 1e6:.3g} µs"


def speedup(row, base):
    """(median speed-up, low, high) over base from the per-step times' medians and ranges."""
    t, tb = num(row["seconds_per_simulated_second"]), num(base["seconds_per_simulated_second"])
    if t is None or tb is None or t <= 0:
        return None
    dt, dtb = num(row["dt_s"]), num(base["dt_s"])
    lo_r, hi_r = num(row["seconds_per_step_min"]), num(row["seconds_per_step_max"])
    lo_b, hi_b = num(base["seconds_per_step_min"]), num(base["seconds_per_step_max"])
    s = tb / t
    if None in (lo_r, hi_r, lo_b, hi_b):
        return s, s, s
    return s, (lo_b / dtb) / (hi_r / dt), (hi_b / dtb) / (lo_r / dt)


def cell(row, base):
    if row is None:
        return ""
    st = row["status"]
    if st in ("diverged", "refused"):
        return st
    err = pct(num(row["trajectory_error"]))
    if st == "capped":
        return f"capped ({row['projection_not_converged_steps']} steps), {err}"
    star = " ★" if row.get("on_front") == "1" else ""
    if base is not None and row["variant"] == base["variant"]:
        return f"1 × (the baseline), {err}{star}"
    sp = speedup(row, base) if base else None
    if sp is None:
        return f"{err}{star}"
    s, lo, hi = sp
    text = f"{g3(s)} ×" if lo == hi else f"{g3(s)} × ({g3(lo)}–{g3(hi)})"
    if lo <= 1 <= hi and lo != hi:
        text = "≈ " + text
    return f"{text}, {err}{star}"


def render(name, rows):
    by_variant = {r["variant"]: r for r in rows}
    base = by_variant.get("unfiltered_global")
    if base and base["status"] != "ok":
        base = None
    out = [f"**{name}**", ""]
    # Summary of the front.
    def candidates(kinds=None):
        for r in rows:
            if r["status"] != "ok" or r["kind"].startswith("reference"):
                continue
            e, t = num(r["trajectory_error"]), num(r["seconds_per_simulated_second"])
            if e is None or t is None or t <= 0 or (kinds and r["kind"] not in kinds):
                continue
            yield r, e, t
    out.append("| error bound | fastest run: speed-up ÷ global, error | fastest rival: speed-up ÷ global, error |")
    out.append("|---|---|---|")
    for bound in (0.01, 0.001):
        best = min((c for c in candidates() if c[1] <= bound), key=lambda c: c[2], default=None)
        rival = min((c for c in candidates(RIVALS) if c[1] <= bound), key=lambda c: c[2], default=None)
        def describe(c):
            return "none" if c is None else f"`{c[0]['variant']}` ({seconds(num(c[0]['dt_s']))}): {cell(c[0], base)}"
        out.append(f"| ≤ {100 * bound:g} % | {describe(best)} | {describe(rival)} |")
    out.append("")
    # One line per step.
    kinds = [k for k in RIVALS + OURS if any(r["kind"] == k for r in rows)]
    steps = sorted({num(r["dt_s"]) for r in rows if r["kind"] in kinds and r["kind"] != "unfiltered_global"})
    glob = num(base["dt_s"]) / 0.9 if base else None  # the global critical step (base runs at safety 0.9)
    out.append("| Δt | ÷ Δt_glob | " + " | ".join(SHORT[k] for k in kinds if k != "unfiltered_global") + " |")
    out.append("|--:|--:|" + "---|" * (len(kinds) - 1))
    for dt in steps:
        line = [seconds(dt), g3(num([r for r in rows if num(r["dt_s"]) == dt][0]["dt_over_global_critical"]))]
        for k in kinds:
            if k == "unfiltered_global":
                continue
            r = next((r for r in rows if r["kind"] == k and num(r["dt_s"]) == dt), None)
            line.append(cell(r, base))
        out.append("| " + " | ".join(line) + " |")
    if base:
        out.append("")
        out.append(f"Baseline `unfiltered_global`: Δt = {seconds(num(base['dt_s']))}, "
                   f"{seconds(num(base['seconds_per_simulated_second']))} per simulated second "
                   f"(a step {seconds(num(base['seconds_per_step']))}, {seconds(num(base['seconds_per_step_min']))}–"
                   f"{seconds(num(base['seconds_per_step_max']))} over {base['repeats']} runs), "
                   f"trajectory error {pct(num(base['trajectory_error']))}.")
    return "\n".join(out)


def fastest(rows, bound, kinds=None):
    best = None
    for r in rows:
        if r["status"] != "ok" or r["kind"].startswith("reference") or (kinds and r["kind"] not in kinds):
            continue
        e, t = num(r["trajectory_error"]), num(r["seconds_per_simulated_second"])
        if e is None or t is None or t <= 0 or e > bound:
            continue
        if best is None or t < num(best["seconds_per_simulated_second"]):
            best = r
    return best


def summary(benches):
    """One line per bench: at each error bound, the fastest run and the fastest rival."""
    out = ["| scene | ≤ 1 %: fastest run | fastest rival | ≤ 0.1 %: fastest run | fastest rival |",
           "|---|---|---|---|---|"]
    for name, rows in benches:
        base = next((r for r in rows if r["variant"] == "unfiltered_global" and r["status"] == "ok"), None)
        cells = []
        for bound in (0.01, 0.001):
            for kinds in (None, RIVALS):
                r = fastest(rows, bound, kinds)
                cells.append("none" if r is None else f"`{r['variant']}`: {cell(r, base)}")
        out.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main():
    args = sys.argv[1:]
    want_summary = "--summary" in args
    args = [a for a in args if a != "--summary"]
    if not args:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    root = args[0]
    names = args[1:] or sorted(d for d in os.listdir(root) if os.path.isfile(os.path.join(root, d, "bench.csv")))
    benches = []
    for name in names:
        path = os.path.join(root, name, "bench.csv")
        try:
            with open(path, newline="") as f:
                benches.append((name, list(csv.DictReader(f))))
        except OSError as e:
            print(f"readme_tables: {path}: {e.strerror}", file=sys.stderr)
            return 1
    if want_summary:
        print(summary(benches))
        return 0
    for name, rows in benches:
        print(render(name, rows))
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
