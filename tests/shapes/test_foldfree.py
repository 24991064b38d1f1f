"""The start shape's fold repair (:func:`charanim.shapes.foldfree.untangle_region`) against
the independent orientation check of ``tests/meshcheck.py``: folds open, the fixed vertices
and everything beyond the repaired rings stay bit for bit, bad input is named."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.deform import Deformer
from charanim.errors import InputError
from charanim.shapes.foldfree import folded, untangle_region
from meshcheck import grid, oriented_ratio, pushed_grid


def rings_around(tris, seeds, rings):
    region = np.zeros(tris.max() + 1, dtype=bool)
    region[seeds] = True
    for _ in range(rings):
        region[tris[region[tris].any(axis=1)].ravel()] = True
    return region


def test_a_fold_free_mesh_comes_back_unchanged():
    rest, tris, fixed = grid(6, jitter=0.2)
    mesh = rest @ [[0.8, 0.6], [-0.6, 0.8]] * 1.7
    out = untangle_region(mesh, rest, tris, fixed)
    assert np.array_equal(out, mesh)
    assert not folded(out, rest, tris).any()


@pytest.mark.parametrize("seed", range(4))
def test_pushed_vertices_are_unfolded_locally(seed):
    rest, tris, fixed, mesh = pushed_grid(seed)
    bad = oriented_ratio(mesh, rest, tris) <= 0
    assert bad.any()
    np.testing.assert_array_equal(folded(mesh, rest, tris), bad)
    out = untangle_region(mesh, rest, tris, fixed, rings=2)
    assert oriented_ratio(out, rest, tris).min() > 0
    np.testing.assert_array_equal(out[fixed], mesh[fixed])
    # Only the folds' vertices and two rings around them may move.
    far = ~rings_around(tris, np.unique(tris[bad]), 2)
    np.testing.assert_array_equal(out[far], mesh[far])


def test_a_strip_squeezed_between_its_handles_is_unfolded():
    """The start-shape case: ARAP squeezes a strip whose centre-line handles are moved to a
    seventh of their spacing (a limb the start pose points at the camera) and turns some of
    its triangles over; the repair opens them all and keeps the handles."""
    j, i = np.mgrid[0:5, 0:15]
    rest = np.stack([i.ravel(), j.ravel() - 2.0], axis=1).astype(np.float64)
    idx = (j * 15 + i)[:-1, :-1].ravel()
    a, b, c, d = idx, idx + 1, idx + 16, idx + 15
    tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    handles = np.flatnonzero((rest[:, 1] == 0) & (rest[:, 0] % 2 == 0))
    mesh = Deformer(rest, tris, handles).solve(rest[handles] / [7.0, 1.0])
    assert folded(mesh, rest, tris).sum() >= 4
    out = untangle_region(mesh, rest, tris, handles)
    assert oriented_ratio(out, rest, tris).min() > 0
    np.testing.assert_array_equal(out[handles], mesh[handles])


def test_a_fold_of_fixed_vertices_is_left():
    rest = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    tris = np.array([[0, 1, 2]])
    out = untangle_region(rest[[0, 2, 1]], rest, tris, [0, 1, 2])
    np.testing.assert_array_equal(out, rest[[0, 2, 1]])
    assert folded(out, rest, tris).all()


def test_bad_input_is_named():
    rest, tris, fixed = grid(3)
    with pytest.raises(InputError, match=r"vertices and rest must both have shape \(V, 2\)"):
        untangle_region(rest[:-1], rest, tris, fixed)
    with pytest.raises(InputError, match=r"triangles must have shape \(T, 3\)"):
        untangle_region(rest, rest, tris[:, :2], fixed)
