# SPDX-License-Identifier: MIT
"""The runtime from Python: free fall, views of the state, statuses, cuts, scene files, threads."""
import threading

import numpy as np
import pytest

import stab
from conftest import SOURCE_DIR, kuhn_box

G = np.array([0.0, 0.0, -9.81])
V0 = np.array([0.3, -0.2, 1.5])


@pytest.mark.parametrize("integrator", ["stormer-verlet", "symplectic-euler"])
def test_free_fall_of_an_unconstrained_body(cube_model, integrator):
    sim = stab.Simulation(cube_model, integrator=integrator, gravity=G, initial_velocity=V0)
    x0 = cube_model.rest_positions.copy()
    n = 200
    assert sim.advance(n) == stab.StepStatus.ok
    t, dt = sim.time, sim.dt
    assert t == pytest.approx(n * dt, rel=1e-12)
    exact = x0 + V0 * t + 0.5 * G * t * t
    if integrator == "symplectic-euler":
        # v is kicked before the drift: x_n = x0 + v0 t + g t²/2 + g t Δt/2, exactly
        exact = exact + 0.5 * G * t * dt
    scale = np.abs(exact).max()
    np.testing.assert_allclose(sim.positions, exact, rtol=0, atol=1e-12 * scale * n)
    np.testing.assert_allclose(sim.velocities, np.broadcast_to(V0 + G * t, x0.shape), rtol=0, atol=1e-12 * n)
    # a rigid translation strains nothing
    assert sim.last_step.elastic_energy == pytest.approx(0.0, abs=1e-12 * sim.last_step.kinetic_energy)


def test_positions_are_views_that_stay_valid_across_steps(cube_model):
    sim = stab.Simulation(cube_model, gravity=G)
    x, v = sim.positions, sim.velocities
    assert x.shape == (cube_model.node_count, 3) and x.dtype == np.float64
    assert not x.flags.writeable and not x.flags.owndata
    assert np.shares_memory(x, sim.positions) and np.shares_memory(v, sim.velocities)
    address = x.__array_interface__["data"][0]
    before = x.copy()
    sim.advance(20)
    assert sim.positions.__array_interface__["data"][0] == address
    assert not np.array_equal(x, before)          # the view saw the steps
    assert np.array_equal(x, sim.positions)
    assert np.all(v[:, 2] < 0)
    with pytest.raises(ValueError):
        x[0, 0] = 1.0
    moved = before + np.array([1.0, 2.0, 3.0])
    sim.set_positions(moved)
    assert np.array_equal(x, moved)
    sim.set_velocities(np.zeros_like(moved))
    assert not v.any()
    tip = x[5]                                    # a view of the view keeps the state alive too
    del x, v, sim
    assert np.array_equal(tip, moved[5])


def test_statistics_energy_and_a_failed_step(cube_model):
    sim = stab.Simulation(cube_model, initial_velocity=V0)
    assert sim.step() == stab.StepStatus.ok
    assert sim.totals.steps == 1 and sim.last_step.status == stab.StepStatus.ok
    assert sim.last_step.times.total > 0
    mass = cube_model.node_mass.sum()
    assert sim.energy().kinetic == pytest.approx(0.5 * mass * V0 @ V0, rel=1e-12)
    assert sim.energy().potential == 0.0          # no gravity by default (the runtime's Scene)
    # 30 times the baked step, forced past the certificate, without the filtered treatment: diverges
    with pytest.warns(UserWarning, match="forced"):  # the runtime's log, as a Python warning
        bad = stab.Simulation(cube_model, dt=30 * cube_model.dt, force_dt=True, filtered_treatment="none",
                              initial_velocity=V0, initial_angular_velocity=(3.0, 0.0, 1.0))
    with pytest.warns(UserWarning, match="energy_blow_up|non_finite"):
        status = bad.advance(2000)
    assert status in (stab.StepStatus.energy_blow_up, stab.StepStatus.non_finite)
    assert status.failed and not stab.StepStatus.ok.failed
    steps = bad.totals.steps
    assert steps < 2000
    assert bad.step() == status and bad.totals.steps == steps   # frozen


def test_the_step_is_checked_against_the_certificate(cube_model):
    with pytest.raises(stab.Error, match="unstable_step"):
        stab.Simulation(cube_model, dt=30 * cube_model.dt)


