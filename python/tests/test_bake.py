# SPDX-License-Identifier: MIT
"""The bake from numpy: the same bytes as stab-prep, the per-element arrays, the cache round trip."""
import subprocess

import numpy as np
import pytest

import stab
from conftest import SOURCE_DIR, kuhn_box, write_medit

MATERIAL = dict(young_modulus=1e4, poisson_ratio=0.3, density=1000.0)


def run_prep(stab_prep, mesh, out, *options):
    subprocess.run([stab_prep, "-q", str(mesh), "--output-dir", str(out), "--young-modulus", "1e4",
                    "--poisson-ratio", "0.3", "--density", "1000", *options], check=True)
    return (out / (mesh.stem + ".stab")).read_bytes()


def test_bake_from_numpy_matches_stab_prep_with_its_defaults(scratch, stab_prep):
    points, tets = kuhn_box(jitter=0.25, seed=3)
    mesh = scratch / "box.mesh"
    write_medit(mesh, points, tets)
    expected = run_prep(stab_prep, mesh, scratch)
    model = stab.bake(points, tets, **MATERIAL)  # no option: stab-prep's defaults
    assert model.summary["dt_automatic"]
    assert model.summary["candidates"] > 0  # the automatic step puts elements above the element bound
    assert model.summary["selection"] == "certified" and model.summary["selection_note"] == ""
    assert model.to_bytes() == expected
    model.save(scratch / "mine.stab")
    assert (scratch / "mine.stab").read_bytes() == expected


def test_bake_with_options_and_a_fixed_mask_matches_stab_prep(scratch, stab_prep):
    points, tets = kuhn_box(jitter=0.25, seed=4)
    mesh = scratch / "box.mesh"
    write_medit(mesh, points, tets)
    expected = run_prep(stab_prep, mesh, scratch, "--dt", "0.02", "--treatment", "class-constraints",
                        "--damping", "2", "--fixed-box", "-1 -1 0.29 1 1 1")
    top = points[:, 2] >= 0.29
    model = stab.bake(points, tets.astype(np.int32), **MATERIAL, dt=0.02, treatment="class-constraints",
                      damping=2.0, fixed=top)
    assert model.to_bytes() == expected
    assert model.treatment == "class-constraints"
    assert model.selection == "element-bound"  # the paper's method selects the paper's way
    assert model.dt == 0.02
    assert np.array_equal(model.fixed, top.astype(np.uint8))
    assert len(model.edge_nodes) > 0  # the class constraints of the filtered elements


def test_a_mesh_above_certify_max_elements_takes_the_element_bound(scratch, stab_prep):
    points, tets = kuhn_box(jitter=0.25, seed=4)
    mesh = scratch / "box.mesh"
    write_medit(mesh, points, tets)
    limit = len(tets) - 1
    expected = run_prep(stab_prep, mesh, scratch, "--dt", "0.02", "--certify-max-elements", str(limit))
    model = stab.bake(points, tets.astype(np.int32), **MATERIAL, dt=0.02, certify_max_elements=limit)
    assert model.to_bytes() == expected
    assert model.selection == "element-bound"
    assert "certify-max-elements" in model.summary["selection_note"]
    assert model.summary["filtered_elements"] == model.summary["candidates"] > 0
    at_limit = stab.bake(points, tets.astype(np.int32), **MATERIAL, dt=0.02, certify_max_elements=len(tets))
    assert at_limit.selection == "certified" and at_limit.summary["selection_note"] == ""
    with pytest.raises(stab.Error, match="certify_max_elements"):
        stab.bake(points, tets.astype(np.int32), **MATERIAL, dt=0.02, certify_max_elements=-1)


def test_hybrid_selects_by_certificate_as_stab_prep_does(scratch, stab_prep):
    points, tets = kuhn_box(jitter=0.25, seed=4)
    mesh = scratch / "box.mesh"
    write_medit(mesh, points, tets)
    expected = run_prep(stab_prep, mesh, scratch, "--dt", "0.02", "--treatment", "hybrid",
                        "--hybrid-mass-limit", "0.5")
    model = stab.bake(points, tets.astype(np.int32), **MATERIAL, dt=0.02, treatment="hybrid",
                      hybrid_mass_limit=0.5)
    assert model.treatment == "hybrid"
    assert model.selection == "certified"
    assert model.to_bytes() == expected
    # On the element bound: the same bytes as stab-prep's, mass elements counted, no estimate.
    expected = run_prep(stab_prep, mesh, scratch, "--dt", "0.02", "--treatment", "hybrid",
                        "--selection", "element-bound", "--hybrid-mass-limit", "0.5")
    on_bound = stab.bake(points, tets.astype(np.int32), **MATERIAL, dt=0.02, treatment="hybrid",
                         selection="element-bound", hybrid_mass_limit=0.5)
    assert on_bound.selection == "element-bound"
    assert on_bound.to_bytes() == expected
    assert on_bound.summary["mass_elements"] + on_bound.summary["filtered_elements"] == \
        on_bound.summary["candidates"]


