"""Camera and start-pose determination (paper §5).

For every frame of a clip, a camera ``P = K R(α, β, γ) [I | -C]`` with the intrinsics of
paper eq. 2 is fitted to the user's 2D joints by Levenberg-Marquardt over the 7 unknowns
``(f, α, β, γ, Cx, Cy, Cz)``; the frame with the least reprojection error becomes the start
pose ``X_o``. Beyond the paper:

* several starts per frame: the paper starts at ``R = Id`` (yaw 0, looking down ``-Z``) from
  ``C = (0, 0, 5d)``; here ``yaw_starts`` cameras sit on a circle of yaws around the pose's
  centre, looking at it, and each one's distance, sideways offset and roll are then set in
  closed form so that the pose's weak-perspective projection matches the 2D joints in size
  and position (:func:`start_parameters`), which saves most of the iterations the paper's
  fixed distance costs. One more start per frame takes its rotation from the pose's best
  affine camera (:func:`affine_rotation`): the yaw starts all look level, and a view from
  well above or below (30° on a figure seen from the side) is so far from all of them that
  the true frame fell behind the others after the coarse pass, while the affine start of the
  right pose lies next to the true camera in any view;
* all frames and starts are solved as batches (:mod:`charanim.camera.lm`) in stages that drop
  hopeless candidates early (see :func:`_solve`): a coarse pass over the most promising starts
  of every frame, a ranking of the better frames, a search of every start of the best few
  frames, and full convergence of the best few candidates. The reported frame is the one of
  least cost (the arg-min of ``frame_rms_px`` when the focal prior is off);
* a plausibility prior on the focal factor (``focal_prior``): the fit minimises
  ``D (1 + κ² log² (f / f0))`` instead of the data cost ``D``, with ``f0`` the focal factor
  whose field of view spans the picture's longer side with ``φ`` (1 for a landscape picture).
  With hand-placed joints and a pose that matches only roughly, ``f`` is barely observable
  (the perspective signal of a figure a few heights away is about 1 % of its size, below the
  placement error), and an unconstrained LM wanders along the depth/focal-length ambiguity to
  near-orthographic cameras dozens of heights away that never converge, or exploits
  perspective distortion with a fisheye to fit a mismatched pose: the implausible cameras the
  paper warns of. A prior relative to ``D`` needs no pixel scale, does not depend on the
  number of joints and vanishes on an exact fit, so noise-free pictures are still recovered
  exactly; an additive ``w log f`` with ``w`` in pixels strong enough to tame the bundled
  pictures moved noise-free synthetic cameras at 60° to 32°;
* a check for left and right swapped in the picture (a refit with the 2D labels exchanged);
* a fixed field of view, inactive joints (paper §5) and robust losses.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.camera import lm
from charanim.camera.model import (
    DEFAULT_FOV_DEG,
    N_PARAMS,
    base_focal,
    camera_matrices,
    effective_fov_deg,
    principal_point,
    project,
    residuals_and_jacobian,
    rotation,
)
from charanim.errors import InputError
from charanim.skeleton import INDEX, JOINTS, mirror_name

F64 = NDArray[np.float64]

#: Starts per frame (the best after the closed-form placement) that get a coarse pass ...
COARSE_STARTS = 2
#: ... of this many iterations.
COARSE_ITERATIONS = 3
#: After the coarse pass, this fraction of the frames (at least RANK_MIN_FRAMES), those of
#: least cost, is ranked by running its best start on ...
RANK_FRACTION = 0.25
RANK_MIN_FRAMES = 16
#: ... with this iteration limit and these tolerances.
RANK_ITERATIONS = 15
RANK_TOL = {"xtol": 1e-6, "ftol": 1e-4, "gtol": 1e-6}
#: Frames whose every start is also tried ...
REFINE_FRAMES = 4
#: ... for this many iterations (at the loose tolerance) ...
EXPLORE_ITERATIONS = 12
#: ... and candidates (frame, start) that are run to full convergence: they run together,
#: so a few more cost little, and neighbouring frames of a nearly still pose, which the loose
#: tolerance ranks by how far each got along a slow valley (of the focal factor), all get there.
POLISH = 5
#: A step that brings a joint closer to the camera plane than this fraction of the
#: skeleton's bounding-box diagonal is rejected.
MIN_DEPTH = 1e-3
#: ``swap_suspected`` when the swapped fit's RMS is below this fraction of the fit's RMS ...
SWAP_RATIO = 0.7
#: ... and at least this many pixels better.
SWAP_MIN_GAIN_PX = 2.0
#: The swapped fit only has to be told apart from the fit (30 % better), so its coarse pass
#: tries only the best start of every frame (COARSE_STARTS for the fit): the swap check then
#: costs ~70 % of a fit instead of 100 %, and finds the same swapped RMS on the bundled
#: characters and the synthetic swaps of the tests.
SWAP_COARSE_STARTS = 1
#: Default robust-loss scale, as a fraction of the diagonal of the 2D joints' bounding box.
DEFAULT_LOSS_SCALE = 0.05
#: Default strength ``κ`` of the focal-factor prior: ``f = f0 e^{±1}`` (for a landscape picture
#: 22.5° becomes 57° or 8.4°) must lower the squared error by a factor 1.25 (the RMS by 11 %)
#: to be chosen, ``f = f0 e^{±2}`` (112° or 3.1°) by a factor 2 (the RMS by 29 %).
DEFAULT_FOCAL_PRIOR = 0.5
MIN_JOINTS = 4


@dataclass(frozen=True, eq=False)
class CameraFit:
    """The fitted camera and start pose (paper §5).

    Attributes
    ----------
    K : (3, 3) float array
        Intrinsics, ``[[δ, 0, px], [0, δ, py], [0, 0, 1]]``.
    R : (3, 3) float array
        World-to-camera rotation (``det R = +1``; the camera looks along its ``+z``).
    C : (3,) float array
        Camera centre in world coordinates.
    P : (3, 4) float array
        ``K R [I | -C]``: homogeneous world points to homogeneous pixels.
    focal_factor : float
        The paper's ``f`` (1 when the field of view is fixed).
    fov_deg : float
        Effective horizontal field of view in degrees.
    start_frame : int
        Index into the clip of the best-fitting pose ``X_o``: the frame of least cost, which is
        the squared error times the focal prior's factor ``1 + κ² log² (f / f0)``.
    rms_px : float
        Root mean square over the used joints of the pixel distance between fitted and given
        joints.
    per_joint_px : dict of str to float
        Pixel distance of each used joint.
    converged : bool
        Whether the winning LM problem met a convergence test (not merely ran out of
        iterations).
    iterations : int
        LM iterations spent on the winning problem.
    frame_rms_px : (F,) float array
        RMS of the best camera found for every frame of the clip (best by cost, prior
        included; the RMS itself leaves the prior out). Frames far behind the best after the
        coarse pass are not refined further, so theirs are upper bounds; inf where no start
        kept the pose in front of the camera.
    swap_suspected : bool
        The picture fits much better with left and right exchanged.
    swapped_rms_px : float or None
        RMS of the fit with left and right exchanged (None when not checked).
    joints_used : tuple of str
        The joints in the residuals (active, with a 2D position).
    reprojected : dict of str to (float, float)
        Every joint of the start pose projected by ``P``.
    loss : str
        The loss that was minimised.
    focal_prior : float
        Strength ``κ`` of the focal-factor prior that was applied (0: none, or a fixed field of
        view).
    """

    K: F64
    R: F64
    C: F64
    P: F64
    focal_factor: float
    fov_deg: float
    start_frame: int
    rms_px: float
    per_joint_px: dict[str, float]
    converged: bool
    iterations: int
    frame_rms_px: F64
    swap_suspected: bool
    swapped_rms_px: float | None
    joints_used: tuple[str, ...]
    reprojected: dict[str, tuple[float, float]] = field(default_factory=dict)
    loss: str = "linear"
    focal_prior: float = 0.0

    def project(self, X: ArrayLike) -> F64:
        """Project world points ``X (..., 3)`` to pixels ``(..., 2)`` with :attr:`P`."""
        return project(self.P, X)

    def to_json(self) -> dict[str, Any]:
        """A JSON-serialisable dict (the contract of ``charanim fit --json``)."""
        return {
            "start_frame": int(self.start_frame),
            "P": self.P.tolist(),
            "K": self.K.tolist(),
            "R": self.R.tolist(),
            "C": self.C.tolist(),
            "focal_factor": float(self.focal_factor),
            "fov_deg": float(self.fov_deg),
            "rms_px": float(self.rms_px),
            "converged": bool(self.converged),
            "iterations": int(self.iterations),
            "per_joint_px": {k: float(v) for k, v in self.per_joint_px.items()},
            "reprojected": {k: [float(v[0]), float(v[1])] for k, v in self.reprojected.items()},
            "joints_used": list(self.joints_used),
            "swap_suspected": bool(self.swap_suspected),
            "swapped_rms_px": None if self.swapped_rms_px is None else float(self.swapped_rms_px),
            "loss": self.loss,
            "focal_prior": float(self.focal_prior),
        }


@dataclass
class _Best:
    params: F64  # (7,)
    frame: int
    cost: float
    sq: float
    converged: bool
    iterations: int
    frame_sq: F64  # (F,)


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


def _solve(
    obs: F64,
    X: F64,
    width: float,
    height: float,
    fov0: float,
    fixed_fov: bool,
    loss: str,
    scale: float,
    yaw_starts: int,
    max_iter: int,
    exhaustive: bool = False,
    focal_prior: float = 0.0,
    coarse_starts: int = COARSE_STARTS,
) -> _Best:
    """Batched LM over (frame, start) pairs; ``obs (J, 2)``, ``X (F, J, 3)``.

    1. every (frame, start) pair -- ``yaw_starts`` yaws and the affine start -- is completed
       in closed form (:func:`start_parameters`) and ranked by its weak-perspective cost;
    2. the best ``coarse_starts`` starts of every frame get ``COARSE_ITERATIONS`` iterations;
    3. the best of those per frame runs on to a loose tolerance (``RANK_TOL``), which ranks
       the frames (``frame_rms_px``);
    4. every other start of the ``REFINE_FRAMES`` best frames is run to the loose tolerance;
    5. the ``POLISH`` best (frame, start) candidates run to full convergence, and the best
       of them is the answer.

    With ``exhaustive`` every (frame, start) pair runs to full convergence instead.
    """
    F = X.shape[0]
    S = yaw_starts + 1  # and the affine start
    delta0 = base_focal(width, fov0)
    pp = principal_point(width, height)

    # With the prior, the focal factor starts at its centre: φ across the picture's longer side
    # (see fit_camera); without it at the paper's f = 1.
    with_prior = focal_prior > 0 and not fixed_fov
    f0 = max(width, height) / width if with_prior else 1.0
    p0, wp_cost, frame_of, diag_b = start_parameters(
        obs, X, delta0, pp, yaw_starts, f0, affine=True
    )
    x_scale = np.ones((F * S, N_PARAMS))
    x_scale[:, 4:7] = diag_b[:, None]
    min_depth = MIN_DEPTH * diag_b
    free = 1 if fixed_fov else 0

    def fun(params, idx, jacobian=True):
        return residuals_and_jacobian(params, X[frame_of[idx]], obs, delta0, pp, jacobian)

    prior = _focal_prior(focal_prior, f0) if with_prior else None
    opts = {"free": free, "min_depth": min_depth, "loss": loss, "scale": scale, "prior": prior}

    def run(idx, state, max_it, **tol):
        if state is None:
            state = lm.start(
                fun, p0[idx], index=idx, min_depth=min_depth, loss=loss, scale=scale, prior=prior
            )
        lm.levenberg_marquardt(
            fun, state, index=idx, x_scale=x_scale[idx], max_iter=max_it, **opts, **tol
        )  # fmt: skip
        return state

    if exhaustive:
        every = np.arange(F * S)
        pool = run(every, None, max_iter)
        pool_idx = every
        polish = np.argsort(pool.cost, kind="stable")[:1]
        return _pick(pool, pool_idx, frame_of, F, int(polish[0]))

    # 2. Coarse pass over the most promising starts of every frame.
    k1 = min(coarse_starts, S)
    order = np.argsort(wp_cost.reshape(F, S), axis=1, kind="stable")[:, :k1]
    coarse_idx = (np.arange(F)[:, None] * S + order).ravel()
    coarse = run(coarse_idx, None, min(COARSE_ITERATIONS, max_iter), **RANK_TOL)
    # 3. The best of them per frame; the most promising frames go on to a loose tolerance.
    best_k = np.argmin(coarse.cost.reshape(F, k1), axis=1)
    pick = np.arange(F) * k1 + best_k
    rank = coarse.take(pick)
    rank_idx = coarse_idx[pick]
    n_rank = min(F, max(RANK_MIN_FRAMES, int(np.ceil(RANK_FRACTION * F))))
    sel = np.argsort(rank.cost, kind="stable")[:n_rank]
    sub = rank.take(sel)
    run(rank_idx[sel], sub, min(RANK_ITERATIONS, max_iter), **RANK_TOL)
    rank.put(sel, sub)
    frame_cost = rank.cost

    # 4. Every other start of the best few frames, also to the loose tolerance.
    top = np.argsort(frame_cost, kind="stable")[: min(REFINE_FRAMES, F)]
    others = (top[:, None] * S + np.arange(S)[None, :]).ravel()
    others = others[~np.isin(others, rank_idx)]
    states = [rank]
    idxs = [rank_idx]
    if len(others):
        states.append(run(others, None, min(EXPLORE_ITERATIONS, max_iter), **RANK_TOL))
        idxs.append(others)
    pool = lm.LMState.concat(states)
    pool_idx = np.concatenate(idxs)

    # 5. The best few candidates overall, to full convergence.
    polish = np.argsort(pool.cost, kind="stable")[: min(POLISH, len(pool.cost))]
    fin = pool.take(polish)
    run(pool_idx[polish], fin, max_iter)
    pool.put(polish, fin)

    return _pick(pool, pool_idx, frame_of, F, int(polish[int(np.argmin(fin.cost))]))


def _focal_prior(kappa: float, f0: float = 1.0) -> lm.PriorFn:
    """The plausibility prior on the focal factor (see :func:`fit_camera`): the residual
    ``κ u √D`` with ``u = log(f / f0)``, so that the cost becomes ``D (1 + κ² u²)``, with ``D``
    the data cost.

    Its Jacobian is ``κ (u ∇√D + √D / f e_f)`` with ``∇√D = (∇D / 2) / √D``.
    """

    def prior(params: F64, data: F64, data_grad: F64 | None) -> tuple[F64, F64 | None]:
        f = params[:, 0, None]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            u = np.log(f / f0)  # NaN for f <= 0: such a step is rejected
            sd = np.sqrt(data)[:, None]
            rp = kappa * u * sd
            if data_grad is None:
                return rp, None
            # An exact fit (D = 0) has ∇D = 0 too, and the first term vanishes.
            Jp = (kappa * u / np.where(sd > 0, sd, np.inf)) * data_grad
        Jp[:, 0] += kappa * sd[:, 0] / f[:, 0]
        return rp, Jp[..., None]

    return prior


def _pick(
    pool: lm.LMState, pool_idx: NDArray[np.intp], frame_of: NDArray[np.intp], F: int, win: int
) -> _Best:
    """The winning problem ``win`` of ``pool`` and the best squared error found per frame."""
    pool_frame = frame_of[pool_idx]
    order = np.lexsort((pool.cost, pool_frame))
    first = order[np.r_[True, pool_frame[order][1:] != pool_frame[order][:-1]]]
    frame_sq = np.full(F, np.inf)
    frame_sq[pool_frame[first]] = pool.sq[first]
    return _Best(
        params=pool.params[win].copy(),
        frame=int(pool_frame[win]),
        cost=float(pool.cost[win]),
        sq=float(pool.sq[win]),
        converged=bool(pool.converged[win]),
        iterations=int(pool.iterations[win]),
        frame_sq=frame_sq,
    )


def _as_names(names: Iterable[str]) -> tuple[str, ...]:
    if isinstance(names, str):
        raise InputError("names must be a sequence of joint names, not a string")
    out = tuple(names)
    if not out or not all(isinstance(n, str) for n in out):
        raise InputError("names must be a non-empty sequence of joint names")
    if len(set(out)) != len(out):
        raise InputError("names must not repeat a joint")
    return out


def _active_mask(active: Any, names: tuple[str, ...]) -> NDArray[np.bool_]:
    J = len(names)
    if active is None:
        return np.ones(J, dtype=bool)
    if isinstance(active, str):
        raise InputError(f"active must be a ({J},) bool mask or a collection of joint names")
    items = list(active)
    if items and all(isinstance(a, str) for a in items):
        unknown = [a for a in items if a not in names]
        if unknown:
            raise InputError(f"active names unknown joints: {unknown}")
        return np.array([n in set(items) for n in names])
    mask = np.asarray(items)
    if mask.shape != (J,) or mask.dtype != np.bool_:
        raise InputError(
            f"active must be a ({J},) bool mask or a collection of joint names, "
            f"got shape {mask.shape} dtype {mask.dtype}"
        )
    return mask.copy()


def fit_camera(
    joints_2d: Any,
    poses: Any,
    image_size: tuple[float, float] | None = None,
    *,
    names: Sequence[str] = JOINTS,
    active: Any = None,
    fov_deg: float | None = None,
    loss: str = "linear",
    loss_scale_px: float | None = None,
    yaw_starts: int = 8,
    check_swap: bool = True,
    max_iter: int = 100,
    exhaustive: bool = False,
    focal_prior: float = DEFAULT_FOCAL_PRIOR,
) -> CameraFit:
    """Fit the camera and pick the start pose of a clip for a picture's 2D joints (paper §5).

    Parameters
    ----------
    joints_2d : (J, 2) float array or Joints2D
        Pixel positions of the joints ``names`` (x right, y down); NaN marks a missing joint.
        An object with ``to_array(names)`` (a :class:`charanim.joints.Joints2D`) is accepted:
        its ``active_mask(names)`` also deactivates joints and its ``width``/``height`` are the
        default ``image_size``.
    poses : (F, J, 3) or (J, 3) float array or Motion
        World positions (Y up) of the same joints in every frame of the clip. An object with
        ``positions`` (a :class:`charanim.motion.Motion`, canonical joint order) is accepted.
    image_size : (width, height)
        Picture size in pixels.
    names : sequence of str
        Joint names of the rows of ``joints_2d`` and ``poses`` (default the canonical
        :data:`charanim.skeleton.JOINTS`).
    active : (J,) bool array or collection of str, optional
        Joints to use; inactive joints are left out of the residuals (paper §5).
    fov_deg : float, optional
        Fix the horizontal field of view ``φ`` (degrees) and leave the focal factor out of the
        unknowns (6 instead of 7). By default ``φ = 22.5°`` (π/8) and ``f`` is fitted.
    loss : {"linear", "huber", "soft_l1"}
        Loss on each joint's pixel distance; the robust ones down-weight a badly placed joint.
    loss_scale_px : float, optional
        Pixel distance where a robust loss turns robust (default 5 % of the diagonal of the
        2D joints' bounding box).
    yaw_starts : int
        Starting cameras per frame, evenly spaced in yaw around the pose; every frame also
        gets one start from its pose's best affine camera.
    check_swap : bool
        Also fit with the picture's left and right labels exchanged and report
        ``swap_suspected``.
    max_iter : int
        LM iteration limit per problem.
    exhaustive : bool
        Run every (frame, start) pair to convergence, as the paper runs every frame, instead
        of the staged search that drops hopeless candidates early (about 10-30x slower; the
        staged search finds the same optimum in most cases, see the tests).
    focal_prior : float
        Strength ``κ >= 0`` of the plausibility prior on the focal factor (default
        :data:`DEFAULT_FOCAL_PRIOR` = 0.5; 0 disables it: the paper's free ``f``, started at
        1). The fit minimises ``D (1 + κ² log² (f / f0))``, with ``D`` the data cost (the
        squared reprojection error, or its robust version) and ``f0 = max(W, H) / W``, the
        focal factor whose field of view across the picture's longer side is ``φ`` (1 for a
        landscape picture; a tall drawing is not given a camera with a vertical field of view
        twice ``φ``, a hand's breadth from the figure). A camera with ``f = f0 e^u`` must lower
        the squared error by the factor ``1 + κ² u²`` to win over ``f0``, so the field of view
        stays near ``φ`` unless the joints clearly demand otherwise. Relative to ``D``, the
        prior needs no pixel scale, does not depend on the number of joints and vanishes on an
        exact fit. The LM starts at ``f0``. The prior is not part of ``rms_px``,
        ``per_joint_px`` or ``frame_rms_px``, and is unused with a fixed ``fov_deg``.

    Returns
    -------
    CameraFit
        Non-convergence is reported in ``converged``, not raised.

    Raises
    ------
    InputError
        Malformed shapes, NaN in ``poses``, fewer than 4 usable joints, collinear 2D joints,
        a bad image size or option (a negative ``focal_prior`` among them).
    """
    names = _as_names(names)
    J = len(names)
    file_active = None
    if hasattr(joints_2d, "to_array"):
        if image_size is None and hasattr(joints_2d, "width"):
            image_size = (joints_2d.width, joints_2d.height)
        if hasattr(joints_2d, "active_mask"):
            file_active = np.asarray(joints_2d.active_mask(names), dtype=bool)
        joints_2d = joints_2d.to_array(names)
    if hasattr(poses, "positions"):
        unknown = [n for n in names if n not in INDEX]
        if unknown:
            raise InputError(f"poses: a Motion holds canonical joints only, not {unknown}")
        poses = np.asarray(poses.positions)[:, [INDEX[n] for n in names]]

    obs_all = np.array(joints_2d, dtype=np.float64)
    if obs_all.shape != (J, 2):
        raise InputError(f"joints_2d must have shape ({J}, 2) for {J} names, got {obs_all.shape}")
    X = np.array(poses, dtype=np.float64)
    if X.ndim == 2:
        X = X[None]
    if X.ndim != 3 or X.shape[1:] != (J, 3) or X.shape[0] == 0:
        raise InputError(f"poses must have shape (F, {J}, 3) or ({J}, 3), got {np.shape(poses)}")
    if not np.all(np.isfinite(X)):
        raise InputError("poses contains NaN or inf")
    if image_size is None:
        raise InputError("image_size is required: (width, height) in pixels")
    try:
        size = np.asarray(image_size, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"image_size must be (width, height), got {image_size!r}") from None
    if size.shape != (2,) or not np.all(np.isfinite(size)) or np.any(size < 1):
        raise InputError(f"image_size must be (width, height) >= 1 pixel, got {image_size!r}")
    width, height = float(size[0]), float(size[1])
    if fov_deg is not None and not (np.isfinite(fov_deg) and 0.0 < fov_deg < 180.0):
        raise InputError(f"fov_deg must be in (0, 180) degrees, got {fov_deg!r}")
    if loss not in lm.LOSSES:
        raise InputError(f"loss must be one of {lm.LOSSES}, got {loss!r}")
    if loss_scale_px is not None and not (np.isfinite(loss_scale_px) and loss_scale_px > 0):
        raise InputError(f"loss_scale_px must be positive, got {loss_scale_px!r}")
    if not isinstance(yaw_starts, int | np.integer) or yaw_starts < 1:
        raise InputError(f"yaw_starts must be a positive integer, got {yaw_starts!r}")
    if not isinstance(max_iter, int | np.integer) or max_iter < 1:
        raise InputError(f"max_iter must be a positive integer, got {max_iter!r}")
    try:
        kappa = float(focal_prior)
    except (TypeError, ValueError):
        kappa = np.nan
    if not (np.isfinite(kappa) and kappa >= 0.0):
        raise InputError(f"focal_prior must be a finite number >= 0, got {focal_prior!r}")

    act = _active_mask(active, names)
    if file_active is not None:
        act &= file_active
    finite = np.all(np.isfinite(obs_all), axis=1)
    usable = act & finite
    n_used = int(usable.sum())
    if n_used < MIN_JOINTS:
        raise InputError(
            f"joints_2d: need at least {MIN_JOINTS} usable joints (active, with finite "
            f"positions), got {n_used}"
        )
    pts = obs_all[usable]
    sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    if sv[0] <= 1e-9 * max(width, height) or sv[1] <= 1e-6 * sv[0]:
        raise InputError("joints_2d are collinear or coincident: the camera is undetermined")

    extent = np.ptp(X[:, usable], axis=1).max(axis=1)  # (F,)
    if not np.any(extent > 0):
        raise InputError("poses are degenerate: the used joints coincide in every frame")

    fixed = fov_deg is not None
    fov0 = float(fov_deg) if fixed else DEFAULT_FOV_DEG
    if loss_scale_px is None:
        extent = np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))
        loss_scale_px = DEFAULT_LOSS_SCALE * float(extent)
    scale = float(loss_scale_px)
    args = (width, height, fov0, fixed, loss, scale, int(yaw_starts), int(max_iter), exhaustive)
    kappa = 0.0 if fixed else kappa

    best = _solve(pts, X[:, usable], *args, kappa)

    swapped_rms = None
    swap = False
    used_idx = np.flatnonzero(usable)
    rms = float(np.sqrt(best.sq / n_used))
    if check_swap:
        mirror = np.array([names.index(m) if (m := mirror_name(n)) in names else i
                           for i, n in enumerate(names)])  # fmt: skip
        usable_sw = usable[mirror]
        if usable_sw.sum() >= MIN_JOINTS:
            sw = _solve(
                obs_all[mirror][usable_sw], X[:, usable_sw], *args, kappa, SWAP_COARSE_STARTS
            )
            swapped_rms = float(np.sqrt(sw.sq / int(usable_sw.sum())))
            swap = bool(swapped_rms < SWAP_RATIO * rms and rms - swapped_rms > SWAP_MIN_GAIN_PX)

    K, R, C, P = camera_matrices(best.params, width, height, fov0)
    pose = X[best.frame]
    proj = project(P, pose)
    err = np.linalg.norm(proj[used_idx] - obs_all[used_idx], axis=1)
    with np.errstate(invalid="ignore"):
        frame_rms = np.sqrt(best.frame_sq / n_used)
    return CameraFit(
        K=K,
        R=R,
        C=C,
        P=P,
        focal_factor=float(best.params[0]),
        fov_deg=effective_fov_deg(float(best.params[0]), fov0),
        start_frame=best.frame,
        rms_px=rms,
        per_joint_px={names[j]: float(e) for j, e in zip(used_idx, err, strict=True)},
        converged=best.converged,
        iterations=best.iterations,
        frame_rms_px=frame_rms,
        swap_suspected=swap,
        swapped_rms_px=swapped_rms,
        joints_used=tuple(names[j] for j in used_idx),
        reprojected={n: (float(proj[j, 0]), float(proj[j, 1])) for j, n in enumerate(names)},
        loss=loss,
        focal_prior=kappa,
    )


__all__ = ["CameraFit", "fit_camera"]
