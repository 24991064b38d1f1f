"""The fold repair (:class:`charanim.deform.Untangler`) against an independent check of
orientation in numpy: folds are mended, handles and untouched regions stay bit for bit,
and bad input is named."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.deform import Untangler
from charanim.errors import GeometryError, InputError
from meshcheck import grid, oriented_ratio, pushed_grid


def test_fold_free_frames_come_back_unchanged():
    rest, tris, fixed = grid(8, jitter=0.2)
    frames = np.stack([rest * [1.5, 0.7], rest @ [[0.8, 0.6], [-0.6, 0.8]]])
    out, stats = Untangler(rest, tris, fixed).apply(frames)
    assert np.array_equal(out, frames)
    assert (stats == 0).all()


@pytest.mark.parametrize("seed", range(6))
def test_pushed_vertices_are_mended_locally(seed):
    """Push a few interior vertices across their neighbours: afterwards every triangle has
    the rest orientation, the fixed vertices have not moved, and vertices two rings or more
    away from a fold are bit for bit where they were."""
    rest, tris, fixed, frame = pushed_grid(seed)
    r0 = oriented_ratio(frame, rest, tris)
    assert (r0 <= 0).any()
    out, stats = Untangler(rest, tris, fixed).apply(frame)
    r1 = oriented_ratio(out, rest, tris)
    assert stats[0] == (r0 <= 1e-3).sum() and stats[1] == 0
    assert r1.min() > 1e-3
    np.testing.assert_array_equal(out[fixed], frame[fixed])
    # Vertices whose triangles were all fine and whose neighbours' triangles were too.
    bad_v = np.unique(tris[r0 <= 1e-3])
    near = np.unique(tris[np.isin(tris, bad_v).any(axis=1)])
    near = np.unique(tris[np.isin(tris, near).any(axis=1)])
    far = np.setdiff1d(np.arange(len(rest)), near)
    np.testing.assert_array_equal(out[far], frame[far])


def test_a_crushed_patch_is_spread_out():
    rest, tris, fixed = grid(6)
    frame = rest.copy()
    free = np.setdiff1d(np.arange(len(rest)), fixed)
    frame[free] = [4.9, 4.9] + 0.01 * np.arange(len(free))[:, None] * [1.0, -0.7]
    assert oriented_ratio(frame, rest, tris).min() < 0
    out, stats = Untangler(rest, tris, fixed).apply(frame)
    assert stats[1] == 0
    assert oriented_ratio(out, rest, tris).min() > 1e-3


def test_a_fold_of_fixed_vertices_is_counted_not_hidden():
    rest = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    out, stats = Untangler(rest, np.array([[0, 1, 2]]), np.array([0, 1, 2])).apply(rest[[0, 2, 1]])
    assert stats.tolist()[:2] == [1, 1]
    np.testing.assert_array_equal(out, rest[[0, 2, 1]])


def test_bad_input_is_named():
    rest, tris, fixed = grid(3)
    u = Untangler(rest, tris, fixed)
    bad = rest.copy()
    bad[5, 0] = np.nan
    with pytest.raises(InputError, match="vertex 5"):
        u.apply(bad)
    with pytest.raises(InputError, match=r"\(V, 2\) or \(F, V, 2\) with V = 16"):
        u.apply(rest[:-1])
    with pytest.raises(InputError, match="fixed"):
        Untangler(rest, tris, [len(rest)])
    with pytest.raises(GeometryError, match="zero area"):
        Untangler(np.array([[0.0, 0], [1, 0], [2, 0]]), np.array([[0, 1, 2]]), [0])
    with pytest.raises(InputError, match="trigger"):
        Untangler(rest, tris, fixed, trigger=0.5, margin=0.1)
