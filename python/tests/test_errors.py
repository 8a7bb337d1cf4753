# SPDX-License-Identifier: MIT
"""Bad input raises stab.Error (a ValueError) with the library's message; nothing crashes."""
import numpy as np
import pytest

import stab
from conftest import kuhn_box

MATERIAL = dict(young_modulus=1e4, poisson_ratio=0.3, density=1000.0)


@pytest.fixture
def box():
    return kuhn_box(cells=(1, 1, 1))


def test_error_is_a_value_error():
    assert issubclass(stab.Error, ValueError)


@pytest.mark.parametrize("points, message", [
    (np.zeros((8, 2)), r"points: shape \(8, 2\), expected \(n > 0, 3\)"),
    (np.zeros(24), r"points: shape \(24,\), expected"),
    (np.zeros((0, 3)), r"points: shape \(0, 3\)"),
    (np.zeros((8, 3), dtype=np.float32), "points: dtype float32, expected float64"),
    (np.zeros((8, 3), dtype=np.int64), "points: dtype int64, expected float64"),
    ("not an array", "points: dtype <U12, expected float64"),
])
def test_bad_points(box, points, message):
    with pytest.raises(stab.Error, match=message):
        stab.bake(points, box[1], **MATERIAL)


def test_non_finite_points(box):
    points = box[0].copy()
    points[2, 1] = np.nan
    with pytest.raises(stab.Error, match=r"points: row 2 is not finite \(nan\)"):
        stab.bake(points, box[1], **MATERIAL)
    points[2, 1] = np.inf
    with pytest.raises(stab.Error, match="points: row 2 is not finite"):
        stab.bake(points, box[1], **MATERIAL)


@pytest.mark.parametrize("tets, message", [
    (np.zeros((6, 3), dtype=np.int32), r"tets: shape \(6, 3\), expected \(m > 0, 4\)"),
    (np.zeros((6, 4)), "tets: dtype float64, expected int32 or int64"),
    (np.zeros((6, 4), dtype=np.uint32), "tets: dtype uint32, expected int32 or int64"),
    (np.zeros((6, 4), dtype=np.int16), "tets: dtype int16, expected int32 or int64"),
    (np.full((6, 4), 8, dtype=np.int64), "tets: row 0 refers to node 8, but points has 8 rows"),
    (np.full((6, 4), -1, dtype=np.int32), "tets: row 0 refers to node -1"),
    (np.full((6, 4), 2**40, dtype=np.int64), "tets: row 0 refers to node 1099511627776"),
])
def test_bad_tets(box, tets, message):
    with pytest.raises(stab.Error, match=message):
        stab.bake(box[0], tets, **MATERIAL)


def test_inverted_and_degenerate_tets_get_the_validators_message(box):
    points, tets = box
    inverted = tets.copy()
    inverted[3, [2, 3]] = inverted[3, [3, 2]]
    with pytest.raises(stab.Error, match=r"<numpy>: 1 inverted tetrahedra[\s\S]*tet 3 \(nodes"):
        stab.bake(points, inverted, **MATERIAL)
    with pytest.warns(UserWarning, match="1 inverted tets reoriented"):
        model = stab.bake(points, inverted, **MATERIAL, reorient=True)  # stab-prep's --reorient
    assert model.tet_count == 6
    flat = tets.copy()
    flat[1, 3] = flat[1, 2]  # a repeated corner: zero volume
    with pytest.raises(stab.Error, match="tet 1"):
        stab.bake(points, flat, **MATERIAL)


def test_bad_options_name_the_option(box):
    with pytest.raises(stab.Error, match="treatment: 'rigid' is not one of class-constraints, modal-constraints, implicit, none"):
        stab.bake(*box, **MATERIAL, treatment="rigid")
    with pytest.raises(stab.Error, match="unknown option 'time_step'"):
        stab.bake(*box, **MATERIAL, time_step=1e-3)
    with pytest.raises(stab.Error, match="poisson"):
        stab.bake(*box, young_modulus=1e4, poisson_ratio=0.5, density=1000.0)
    with pytest.raises(stab.Error, match="dt"):
        stab.bake(*box, **MATERIAL, dt=-1.0)
    with pytest.raises(stab.Error, match="bake: dt = 'soon', expected a number"):
        stab.bake(*box, **MATERIAL, dt="soon")
    with pytest.raises(TypeError):
        stab.bake(*box)  # the material is required
    with pytest.raises(stab.Error, match=r"fixed: shape \(3,\), expected \(8,\)"):
        stab.bake(*box, **MATERIAL, fixed=np.ones(3, dtype=bool))
    with pytest.raises(stab.Error, match="fixed: dtype float64"):
        stab.bake(*box, **MATERIAL, fixed=np.ones(8))
    with pytest.raises(stab.Error, match="fixed: entry 0 is 2"):
        stab.bake(*box, **MATERIAL, fixed=np.full(8, 2, dtype=np.uint8))


