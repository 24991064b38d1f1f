"""Folded triangles of a fitted mesh (paper §6): which ones fold (signed areas, a triangle
shrunk to nothing against its rest shape counting too), and :func:`unfold`, the local
Laplacian smoothing that untangles the few that the ARAP fit T -> D folds (a spread arm's
armpit closing). The start shape T_o has its own untangling,
:mod:`charanim.shapes.foldfree`."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["flipped_triangles", "signed_areas", "unfold"]


F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


def signed_areas(vertices: F64, triangles: I64) -> F64:
    """(T,) float array: ``(b - a) x (c - a) / 2`` of every triangle."""
    p = vertices[triangles]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def flipped_triangles(vertices: F64, triangles: I64, rest: F64 | None = None) -> I64:
    """Indices of triangles whose signed area is not positive (folded over).

    Parameters
    ----------
    vertices : (V, 2) float array
    triangles : (T, 3) int array
    rest : (V, 2) float array, optional
        With it, a triangle also counts when it shrank below 1e-6 of its rest area.
    """
    a = signed_areas(vertices, triangles)
    bad = a <= 0.0
    if rest is not None:
        bad |= a <= 1e-6 * np.abs(signed_areas(rest, triangles))
    return np.flatnonzero(bad)


def unfold(vertices: F64, triangles: I64, handles: I64, rest: F64, rounds: int = 40) -> F64:
    """Folded triangles untangled by local Laplacian smoothing, the handles fixed.

    The free vertices of folded triangles (and, every few rounds, their neighbours too)
    move to the mean of their neighbours, a few Jacobi sweeps per round, until no triangle
    folds or the rounds are spent; the rest of the mesh does not move.

    Parameters
    ----------
    vertices : (V, 2) float array
    triangles : (T, 3) int array
    handles : (H,) int array
        Vertices that stay.
    rest : (V, 2) float array
        The rest positions (see :func:`flipped_triangles`).
    rounds : int

    Returns
    -------
    (V, 2) float array
        ``vertices`` itself when nothing folds.
    """
    from scipy.sparse import coo_matrix

    bad = flipped_triangles(vertices, triangles, rest)
    if bad.size == 0:
        return vertices
    n = len(vertices)
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    i = np.concatenate([e[:, 0], e[:, 1]])
    j = np.concatenate([e[:, 1], e[:, 0]])
    adj = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
    deg = np.maximum(np.asarray(adj.sum(axis=1)).ravel(), 1.0)
    fixed = np.zeros(n, dtype=bool)
    fixed[handles] = True
    v = vertices.copy()
    region = np.zeros(n, dtype=bool)
    for r in range(rounds):
        region[triangles[bad].ravel()] = True
        if r % 4 == 3:
            region |= (adj @ region.astype(np.float64)) > 0
        move = region & ~fixed
        for _ in range(5):
            mean = (adj @ v) / deg[:, None]
            v[move] = mean[move]
        bad = flipped_triangles(v, triangles, rest)
        if bad.size == 0:
            break
    return v
