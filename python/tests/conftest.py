# SPDX-License-Identifier: MIT
"""Shared fixtures of the Python tests: meshes built in numpy, stab-prep, a scratch folder."""
import itertools
import os
import pathlib
import shutil
import tempfile

import numpy as np
import pytest

import stab

SOURCE_DIR = pathlib.Path(os.environ.get("STAB_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))


def kuhn_box(cells=(3, 3, 3), size=0.1, jitter=0.0, seed=1):
    """A box of cells^3 cubes of edge `size`, each cut into six Kuhn tets, positively oriented;
    interior nodes moved by up to `jitter` x size (seeded)."""
    nx, ny, nz = cells
    grid = np.stack(np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), np.arange(nz + 1), indexing="ij"), -1)
    points = grid.reshape(-1, 3).astype(np.float64) * size
    index = np.arange(len(points)).reshape(nx + 1, ny + 1, nz + 1)
    tets = []
    for i, j, k in itertools.product(range(nx), range(ny), range(nz)):
        for perm in itertools.permutations(range(3)):
            corner = np.array([i, j, k])
            path = [corner.copy()]
            for axis in perm:
                corner = corner.copy()
                corner[axis] += 1
                path.append(corner)
            tets.append([index[tuple(c)] for c in path])
    tets = np.array(tets, dtype=np.int64)
    if jitter:
        rng = np.random.default_rng(seed)
        lo, hi = points.min(0), points.max(0)
        interior = np.all((points > lo + 1e-12) & (points < hi - 1e-12), axis=1)
        points[interior] += rng.uniform(-jitter, jitter, (interior.sum(), 3)) * size
    a, b, c, d = (points[tets[:, q]] for q in range(4))
    negative = np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) < 0
    tets[negative, 2], tets[negative, 3] = tets[negative, 3].copy(), tets[negative, 2].copy()
    return points, tets


def write_medit(path, points, tets):
    """Medit .mesh with every coordinate to 17 digits (read back exactly)."""
    with open(path, "w") as f:
        f.write("MeshVersionFormatted 2\nDimension 3\nVertices\n%d\n" % len(points))
        for p in points:
            f.write("%.17g %.17g %.17g 0\n" % tuple(p))
        f.write("Tetrahedra\n%d\n" % len(tets))
        for t in tets:
            f.write("%d %d %d %d 0\n" % tuple(int(q) + 1 for q in t))
        f.write("End\n")


@pytest.fixture
def scratch():
    base = os.environ.get("STAB_TEST_TMP")
    if base:
        os.makedirs(base, exist_ok=True)
    d = tempfile.mkdtemp(prefix="stab-py-", dir=base)
    yield pathlib.Path(d)
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture
def stab_prep():
    exe = os.environ.get("STAB_PREP") or shutil.which("stab-prep")
    if not exe or not os.path.exists(exe):
        pytest.skip("stab-prep not found (ctest sets STAB_PREP)")
    return exe


@pytest.fixture
def cube_model():
    """A jittered box of 162 tets hanging from nothing, baked with stab-prep's defaults but the
    element-bound selection: at the automatic step the certified one filters none of them, and
    the tests want filtered elements."""
    points, tets = kuhn_box(jitter=0.2)
    return stab.bake(points, tets, young_modulus=1e4, poisson_ratio=0.3, density=1000.0,
                     selection="element-bound")
