"""Which poses an animation shows: frame selection, resampling, alignment, root motion and
the blend-in from the picture's pose (beyond the paper, which plays the clip as it is, §7).

All functions take and return ``(F, J, 3)`` canonical joint arrays (world units, Y up) and
never loop over frames in Python.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.errors import InputError
from charanim.skeleton import BONES, INDEX

F64 = NDArray[np.float64]

#: The output frame rate ``animate`` caps a clip's own rate at when no rate is given.
MAX_DEFAULT_FPS = 30.0

_SNAP = 1e-4  # relative distance of a rate ratio from an integer that counts as integer

_FRAMES = re.compile(r"^\s*(-?\d*)\s*:\s*(-?\d*)\s*(?::\s*(-?\d*)\s*)?$")

__all__ = [
    "MAX_DEFAULT_FPS",
    "FrameRange",
    "align_to_pose",
    "blend_in",
    "heading",
    "keep_heading",
    "parse_frames",
    "pin_root",
    "resample",
]


@dataclass(frozen=True)
class FrameRange:
    """Clip frames ``start, start + step, ... < stop`` (clip frame numbers, 0-based)."""

    start: int
    stop: int
    step: int

    @property
    def indices(self) -> NDArray[np.int64]:
        """(N,) int array: the selected clip frames."""
        return np.arange(self.start, self.stop, self.step, dtype=np.int64)

    def __len__(self) -> int:
        return len(range(self.start, self.stop, self.step))


def parse_frames(spec: str | slice | tuple[int, ...] | None, n_frames: int) -> FrameRange:
    """Read ``START:STOP[:STEP]`` (STOP exclusive, as a Python slice) against a clip.

    Parameters
    ----------
    spec : str, slice, (start, stop[, step]) tuple or None
        ``None`` selects every frame; empty fields take their default (``:100``,
        ``50:``, ``::2``). Negative numbers are not accepted (say what you mean).
    n_frames : int
        Frames in the clip; STOP is clamped to it.

    Raises
    ------
    InputError
        Malformed syntax, a step below 1, a start past the clip or an empty range.
    """
    if spec is None:
        start, stop, step = 0, n_frames, 1
    else:
        fields: tuple[Any, ...]
        if isinstance(spec, slice):
            fields = (spec.start, spec.stop, spec.step)
        elif isinstance(spec, tuple) and len(spec) in (2, 3):
            fields = (*spec, None)[:3]
        elif isinstance(spec, str):
            m = _FRAMES.match(spec)
            if m is None:
                raise InputError(
                    f"frames {spec!r} is not START:STOP[:STEP] (clip frame numbers, STOP "
                    "exclusive, e.g. 0:120 or 10:200:2)"
                )
            fields = tuple(int(g) if g not in (None, "") else None for g in m.groups())
        else:
            raise InputError(f"frames must be 'START:STOP[:STEP]' or a slice, got {spec!r}")
        for name, value in zip(("START", "STOP", "STEP"), fields, strict=True):
            if value is not None and (not isinstance(value, int | np.integer) or value < 0):
                raise InputError(f"frames: {name} must be a non-negative integer, got {value!r}")
        start = 0 if fields[0] is None else int(fields[0])
        stop = n_frames if fields[1] is None else min(int(fields[1]), n_frames)
        step = 1 if fields[2] is None else int(fields[2])
        if step < 1:
            raise InputError(f"frames: STEP must be at least 1, got {step}")
    if start >= n_frames:
        raise InputError(f"frames: START {start} is past the clip's last frame {n_frames - 1}")
    if stop <= start:
        raise InputError(f"frames {start}:{stop} select no frame (STOP must exceed START)")
    return FrameRange(start, stop, step)


def resample(poses: ArrayLike, source_fps: float, fps: float) -> F64:
    """Resample a pose sequence in time by linear interpolation of joint positions.

    Linear interpolation of positions (not of joint rotations) shortens bones a little
    between far-apart samples; at the usual down-sampling (120 -> 30 fps) every output
    frame falls on a source frame and nothing is interpolated.

    Parameters
    ----------
    poses : (N, J, 3) float array
        Samples at ``source_fps``; sample ``n`` shows time ``n / source_fps``.
    source_fps, fps : float
        Input and output rates, positive.

    Returns
    -------
    (M, J, 3) float array
        ``M = max(1, round(N * fps / source_fps))`` frames (the duration times the rate);
        frame ``m`` shows time ``m / fps``, the last sample held past the end. A ratio
        ``source_fps / fps`` within 1e-4 of an integer ``n`` takes every ``n``-th sample.
    """
    X = np.asarray(poses, dtype=np.float64)
    for name, v in (("source fps", source_fps), ("fps", fps)):
        if not (np.isfinite(v) and v > 0):
            raise InputError(f"{name} must be positive, got {v:g}")
    n = len(X)
    ratio = source_fps / fps
    if ratio >= 1.0 and abs(ratio - round(ratio)) < _SNAP * ratio:
        # A clip's rate is often stored rounded (CMU: frame time 0.0083333 s, 120.0005 fps):
        # a near-integer ratio decimates exactly instead of interpolating by a hair.
        ratio = float(round(ratio))
    m = max(1, round(n / ratio))
    u = np.minimum(np.arange(m) * ratio, n - 1)
    i0 = np.floor(u + 1e-9).astype(np.int64)
    i0 = np.minimum(i0, n - 1)
    i1 = np.minimum(i0 + 1, n - 1)
    w = np.clip(u - i0, 0.0, 1.0)[:, None, None]
    return (1.0 - w) * X[i0] + w * X[i1]


def pin_root(poses: ArrayLike, reference: int = 0) -> F64:
    """In-place motion: remove the pelvis's horizontal travel (X and Z), keep its height.

    Parameters
    ----------
    poses : (F, J, 3) float array
    reference : int
        The frame whose pelvis position the others are pinned to.

    Returns
    -------
    (F, J, 3) float array
    """
    X = np.array(poses, dtype=np.float64)
    pelvis = X[:, INDEX["pelvis"]]
    shift = pelvis - pelvis[reference]
    shift[:, 1] = 0.0
    return X - shift[:, None, :]


def heading(poses: ArrayLike) -> F64:
    """The facing of every pose about the vertical, in radians, unwrapped.

    Measured on the left-to-right vectors of the hips and the shoulders (their sum,
    projected onto the ground), as the angle that the turn ``(x, z) -> (c x + s z, -s x +
    c z)`` of :func:`align_to_pose` increases.

    Parameters
    ----------
    poses : (F, J, 3) float array

    Returns
    -------
    (F,) float array
    """
    X = np.asarray(poses, dtype=np.float64)
    v = X[:, INDEX["l_hip"]] - X[:, INDEX["r_hip"]]
    v = v + X[:, INDEX["l_shoulder"]] - X[:, INDEX["r_shoulder"]]
    return np.unwrap(np.arctan2(-v[:, 2], v[:, 0]))


def keep_heading(
    poses: ArrayLike, fps: float, window: float = 1.0, facing: float | None = None
) -> F64:
    """Turn every pose about the vertical through its pelvis so that the figure keeps
    facing one way: ``facing`` (a :func:`heading`), by default the first frame's.

    A drawing shows one side of a figure; a clip that walks in circles (the zombie walk
    turns 200° and back) shows it from the side and the back, which a picture's shape
    template cannot. Only the slow turn is removed -- the :func:`heading` smoothed over
    ``window`` seconds -- so the sway of the hips and shoulders in every step stays.

    Parameters
    ----------
    poses : (F, J, 3) float array
    fps : float
        Frame rate of ``poses``.
    window : float
        Seconds over which the heading is averaged.
    facing : float, optional
        The heading to keep, radians (e.g. that of the start pose ``X_o``).

    Returns
    -------
    (F, J, 3) float array
    """
    X = np.array(poses, dtype=np.float64)
    size = max(1, round(window * fps))
    raw = heading(X)
    yaw = moving_average(raw, size)
    to = raw[0] if facing is None else float(facing)
    turn = yaw - to
    turn -= 2 * np.pi * np.round(turn[0] / (2 * np.pi))  # the first frame's turn in -pi..pi
    th = -turn
    c, s = np.cos(th), np.sin(th)
    pelvis = X[:, INDEX["pelvis"]][:, None, :]
    d = X - pelvis
    out = d.copy()
    out[..., 0] = c[:, None] * d[..., 0] + s[:, None] * d[..., 2]
    out[..., 2] = -s[:, None] * d[..., 0] + c[:, None] * d[..., 2]
    return out + pelvis


def moving_average(values: ArrayLike, size: int) -> F64:
    """Mean of each ``size`` consecutive values around every position, edges repeated.

    The same as ``scipy.ndimage.uniform_filter1d(values, size, mode="nearest")`` (for even
    sizes the window reaches one further back than forward), without importing scipy.

    Parameters
    ----------
    values : (N,) float array
    size : int
        Window length, at least 1.

    Returns
    -------
    (N,) float array
    """
    x = np.asarray(values, dtype=np.float64)
    size = int(size)
    if size < 1:
        raise InputError(f"the window must hold at least one value, got {size}")
    if len(x) == 0:
        return x.copy()
    before = size // 2
    padded = np.concatenate([np.full(before, x[0]), x, np.full(size - 1 - before, x[-1])])
    sums = np.cumsum(np.concatenate([[0.0], padded]))
    return (sums[size:] - sums[:-size]) / size


def align_to_pose(poses: ArrayLike, target: ArrayLike, frame: int = 0) -> F64:
    """Move a clip onto the start pose: the similarity (uniform scale, turn about the
    vertical, translation) that best maps ``poses[frame]`` onto ``target`` (least squares
    over the joints, Umeyama 1991 restricted to yaw), applied to every frame.

    Used when a character is animated with another clip than the one its camera was
    fitted on: the new clip's world placement, size and heading are arbitrary.

    Parameters
    ----------
    poses : (F, J, 3) float array
    target : (J, 3) float array
    frame : int

    Returns
    -------
    (F, J, 3) float array
    """
    X = np.asarray(poses, dtype=np.float64)
    Y = np.asarray(target, dtype=np.float64)
    src = X[frame]
    mu_s, mu_t = src.mean(axis=0), Y.mean(axis=0)
    a, b = src - mu_s, Y - mu_t
    # Yaw about +Y maps (x, z) -> (c x + s z, -s x + c z); maximise the correlation.
    s_term = float((a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]).sum())
    c_term = float((a[:, 0] * b[:, 0] + a[:, 2] * b[:, 2]).sum())
    theta = np.arctan2(s_term, c_term)
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    rotated = a @ rot.T
    scale = float((rotated * b).sum() / max((a * a).sum(), 1e-300))
    if not scale > 0:
        scale = 1.0
    return (X - mu_s) @ rot.T * scale + mu_t


def _smoothstep(u: F64) -> F64:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def blend_in(poses: ArrayLike, start_pose: ArrayLike, n_blend: int) -> F64:
    """Ease from the picture's pose ``X_o`` into the clip over the first ``n_blend`` frames.

    Frame ``k`` is ``lerp(X_o, X_k, s)`` with ``s = smoothstep(k / n_blend)`` (so frame 0 is
    exactly ``X_o`` and frames from ``n_blend`` on are the clip's), then every bone is
    re-extended from its (already placed) parent to the interpolated length of its two
    ends, so limbs neither shrink nor stretch on the way.

    Parameters
    ----------
    poses : (F, J, 3) float array
    start_pose : (J, 3) float array
    n_blend : int
        Frames to blend over; 0 returns ``poses`` unchanged.

    Returns
    -------
    (F, J, 3) float array
    """
    X = np.array(poses, dtype=np.float64)
    X_o = np.asarray(start_pose, dtype=np.float64)
    n = min(int(n_blend), len(X))
    if n <= 0:
        return X
    s = _smoothstep(np.arange(n) / n)[:, None, None]
    head = X[:n]
    lerp = (1.0 - s) * X_o + s * head
    out = lerp.copy()
    sv = s[:, 0]
    for parent, child in BONES:  # parents come before children in BONES
        p, c = INDEX[parent], INDEX[child]
        d = lerp[:, c] - lerp[:, p]
        norm = np.linalg.norm(d, axis=-1, keepdims=True)
        length = (1.0 - sv) * np.linalg.norm(X_o[c] - X_o[p]) + sv * np.linalg.norm(
            head[:, c] - head[:, p], axis=-1, keepdims=True
        )
        unit = np.divide(d, norm, out=np.zeros_like(d), where=norm > 0)
        out[:, c] = out[:, p] + unit * length
    X[:n] = out
    return X