def test_a_cut_splits_the_body_and_is_refused_while_a_view_lives(cube_model):
    sim = stab.Simulation(cube_model)
    x = sim.positions
    with pytest.raises(stab.Error, match="view"):
        sim.cut(normal=(0, 0, 1), offset=0.151)
    nodes = sim.node_count
    del x
    report = sim.cut(normal=(0, 0, 1), offset=0.151)
    assert report.crossed_elements > 0 and report.duplicated_nodes > 0
    assert sim.node_count > nodes and sim.positions.shape == (sim.node_count, 3)
    assert len(sim.cut_reports) == 1
    assert sim.advance(10) == stab.StepStatus.ok


def test_a_scheduled_cut_is_made_by_advance_but_not_under_a_live_view():
    scene = SOURCE_DIR / "samples/cube/cube-cut.scene"  # a plane cut at 0.3 s
    model = stab.bake_scene(scene)
    sim = stab.Simulation(model, scene)
    x = sim.positions
    with pytest.raises(stab.Error, match="schedules cuts.*view"):
        sim.step()
    assert sim.totals.steps == 0
    del x
    nodes = sim.node_count
    assert sim.advance(int(round(0.35 / sim.dt))) == stab.StepStatus.ok
    assert len(sim.cut_reports) == 1 and sim.node_count > nodes
    assert sim.positions.shape == (sim.node_count, 3)


def test_a_scene_file_is_read_as_stab_run_reads_it():
    scene = SOURCE_DIR / "samples/wedges/wedges.scene"
    model = stab.bake_scene(scene)
    sim = stab.Simulation(model, scene)
    assert sim.dt == pytest.approx(7e-4)
    assert sim.phases["external_forces"]
    fixed = np.flatnonzero(sim.fixed_mask)
    assert np.array_equal(fixed, np.arange(10, 22))  # the scene's [fixed] nodes
    assert sim.advance(50) == stab.StepStatus.ok
    assert np.array_equal(sim.positions[fixed], model.rest_positions[fixed])
    assert np.abs(sim.positions - model.rest_positions).max() > 1e-3
    # keyword settings go on top of the file's
    calm = stab.Simulation(model, scene, gravity=(0, 0, 0), initial_velocity=(0, 0, 0))
    assert not calm.phases["external_forces"]
    assert calm.advance(50) == stab.StepStatus.ok
    assert np.abs(calm.positions - model.rest_positions).max() < 1e-12  # at rest, to rounding


def hanging(model, gravity):
    top = model.rest_positions[:, 2].max()
    return stab.Simulation(model, gravity=gravity, fixed_box=(-1, -1, top - 1e-9, 1, 1, 1), damping=1.0)


def test_advance_from_two_threads_gives_each_ones_single_thread_trajectory():
    # two bodies that deform (hanging, each with its own gravity), so that a race would show
    a_model = stab.bake(*kuhn_box(jitter=0.2, seed=5), young_modulus=1e4, poisson_ratio=0.3, density=1000.0)
    b_model = stab.bake(*kuhn_box(cells=(2, 2, 4), jitter=0.2, seed=6), young_modulus=2e4, poisson_ratio=0.4,
                        density=800.0)
    g_a, g_b = (0.0, 0.0, -9.81), (3.0, 0.0, -5.0)
    steps, chunks = 300, 4
    reference = []
    for model, g in ((a_model, g_a), (b_model, g_b)):
        sim = hanging(model, g)
        reference.append([])
        for _ in range(chunks):
            assert sim.advance(steps) == stab.StepStatus.ok
            reference[-1].append(sim.positions.copy())
    sims = [hanging(a_model, g_a), hanging(b_model, g_b)]
    got = [[], []]

    def run(i):
        for _ in range(chunks):
            sims[i].advance(steps)
            got[i].append(sims[i].positions.copy())

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i in range(2):
        assert len(got[i]) == chunks
        for r, g in zip(reference[i], got[i]):
            assert np.array_equal(r, g)
        assert np.abs(reference[i][-1] - sims[i].positions).max() == 0.0
    assert np.abs(reference[0][-1] - a_model.rest_positions).max() > 1e-4  # it did deform


def test_advance_releases_the_gil(cube_model):
    sim = hanging(cube_model, G)
    seen = []
    t = threading.Thread(target=sim.advance, args=(200_000,))
    t.start()
    # While advance() runs without the GIL this thread runs Python, and the simulation tells it
    # that it is busy; with the GIL held it could only run after advance() returned.
    while t.is_alive():
        try:
            sim.time
        except stab.Error as e:
            seen.append(str(e))
            break
    t.join()
    assert seen and "busy" in seen[0]
    assert sim.totals.steps == 200_000
