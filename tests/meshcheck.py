"""Independent numpy checks of triangle orientation, shared by the test suites.

The deformers and the fold repair are checked against these: a triangle has *flipped* (folded)
in a frame where its signed area has the opposite sign of its rest area, which
:func:`oriented_ratio` shows as a ratio at or below zero.

Import it as ``from meshcheck import oriented_ratio`` (``tests/`` is on ``sys.path`` through
``tests/conftest.py``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def signed_areas(vertices: ArrayLike, triangles: ArrayLike) -> NDArray[np.float64]:
    """The signed area of every triangle, in every frame.

    Parameters
    ----------
    vertices : (V, 2) or (F, V, 2) float array
        One mesh's vertex positions, or those of ``F`` frames of it.
    triangles : (T, 3) int array
        Vertex indices.

    Returns
    -------
    areas : (T,) or (F, T) float array
        Positive where a triangle's vertices run counter-clockwise in x-right, y-up axes
        (clockwise on screen, y down), negative where they run the other way, zero for a
        degenerate triangle.
    """
    p = np.asarray(vertices, dtype=np.float64)[..., np.asarray(triangles), :]  # (..., T, 3, 2)
    e1, e2 = p[..., 1, :] - p[..., 0, :], p[..., 2, :] - p[..., 0, :]
    return 0.5 * (e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0])


def oriented_ratio(
    vertices: ArrayLike, rest: ArrayLike, triangles: ArrayLike
) -> NDArray[np.float64]:
    """Every triangle's signed area over its signed area at rest.

    Parameters
    ----------
    vertices : (V, 2) or (F, V, 2) float array
        Deformed vertex positions, one frame or ``F``.
    rest : (V, 2) float array
        The rest positions.
    triangles : (T, 3) int array
        Vertex indices.

    Returns
    -------
    ratio : (T,) or (F, T) float array
        1 where a triangle kept its rest area and orientation, between 0 and 1 where it
        shrank, 0 where it collapsed to a line and negative where it flipped (whichever way
        the rest mesh is oriented). Infinite or NaN for a triangle of zero rest area.
    """
    return signed_areas(vertices, triangles) / signed_areas(rest, triangles)


def grid(
    k: int, jitter: float = 0.0, seed: int = 0
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """A ``k x k`` grid of unit squares cut into counter-clockwise triangles.

    Returns
    -------
    vertices : ((k + 1)^2, 2) float array
        Grid points, each moved by up to ``jitter`` (uniform, from ``seed``).
    triangles : (2 k^2, 3) int array
    boundary : (4 k,) int array
        The boundary vertices (the fixed set of the fold-repair tests).
    """
    rng = np.random.default_rng(seed)
    j, i = np.mgrid[0 : k + 1, 0 : k + 1]
    v = np.stack([i.ravel(), j.ravel()], axis=1).astype(np.float64)
    v += rng.uniform(-jitter, jitter, v.shape)
    idx = (j * (k + 1) + i)[:-1, :-1].ravel()
    a, b, c, d = idx, idx + 1, idx + k + 2, idx + k + 1
    tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    boundary = np.flatnonzero(
        (i.ravel() == 0) | (j.ravel() == 0) | (i.ravel() == k) | (j.ravel() == k)
    )
    return v, tris, boundary


def pushed_grid(
    seed: int,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """The fold-repair tests' case: a jittered 12 x 12 :func:`grid` with three interior
    vertices pushed by up to 1.6 (uniform, from ``seed``) across their neighbours.

    Returns
    -------
    rest, triangles, boundary
        As :func:`grid` returns them.
    pushed : ((k + 1)^2, 2) float array
        ``rest`` with the three vertices moved.
    """
    rng = np.random.default_rng(seed)
    rest, tris, fixed = grid(12, jitter=0.15, seed=seed)
    mesh = rest.copy()
    interior = np.setdiff1d(np.arange(len(rest)), fixed)
    moved = rng.choice(interior, 3, replace=False)
    mesh[moved] += rng.uniform(-1.6, 1.6, (3, 2))
    return rest, tris, fixed, mesh
