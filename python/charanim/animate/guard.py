"""Which target triangles the deformer can honour (paper §7): a target that is mirrored or
scaled far beyond what its change of depth explains is replaced by a fallback's or by its
rest triangle (:func:`guard_targets`), for :mod:`charanim.animate.targets`' ``f'``."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

F64 = NDArray[np.float64]

#: Largest linear scale change of a target against its rest triangle, beyond what its
#: change of depth explains, that the guard keeps (area within 1/6.25..6.25). On the bundled
#: characters 4 let through targets the handles could not follow (2 folds a quarter to a
#: third fewer deformed triangles and halves the largest area growth there); on the
#: synthetic strip figures of the tests 2 folds more (zombie walk 42 -> 160 triangle-frames),
#: 2.5 keeps them near 4's (``benches/bench_animate.py quality``).
GUARD_SCALE = 2.5

__all__ = ["GUARD_SCALE", "guard_choice", "guard_targets"]


def guard_targets(
    targets: ArrayLike,
    rest: ArrayLike,
    fallback: ArrayLike | None = None,
    max_scale: float = GUARD_SCALE,
    *,
    expected: ArrayLike | None = None,
) -> F64:
    """Replace unusable targets: by ``fallback`` where that is usable, else by the rest
    triangle (ARAP for that triangle).

    The deformer fits a target by rotation only, so a target that is mirrored (its signed
    area has the other sign than the rest triangle's) or whose area changed by more than
    ``max_scale``² beyond the ``expected`` change cannot be honoured. Inflated targets fold
    over where the bulge's side turns away from the camera (a real back-facing surface);
    the flat template's targets (``fallback``) fold only where the vertices of one triangle
    are carried by bones that moved far apart.

    Parameters
    ----------
    targets : (F, T, 3, 2) float array
    rest : (T, 3, 2) float array
        The triangles of ``T_o``.
    fallback : (F, T, 3, 2) float array, optional
        Second choice, e.g. the uninflated targets.
    max_scale : float
        Largest accepted linear scale change (:data:`GUARD_SCALE`).
    expected : (F, T) float array, optional
        The area change perspective alone explains, ``(z_o / z_t)²`` of a triangle that
        came nearer (default 1): a character walking up to the camera grows legitimately.

    Returns
    -------
    (F, T, 3, 2) float array
    """
    f = np.array(targets, dtype=np.float64)
    choice = guard_choice(f, rest, fallback, max_scale, expected=expected)
    if fallback is not None:
        take = choice == 1
        f[take] = np.asarray(fallback, dtype=np.float64)[take]
    bad = choice == 2
    if bad.any():
        f[bad] = np.broadcast_to(np.asarray(rest, dtype=np.float64), f.shape)[bad]
    return f


def guard_choice(
    targets: ArrayLike,
    rest: ArrayLike,
    fallback: ArrayLike | None = None,
    max_scale: float = GUARD_SCALE,
    *,
    expected: ArrayLike | None = None,
) -> NDArray[np.int8]:
    """Which target :func:`guard_targets` keeps for every triangle of every frame.

    Parameters
    ----------
    targets, rest, fallback, max_scale, expected
        As for :func:`guard_targets`.

    Returns
    -------
    (F, T) int8 array
        0: the target itself, 1: the fallback's, 2: the rest triangle.
    """
    area = _signed_area(np.asarray(rest, dtype=np.float64))[None]
    if expected is not None:
        area = area * np.asarray(expected, dtype=np.float64)
    bad = ~_usable(_signed_area(np.asarray(targets, dtype=np.float64)) / area, max_scale)
    choice = np.zeros(bad.shape, dtype=np.int8)
    choice[bad] = 2
    if fallback is not None and bad.any():
        g = np.asarray(fallback, dtype=np.float64)
        choice[bad & _usable(_signed_area(g) / area, max_scale)] = 1
    return choice


def _usable(ratio: F64, max_scale: float) -> NDArray[np.bool_]:
    return (ratio > max_scale**-2) & (ratio < max_scale**2)


def _signed_area(p: F64) -> F64:
    e1, e2 = p[..., 1, :] - p[..., 0, :], p[..., 2, :] - p[..., 0, :]
    return e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
