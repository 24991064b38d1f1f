"""Folded triangles of a 2D mesh untangled by a foldover-free map (for the start shape T_o).

Where the start pose foreshortens a limb that the picture shows at length (a forearm
pointing at the camera), the ARAP step T' -> T_o of paper §6 squeezes a whole limb between
handles a few pixels apart and turns some of its triangles over. T_o is the reference every
animation frame is deformed from and compared against, so a fold there is drawn mirrored in
every frame. :func:`untangle_region` re-places the free vertices around the folds, the
handles and everything farther away fixed, by the untangling energy of Garanzha et al.,
"Foldover-free maps in 50 lines of code" (ACM TOG 2021): for each triangle's Jacobian ``J``
against its rest shape,

    f(J) = (|J|_F^2 + (det J^2 + 1)) / chi(det J, eps),   chi(d, eps) = (d + sqrt(eps^2 + d^2)) / 2,

minimised by L-BFGS while ``eps`` shrinks towards 0 as the folds open: a finite energy at
``eps -> 0`` needs every ``det J > 0``, and among such maps it prefers the least distorted.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.errors import InputError

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

__all__ = ["folded", "untangle_region"]


def _jacobian_parts(tris: I64, ref: F64) -> tuple[F64, F64, F64]:
    """Per triangle: the inverse of its rest edge matrix, its orientation, its rest weight."""
    e = np.stack([ref[tris[:, 1]] - ref[tris[:, 0]], ref[tris[:, 2]] - ref[tris[:, 0]]], axis=2)
    det = e[:, 0, 0] * e[:, 1, 1] - e[:, 0, 1] * e[:, 1, 0]
    inv = (
        np.stack(
            [np.stack([e[:, 1, 1], -e[:, 0, 1]], 1), np.stack([-e[:, 1, 0], e[:, 0, 0]], 1)], 1
        )
        / det[:, None, None]
    )
    area = np.abs(det)
    return inv, np.sign(det), area / area.mean()


def folded(vertices: F64, rest: F64, triangles: I64) -> NDArray[np.bool_]:
    """(T,) bool array: triangles whose signed area has not the sign it has in ``rest``
    (or is zero)."""

    def area2(p: F64) -> F64:
        q = p[triangles]
        e1, e2 = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]
        return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]

    return area2(vertices) * np.sign(area2(rest)) <= 0


def untangle_region(
    vertices: ArrayLike,
    rest: ArrayLike,
    triangles: ArrayLike,
    fixed: ArrayLike,
    *,
    rings: int = 3,
    rounds: int = 30,
) -> F64:
    """Unfold the folded triangles of a mesh by moving the free vertices near them.

    The vertices of folded triangles and ``rings`` rings of neighbours around them, less
    the ``fixed`` ones, are moved to minimise the foldover-free energy of the module
    docstring against the rest shapes; every other vertex stays bit for bit.

    Parameters
    ----------
    vertices : (V, 2) float array
        The mesh to repair (not modified).
    rest : (V, 2) float array
        The rest mesh: each triangle's orientation and undistorted shape.
    triangles : (T, 3) int array
    fixed : (H,) int array
        Vertices that never move (the handles).
    rings : int
        How many rings of neighbours around the folds may move too.
    rounds : int
        Most L-BFGS solves (each with a smaller ``eps``).

    Returns
    -------
    (V, 2) float array
        The repaired mesh, or ``vertices`` itself (a copy) when nothing folds. Folds whose
        vertices are all fixed remain (check with :func:`folded`).
    """
    from scipy.optimize import minimize

    x0 = np.array(vertices, dtype=np.float64)
    ref = np.asarray(rest, dtype=np.float64)
    tris = np.asarray(triangles, dtype=np.int64)
    if x0.ndim != 2 or x0.shape[1] != 2 or ref.shape != x0.shape:
        raise InputError(
            f"vertices and rest must both have shape (V, 2), got {x0.shape} and {ref.shape}"
        )
    if tris.ndim != 2 or tris.shape[1] != 3:
        raise InputError(f"triangles must have shape (T, 3), got {tris.shape}")
    bad = folded(x0, ref, tris)
    if not bad.any():
        return x0
    region = np.zeros(len(x0), dtype=bool)
    region[tris[bad].ravel()] = True
    for _ in range(max(0, int(rings))):
        region[tris[region[tris].any(axis=1)].ravel()] = True
    region[np.asarray(fixed, dtype=np.int64)] = False
    idx = np.flatnonzero(region)
    if idx.size == 0:
        return x0
    tt = tris[region[tris].any(axis=1)]  # the triangles that can change
    inv, sign, weight = _jacobian_parts(tt, ref)
    inv_t = np.transpose(inv, (0, 2, 1))

    def energy(z: F64, eps: float) -> tuple[float, F64, float]:
        x = x0.copy()
        x[idx] = z.reshape(-1, 2)
        d = np.stack([x[tt[:, 1]] - x[tt[:, 0]], x[tt[:, 2]] - x[tt[:, 0]]], axis=2)
        j = d @ inv  # (T, 2, 2) Jacobians against the rest shapes
        det = sign * (j[:, 0, 0] * j[:, 1, 1] - j[:, 0, 1] * j[:, 1, 0])
        root = np.sqrt(eps * eps + det * det)
        chi = 0.5 * (det + root)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            a = (j**2).sum(axis=(1, 2)) + det * det + 1.0
            e = float((weight * a / chi).sum())
            cof = sign[:, None, None] * np.stack(
                [np.stack([j[:, 1, 1], -j[:, 1, 0]], 1), np.stack([-j[:, 0, 1], j[:, 0, 0]], 1)],
                1,
            )
            dchi = 0.5 * (1.0 + det / root)
            coef = 2.0 * det / chi - a * dchi / chi**2
            dj = 2.0 * j / chi[:, None, None] + coef[:, None, None] * cof
        g_d = weight[:, None, None] * (dj @ inv_t)  # dE / d(edge matrix)
        g = np.zeros_like(x)
        np.add.at(g, tt[:, 1], g_d[:, :, 0])
        np.add.at(g, tt[:, 2], g_d[:, :, 1])
        np.add.at(g, tt[:, 0], -g_d[:, :, 0] - g_d[:, :, 1])
        if not np.isfinite(e) or not np.isfinite(g).all():
            return np.inf, np.zeros(z.shape), float(det.min())
        return e, g[idx].ravel(), float(det.min())

    z = x0[idx].ravel()
    e_prev, _, d_min = energy(z, 1.0)
    # Start eps where the worst fold has a finite, well-scaled energy (Garanzha et al. §3).
    eps = float(np.sqrt(1e-6 + 1e-3 * max(0.0, -d_min)) * 2.0)
    unfolded = None  # the latest solution with no fold
    for _ in range(int(rounds)):
        res = minimize(
            lambda q, eps=eps: energy(q, eps)[:2],
            z,
            jac=True,
            method="L-BFGS-B",
            options={"maxiter": 200},
        )
        if np.isfinite(res.fun):
            z = res.x
        e, _, d_min = energy(z, eps)
        if d_min > 0:
            unfolded = z
        sigma = max(1.0 - e / e_prev, 0.1) if np.isfinite(e) and e_prev > 0 else 0.1
        mu = (1.0 - sigma) * 0.5 * (d_min + np.sqrt(eps * eps + d_min * d_min))
        eps = float(2.0 * np.sqrt(mu * (mu - d_min))) if d_min < mu else 1e-10
        converged = d_min > 0 and sigma <= 0.1 + 1e-12
        e_prev = e
        if converged:
            break
    out = x0.copy()
    out[idx] = (z if unfolded is None else unfolded).reshape(-1, 2)
    return out