def test_missing_and_damaged_files_name_the_file(tmp_path, box):
    missing = tmp_path / "nowhere.msh"
    with pytest.raises(stab.Error, match="nowhere.msh"):
        stab.read_mesh(missing)
    with pytest.raises(stab.Error, match="nowhere.stab"):
        stab.load_model(tmp_path / "nowhere.stab")
    with pytest.raises(stab.Error, match="nowhere.stab"):
        stab.Simulation(str(tmp_path / "nowhere.stab"))
    with pytest.raises(stab.Error, match="nowhere.scene"):
        stab.Simulation(stab.bake(*box, **MATERIAL), tmp_path / "nowhere.scene")
    bad_mesh = tmp_path / "bad.msh"
    bad_mesh.write_text("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n2\n1 0 0 0\n")
    with pytest.raises(stab.Error, match="bad.msh"):
        stab.read_mesh(bad_mesh)
    good = tmp_path / "good.stab"
    stab.bake(*box, **MATERIAL).save(good)
    damaged = tmp_path / "damaged.stab"
    damaged.write_bytes(good.read_bytes()[:-10])
    with pytest.raises(stab.Error, match="damaged.stab"):
        stab.load_model(damaged)


def test_bad_scene_settings_and_state(box):
    model = stab.bake(*box, **MATERIAL)
    with pytest.raises(stab.Error, match="invalid_scene.*damping"):
        stab.Simulation(model, damping=-1.0)
    with pytest.raises(stab.Error, match="unknown scene setting 'gravitation'"):
        stab.Simulation(model, gravitation=(0, 0, -9.81))
    with pytest.raises(stab.Error, match="gravity: expected 3 numbers"):
        stab.Simulation(model, gravity=(0, -9.81))
    with pytest.raises(stab.Error, match="gravity: entry 2 is not finite"):
        stab.Simulation(model, gravity=(0, 0, np.nan))
    with pytest.raises(stab.Error, match=r"threads = 1.5, expected an integer"):
        stab.Simulation(model, threads=1.5)
    with pytest.raises(stab.Error, match="invalid_scene.*fixed node index 100 is out of range"):
        stab.Simulation(model, fixed_nodes=[100])
    with pytest.raises(stab.Error, match="loads: node 1099511627776 is not a node index"):
        stab.Simulation(model, loads=[(2**40, (0, 0, 1))])
    with pytest.raises(stab.Error, match="integrator: 'leapfrog' is not one of"):
        stab.Simulation(model, integrator="leapfrog")
    sim = stab.Simulation(model)
    with pytest.raises(stab.Error, match=r"positions: shape \(7, 3\), expected \(8, 3\)"):
        sim.set_positions(np.zeros((7, 3)))
    with pytest.raises(stab.Error, match="velocities: dtype float32"):
        sim.set_velocities(np.zeros((8, 3), dtype=np.float32))
    x = model.rest_positions.copy()
    x[4, 0] = np.nan
    with pytest.raises(stab.Error, match="positions: row 4 is not finite"):
        sim.set_positions(x)
    assert np.array_equal(sim.positions, model.rest_positions)  # unchanged
    with pytest.raises(stab.Error, match="advance: count = -1"):
        sim.advance(-1)
    with pytest.raises(stab.Error, match="either normal"):
        sim.cut()
    with pytest.raises(stab.Error, match="invalid_scene"):
        sim.cut(normal=(0, 0, 0), offset=0.05)
    with pytest.raises(stab.Error, match="unstable_step"):
        sim.set_dt(100 * sim.dt)
    assert sim.step() == stab.StepStatus.ok
