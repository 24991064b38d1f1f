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
    camera_matrices,
    effective_fov_deg,
    project,
)
from charanim.camera.search import _focal_prior as _focal_prior  # re-exported
from charanim.camera.search import _solve
from charanim.camera.starts import affine_rotation as affine_rotation  # re-exported
from charanim.camera.starts import start_parameters as start_parameters  # re-exported
from charanim.errors import InputError
from charanim.skeleton import INDEX, JOINTS, mirror_name

F64 = NDArray[np.float64]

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
