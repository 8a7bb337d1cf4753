#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
"""The hanging liver from Python: bake samples/liver at two time steps, run both, and plot the
trajectory of the liver's lowest node (with matplotlib if present, else print it).

    PYTHONPATH=build/release/python python3 samples/python/hanging_liver.py [--duration 1] [--output tip.png]

The mesh, material, damping, gravity and fixed patch are those of samples/liver/liver.scene. The
first run bakes at the scene's 0.5 ms, 4.7 times the element bound (the filter and its implicit
treatment make it stable); the second at 0.09 ms, below the element bound, where nothing needs
filtering: the reference the filtered run is compared with.
"""
import argparse
import pathlib
import time

import numpy as np

import stab

LIVER = pathlib.Path(__file__).resolve().parents[1] / "liver"
MATERIAL = dict(young_modulus=1e4, poisson_ratio=0.45, density=1000.0)
DAMPING = 10.0
GRAVITY = (0.0, 0.0, -9.81)
PATCH = (0.07, 0.085, 0.188, 0.11, 0.125, 0.2)  # [fixed] box = xmin ymin zmin xmax ymax zmax


def run(mesh, fixed, tip, dt, duration, samples):
    model = stab.bake(mesh.points, mesh.tets, **MATERIAL, dt=dt, damping=DAMPING, fixed=fixed)
    sim = stab.Simulation(model, gravity=GRAVITY, damping=DAMPING)
    steps = int(round(duration / dt))
    every = max(1, steps // samples)
    t, z = [0.0], [sim.positions[tip].copy()]
    start = time.perf_counter()
    while sim.totals.steps < steps:
        status = sim.advance(min(every, steps - sim.totals.steps))
        if status.failed:
            raise SystemExit(f"dt = {dt} s: the run failed at t = {sim.time:.4f} s ({status.name})")
        t.append(sim.time)
        z.append(sim.positions[tip].copy())
    seconds = time.perf_counter() - start
    print(f"dt = {dt * 1e3:g} ms: {model.summary['filtered_elements']} of {model.tet_count} tets filtered "
          f"({model.treatment}), {steps} steps, {seconds / steps * 1e6:.0f} us a step")
    return np.array(t), np.array(z)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time, s (default 1)")
    parser.add_argument("--output", default="hanging_liver.png", help="the plot (default hanging_liver.png)")
    args = parser.parse_args()

    mesh = stab.read_mesh(LIVER / "liver.msh")
    lo, hi = np.array(PATCH[:3]), np.array(PATCH[3:])
    fixed = np.all((mesh.points >= lo) & (mesh.points <= hi), axis=1)
    tip = int(np.argmin(mesh.points[:, 2]))  # the lowest node
    print(f"{mesh.source}: {len(mesh.tets)} tets, {len(mesh.points)} nodes, {fixed.sum()} fixed, tip node {tip}")

    runs = {dt: run(mesh, fixed, tip, dt, args.duration, 200) for dt in (5e-4, 9e-5)}
    (t_a, x_a), (t_b, x_b) = runs[5e-4], runs[9e-5]
    drop = x_b[:, 2] - x_b[0, 2]
    gap = np.abs(np.interp(t_b, t_a, x_a[:, 2]) - x_b[:, 2]).max()
    print(f"the tip drops {-drop.min() * 1e3:.2f} mm at most; the two runs differ by {gap * 1e3:.3f} mm at most")

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: the change of the tip's height, mm")
        print(f"{'t (s)':>8} {'0.5 ms':>10} {'0.09 ms':>10}")
        for ti in np.linspace(0, t_b[-1], 11):
            print(f"{ti:8.3f} {(np.interp(ti, t_a, x_a[:, 2]) - x_a[0, 2]) * 1e3:10.3f} "
                  f"{(np.interp(ti, t_b, x_b[:, 2]) - x_b[0, 2]) * 1e3:10.3f}")
        return
    fig, ax = plt.subplots(figsize=(7, 4))
    for dt, (t, x) in runs.items():
        ax.plot(t, (x[:, 2] - x[0, 2]) * 1e3, label=f"dt = {dt * 1e3:g} ms")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("tip height change (mm)")
    ax.set_title("The hanging liver's lowest node")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
