"""Closed-form starts of the camera fit (:mod:`charanim.camera.fit`): cameras on a circle of
yaws around the pose and one from the pose's best affine camera, each placed (distance,
sideways offset, roll) so that the pose's weak-perspective projection matches the 2D joints
in size and position."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from charanim.camera.model import (
    N_PARAMS,
    rotation,
)

F64 = NDArray[np.float64]


def _moments(obs: F64, X: F64) -> tuple[F64, F64, F64]:
    """The pose moments the closed-form starts need, so that no (start, joint) array is built.

    Returns
    -------
    mean : (F, 3) float array
        Each pose's mean joint.
    scatter : (F, 3, 3) float array
        ``Σ_j x_j x_jᵀ`` of the joints about the mean.
    cross : (F, 3, 2) float array
        ``Σ_j x_j o_jᵀ`` with the 2D joints ``o_j`` about their mean.
    """
    mean = X.mean(axis=1)
    XcT = (X - mean[:, None]).transpose(0, 2, 1)
    return mean, XcT @ XcT.transpose(0, 2, 1), XcT @ (obs - obs.mean(axis=0))


def _place(
    p0: F64,
    rel_mean: F64,
    scatter: F64,
    cross: F64,
    obs: F64,
    delta0: float,
    pp: tuple[float, float],
    diag: F64,
) -> F64:
    """Complete each start camera in closed form: keep its yaw and tilt, and choose the roll
    about its viewing axis (within ±45°), its distance and its sideways offset so that the
    pose, seen under weak perspective, matches the 2D joints best (a 2D similarity fit).

    The fit needs only the moments of each start's camera-frame ``x, y`` about their mean,
    which follow from the pose's (:func:`_moments`) and the start's rotation.

    Parameters
    ----------
    p0 : (F * S, 7) float array
        Start parameters, frame-major, with ``f`` and the angles set and ``C`` at the pose's
        centre; updated in place (``γ`` and ``C``).
    rel_mean : (F, 3) float array
        Each pose's mean joint about its centre.
    scatter : (F, 3, 3) float array
    cross : (F, 3, 2) float array
        The pose's moments (:func:`_moments`).
    obs : (J, 2) float array
    diag : (F,) float array
        Bounding-box diagonal of each pose; the camera stays at least this far away.

    Returns
    -------
    cost : (F * S,) float array
        Squared pixel residual of the weak-perspective fit, used to rank the starts.
    """
    F = len(rel_mean)
    R = rotation(p0[:, 1], p0[:, 2], p0[:, 3])
    R2 = R[:, :2].reshape(F, -1, 2, 3)  # camera-frame x and y rows
    qm = (R2 @ rel_mean[:, None, :, None])[..., 0].reshape(-1, 2)  # (B, 2) mean of the x, y
    # Σ_j |q_j - q̄|², Σ_j (q_j - q̄)·o_j and Σ_j (q_j - q̄) x o_j (o about its mean).
    qq = np.sum((R2 @ scatter[:, None]) * R2, axis=(2, 3)).ravel()
    qo = R2 @ cross[:, None]  # (F, S, 2, 2): [k, l] = Σ_j (q_j)_k (o_j)_l
    qq = np.maximum(qq, 1e-300)  # > 0 even for a degenerate view
    om = obs.mean(axis=0)
    oc = obs - om
    oo = float(np.sum(oc * oc))
    # Best complex scale k = s e^{iφ} mapping qc to oc (y down, so φ turns x towards y).
    kr = (qo[..., 0, 0] + qo[..., 1, 1]).ravel() / qq
    ki = (qo[..., 0, 1] - qo[..., 1, 0]).ravel() / qq
    phi = np.clip(np.arctan2(ki, kr), -np.pi / 4, np.pi / 4)
    s = np.cos(phi) * kr + np.sin(phi) * ki  # best scale at the clipped angle
    s_abs = np.sqrt(oo / qq)
    s = np.maximum(s, 0.25 * s_abs)  # a start seen from the wrong side keeps a sane size
    cost = oo - 2.0 * s * (np.cos(phi) * kr + np.sin(phi) * ki) * qq + s * s * qq
    p0[:, 3] += phi
    cph, sph = np.cos(phi), np.sin(phi)
    t = om - s[:, None] * np.stack([cph * qm[:, 0] - sph * qm[:, 1],
                                    sph * qm[:, 0] + cph * qm[:, 1]], -1)  # fmt: skip
    z = np.maximum(delta0 / s, np.repeat(diag, len(p0) // F))
    cam = np.stack([(t[:, 0] - pp[0]) * z / delta0, (t[:, 1] - pp[1]) * z / delta0, z], -1)
    R = rotation(p0[:, 1], p0[:, 2], p0[:, 3])
    p0[:, 4:7] -= np.einsum("bji,bj->bi", R, cam)
    return cost


def affine_rotation(obs: F64, X: F64) -> F64:
    """The rotation of every pose's best affine camera, as Euler angles (the classic
    scaled-orthographic initialisation).

    The affine camera ``M (2, 3)`` that maps the pose about its mean to the 2D joints about
    theirs best (linear least squares) is rounded to the nearest scaled pair of orthonormal
    rows ``s [r1; r2]`` (its polar factor ``(M Mᵀ)^(-1/2) M``, in closed form for 2 x 2),
    completed by ``r3 = r1 x r2``. For the right pose this is the true rotation up to
    perspective, from any side and height (the yaw starts all look level); a flat pose leaves
    its tilt out of its plane to the least-norm solution.

    Parameters
    ----------
    obs : (J, 2) float array
    X : (F, J, 3) float array

    Returns
    -------
    angles : (F, 3) float array
        ``(α, β, γ)`` of each frame (:func:`charanim.camera.model.rotation`).
    """
    _, scatter, cross = _moments(obs, X)
    return _affine_angles(scatter, cross)


def _affine_angles(A: F64, B: F64) -> F64:
    """:func:`affine_rotation` from the pose moments ``A (F, 3, 3)``, ``B (F, 3, 2)``
    (:func:`_moments`)."""
    # A little ridge keeps a flat (or degenerate) pose solvable.
    ridge = 1e-9 * np.trace(A, axis1=1, axis2=2) + 1e-300
    M = np.linalg.solve(A + ridge[:, None, None] * np.eye(3), B).transpose(0, 2, 1)  # (F, 2, 3)
    # The nearest orthonormal rows: S⁻¹ M with S = √(M Mᵀ) = (G + √det G I) / √(tr G + 2 √det G).
    G = M @ M.transpose(0, 2, 1)  # (F, 2, 2)
    rdet = np.sqrt(np.maximum(G[:, 0, 0] * G[:, 1, 1] - G[:, 0, 1] ** 2, 0.0))
    H = G + rdet[:, None, None] * np.eye(2)
    adj = np.stack([H[:, 1, 1], -H[:, 0, 1], -H[:, 1, 0], H[:, 0, 0]], -1).reshape(-1, 2, 2)
    det_h = H[:, 0, 0] * H[:, 1, 1] - H[:, 0, 1] * H[:, 1, 0]
    norm = np.sqrt(np.trace(G, axis1=1, axis2=2) + 2.0 * rdet)
    with np.errstate(divide="ignore", invalid="ignore"):
        rows = (norm / det_h)[:, None, None] * (adj @ M)  # (F, 2, 3), x right and y down
    # A pose that projects to a point or a line (never the right one) keeps a level start.
    bad = ~np.all(np.isfinite(rows), axis=(1, 2)) | (det_h <= 1e-12 * norm**4)
    rows[bad] = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
    r3 = np.cross(rows[:, 0], rows[:, 1])  # the viewing direction, det R = +1
    # Inverse of rotation(): R[2, 1] = -sin α, R[2] = -cos α (sin β, ., cos β),
    # (R[0, 1], R[1, 1]) = cos α (sin γ, -cos γ).
    alpha = np.arcsin(np.clip(-r3[:, 1], -1.0, 1.0))
    beta = np.arctan2(-r3[:, 0], -r3[:, 2])
    gamma = np.arctan2(rows[:, 0, 1], -rows[:, 1, 1])
    return np.stack([alpha, beta, gamma], axis=-1)


def start_parameters(
    obs: F64,
    X: F64,
    delta0: float,
    pp: tuple[float, float],
    yaw_starts: int,
    focal_factor: float = 1.0,
    affine: bool = False,
) -> tuple[F64, F64, NDArray[np.intp], F64]:
    """Starting cameras for every (frame, start) pair.

    The paper (eq. 3) starts with ``R = Id`` and ``C = (0, 0, 5d)``. Here every frame gets
    ``yaw_starts`` cameras on a circle of yaws around the pose's bounding-box centre, looking
    at it (yaw 0 is the paper's direction), with ``f = focal_factor``, and with ``affine`` one
    more whose rotation is that of the pose's best affine camera (:func:`affine_rotation`);
    :func:`_place` then sets each one's roll, distance and offset in closed form.

    Parameters
    ----------
    obs : (J, 2) float array
    X : (F, J, 3) float array
    delta0 : float
        Focal length in pixels at ``f = 1``.
    pp : (float, float)
        Principal point.
    yaw_starts : int
    focal_factor : float
    affine : bool
        Add the affine start after the yaw starts of every frame.

    Returns
    -------
    p0 : (F * S, 7) float array
        Start parameters, frame-major (problem ``b`` is frame ``b // S``, start ``b % S``),
        with ``S = yaw_starts + affine``; the affine start is the last of each frame.
    wp_cost : (F * S,) float array
        Weak-perspective cost of each start (for ranking).
    frame_of : (F * S,) int array
    diag : (F * S,) float array
        Bounding-box diagonal of each problem's pose.
    """
    F = X.shape[0]
    S = yaw_starts + int(affine)
    lo, hi = X.min(axis=1), X.max(axis=1)
    diag = np.linalg.norm(hi - lo, axis=1)  # (F,)
    diag = np.where(diag > 0, diag, 1.0)
    centre = 0.5 * (lo + hi)  # bbox centre of the used joints, per frame
    frame_of = np.repeat(np.arange(F), S)
    mean, scatter, cross = _moments(obs, X)
    angles = np.zeros((F, S, 3))
    angles[:, :yaw_starts, 1] = 2.0 * np.pi * np.arange(yaw_starts) / yaw_starts
    if affine:
        angles[:, -1] = _affine_angles(scatter, cross)
    p0 = np.zeros((F * S, N_PARAMS))
    p0[:, 0] = focal_factor
    p0[:, 1:4] = angles.reshape(F * S, 3)
    p0[:, 4:7] = centre[frame_of]
    wp_cost = _place(p0, mean - centre, scatter, cross, obs, focal_factor * delta0, pp, diag)
    return p0, wp_cost, frame_of, diag[frame_of]