def test_hybrid_added_mass_is_visible_and_keeps_the_physical_mass():
    # The liver sample at 0.5 ms with a mass limit of 1: a few selected elements are cheaper in mass.
    mesh = stab.read_mesh(SOURCE_DIR / "samples/liver/liver.msh")
    liver = dict(young_modulus=1e4, poisson_ratio=0.45, density=1000.0, dt=5e-4)
    hybrid = stab.bake(mesh.points, mesh.tets, **liver, treatment="hybrid", hybrid_mass_limit=1.0)
    implicit = stab.bake(mesh.points, mesh.tets, **liver, treatment="implicit", selection="certified")
    added = hybrid.added_mass
    assert added.shape == (hybrid.node_count,) and not added.flags.writeable
    assert implicit.added_mass.size == 0
    mass_elements = hybrid.summary["mass_elements"]
    assert mass_elements > 0
    # the certified selection splits into the hybrid's implicit and mass elements
    assert len(hybrid.filtered) + mass_elements == len(implicit.filtered)
    assert np.all(added >= 0) and np.all(added < hybrid.node_mass)
    physical = hybrid.node_mass - added
    np.testing.assert_array_equal(physical, implicit.node_mass)
    assert hybrid.summary["added_mass_fraction"] == pytest.approx(added.sum() / physical.sum(), rel=1e-12)


def test_read_mesh_then_bake_matches_stab_prep_on_the_wedge_sample(scratch, stab_prep):
    path = SOURCE_DIR / "samples/wedges/wedge_stack.msh"
    mesh = stab.read_mesh(path)
    assert mesh.points.shape == (22, 3) and mesh.tets.shape == (30, 4)
    expected = run_prep(stab_prep, path, scratch, "--dt", "7e-4")
    model = stab.bake(mesh.points, mesh.tets, **MATERIAL, dt=7e-4)
    assert model.to_bytes() == expected


def test_per_element_arrays_are_read_only_and_consistent(cube_model):
    m = cube_model
    n, k = m.node_count, m.tet_count
    assert m.rest_positions.shape == (n, 3) and m.tets.shape == (k, 4)
    for name in ("shape_class", "omega2_max", "dt_crit", "filtered_modes", "constraint_kind", "volume",
                 "min_dihedral_deg", "max_dihedral_deg", "edge_ratio"):
        a = getattr(m, name)
        assert a.shape == (k,), name
        assert not a.flags.writeable and not a.flags.owndata, name
        with pytest.raises(ValueError):
            a[0] = 0
    assert m.rest_positions.dtype == np.float64 and m.tets.dtype == np.int32
    assert m.shape_class.dtype == np.uint8 and m.shape_class.max() < len(stab.shape_class_names)
    np.testing.assert_allclose(m.dt_crit, m.stability_radius / np.sqrt(m.omega2_max), rtol=1e-15)
    # the filtered elements are exactly those with clamped modes, and above the clamp limit
    assert np.array_equal(m.filtered, np.flatnonzero(m.filtered_modes))
    assert np.all(m.omega2_max[m.filtered] > m.omega2_limit)
    unfiltered = np.setdiff1d(np.arange(k), m.filtered)
    assert np.all(m.omega2_max[unfiltered] <= m.omega2_limit)
    assert m.filtered_stiffness.shape == (len(m.filtered), 12, 12)
    np.testing.assert_allclose(m.filtered_stiffness, m.filtered_stiffness.transpose(0, 2, 1), atol=1e-9)
    # lumped masses: ρ Σ Ve / 4 per node, so they sum to ρ times the box's volume
    assert m.node_mass.sum() == pytest.approx(1000.0 * 0.3 ** 3, rel=1e-12)
    assert m.volume.sum() == pytest.approx(0.3 ** 3, rel=1e-12)
    assert m.summary["filtered_elements"] == len(m.filtered)


def test_a_saved_model_loads_back_the_same(cube_model, scratch):
    path = scratch / "cube.stab"
    cube_model.save(path)
    loaded = stab.load_model(str(path))
    assert loaded.summary is None
    assert loaded.to_bytes() == cube_model.to_bytes()
    for name in ("rest_positions", "tets", "node_mass", "shape_class", "omega2_max", "dt_crit", "filtered",
                 "filtered_stiffness"):
        assert np.array_equal(getattr(loaded, name), getattr(cube_model, name)), name
    assert loaded.dt == cube_model.dt and loaded.treatment == cube_model.treatment


def test_arrays_keep_their_model_alive(cube_model):
    a = stab.bake(*kuhn_box(jitter=0.2), **MATERIAL).omega2_max  # the model itself is gone
    assert np.array_equal(a, cube_model.omega2_max)
