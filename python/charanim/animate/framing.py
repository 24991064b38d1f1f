"""Root motion and framing: whether a clip's travel is kept, followed by a virtual camera or
removed, so that the figure never leaves the output silently (beyond the paper, whose camera
stays where the picture puts it, §7).

Why figures leave the picture: the camera fitted to a drawing (paper §4) is free in pitch
(a drawing has no perspective cues), and the fits of the bundled drawings look 20-40° up or
down. Travel along the floor then moves the figure up or down the picture at nearly its
size -- the "flies off the top" of a walk or a jump -- and a walk towards the camera blows
it up. Up axis and units are not the cause: :func:`charanim.motion.load_motion` turns every
clip Y-up, and a clip in metres or far from the origin animates like its centimetre twin at
the origin (tests/animate/test_framing.py).

Three modes (:data:`ROOT_MOTIONS`):

``keep``
    The clip's travel as it is (the paper).
``follow``
    The camera translates with the figure's smoothed horizontal travel
    (:func:`follow_offsets`, a 1 s running mean, so each stride's sway stays): the figure
    keeps its place and size in the output, and the background moves instead -- panned and
    zoomed (:func:`background_views`) as the picture's plane would be seen from the moving
    camera, over the picture extended beyond its borders (its mirror image, blurred with distance:
    :func:`extended_background`).
``in-place``
    The pelvis pinned horizontally (:func:`~charanim.animate.clip.pin_root`).

The default (:func:`choose_root_motion`) keeps the travel while the figure stays in view, near
its start depth and on its floor, and follows otherwise, with a one-line note.

All functions work on whole ``(F, J, 3)`` arrays; none loops over frames in Python.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.errors import InputError
from charanim.skeleton import BONES, INDEX

F64 = NDArray[np.float64]

#: The root-motion modes ``animate(root_motion=...)`` and ``--root-motion`` take.
ROOT_MOTIONS = ("keep", "follow", "in-place")

#: Seconds over which :func:`follow_offsets` averages the pelvis's travel.
FOLLOW_WINDOW = 1.0
#: The default keeps the travel only while, in every frame, at least this share of the
#: joints and bone midpoints projects inside the output ...
IN_VIEW_SHARE = 0.9
#: (a frame counts as out of view only where following the figure would show this much more
#: of it) ...
TRAVEL_SHARE = 0.1
#: ... and the pelvis's depth stays within this factor of the start frame's (nearer or
#: farther, the figure would grow or shrink by as much).
DEPTH_FACTOR = 1.6
#: ... and the travel moves the pelvis up or down the picture by at most this share of the
#: figure's height there (a camera fitted looking up or down turns travel along the floor
#: into a rise or fall on the picture: the figure would float off its floor).
FLOAT_SHARE = 0.25
#: The background's zoom is held within [1 / MAX_ZOOM, MAX_ZOOM].
MAX_ZOOM = 3.0
#: The extension beyond the picture's borders is its blurred mirror from this share of its
#: longer side away on (sharp right at the border).
BLUR_FROM = 0.12
#: Pixels of the picture's longer side the extension beyond its borders is completed at.
EXTEND_AT_PX = 240

__all__ = [
    "DEPTH_FACTOR",
    "FLOAT_SHARE",
    "FOLLOW_WINDOW",
    "IN_VIEW_SHARE",
    "MAX_ZOOM",
    "ROOT_MOTIONS",
    "TRAVEL_SHARE",
    "RootPlan",
    "background_canvas",
    "background_views",
    "choose_root_motion",
    "extended_background",
    "follow_offsets",
    "shown_share",
]


def _odd_window(fps: float, window: float) -> int:
    n = max(1, round(window * fps))
    return n if n % 2 else n + 1


def follow_offsets(poses: ArrayLike, fps: float, window: float = FOLLOW_WINDOW) -> F64:
    """The horizontal travel a following camera takes out: the pelvis's ground track
    averaged over ``window`` seconds, relative to frame 0.

    The running mean is taken over an odd number of frames with the track continued
    point-symmetrically past both ends, so a steady walk is followed exactly to its last
    frame and frame 0's offset is exactly zero (the first frame stays the picture's).

    Parameters
    ----------
    poses : (F, J, 3) float array
    fps : float
        Frame rate of ``poses``.
    window : float
        Seconds averaged over.

    Returns
    -------
    (F, 3) float array
        Offsets with ``y = 0``; ``poses - offsets[:, None]`` is what the camera sees.
    """
    X = np.asarray(poses, dtype=np.float64)
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be positive, got {fps!r}")
    track = X[:, INDEX["pelvis"]][:, [0, 2]]
    n = len(track)
    size = min(_odd_window(fps, window), 2 * n - 1)
    half = size // 2
    mean = track
    if half > 0:  # (a window of one frame, at a rate below 1.5 fps, follows every frame)
        padded = np.pad(track, ((half, half), (0, 0)), mode="reflect", reflect_type="odd")
        sums = np.cumsum(np.concatenate([np.zeros((1, 2)), padded]), axis=0)
        mean = (sums[size:] - sums[:-size]) / size
    out = np.zeros((n, 3))
    out[:, [0, 2]] = mean - mean[0]
    return out


def _points(poses: F64) -> F64:
    """Joints and bone midpoints, (F, J + B, 3): what of a figure should be in view."""
    p = np.array([INDEX[a] for a, _ in BONES])
    c = np.array([INDEX[b] for _, b in BONES])
    return np.concatenate([poses, 0.5 * (poses[:, p] + poses[:, c])], axis=1)


def _camera_coords(points: F64, R: F64, C: F64) -> F64:
    return (points - C) @ R.T


def _pixels(q: F64, K: F64) -> F64:
    z = q[..., 2:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = q[..., :2] / z
    return uv @ K[:2, :2].T + K[:2, 2]


def shown_share(poses: ArrayLike, K: ArrayLike, R: ArrayLike, C: ArrayLike, size) -> F64:
    """Per frame, the share of the figure's joints and bone midpoints that the camera
    ``K, R, C`` projects inside a ``size = (width, height)`` picture (points behind the
    camera count as outside).

    Returns
    -------
    (F,) float array
    """
    q = _camera_coords(_points(np.asarray(poses, np.float64)), np.asarray(R), np.asarray(C))
    uv = _pixels(q, np.asarray(K, np.float64))
    w, h = size
    inside = (
        (q[..., 2] > 0)
        & (uv[..., 0] >= -0.5)
        & (uv[..., 0] <= w - 0.5)
        & (uv[..., 1] >= -0.5)
        & (uv[..., 1] <= h - 0.5)
    )
    return inside.mean(axis=1)


@dataclass(frozen=True)
class RootPlan:
    """What :func:`choose_root_motion` decided.

    Attributes
    ----------
    mode : {"keep", "follow"}
    offsets : (F, 3) float array
        The travel taken out of the poses (zeros for ``keep``).
    note : str or None
        One line saying what was done and why, for the user (None when the travel is kept).
    """

    mode: str
    offsets: F64
    note: str | None


def choose_root_motion(
    poses: ArrayLike,
    K: ArrayLike,
    R: ArrayLike,
    C: ArrayLike,
    size: tuple[int, int],
    fps: float,
    *,
    start_depth: float | None = None,
    source_frames: ArrayLike | None = None,
) -> RootPlan:
    """The default root motion: keep the travel while the figure stays in view, else follow.

    Kept only if in every frame at least :data:`IN_VIEW_SHARE` of the joints and bone
    midpoints project inside the output (or following would show no more than
    :data:`TRAVEL_SHARE` more of them: the travel is not what takes them out), the
    pelvis's depth stays within :data:`DEPTH_FACTOR` of ``start_depth`` (both ways), and
    the travel moves the pelvis up or down the picture by at most :data:`FLOAT_SHARE` of
    the figure's height in frame 0 (the camera a drawing is fitted with is free in pitch,
    so a walk away from it rises on the picture; a jump's own rise is not travel).

    Parameters
    ----------
    poses : (F, J, 3) float array
        The poses with their travel.
    K, R, C : camera
    size : (width, height)
        The picture's size (the output's, before any scaling).
    fps : float
    start_depth : float, optional
        The depth the figure's size is judged against; default frame 0's pelvis depth.
    source_frames : (F,) float array, optional
        Clip frame numbers, for the note.
    """
    X = np.asarray(poses, dtype=np.float64)
    R, C = np.asarray(R, np.float64), np.asarray(C, np.float64)
    offsets = follow_offsets(X, fps)
    share = shown_share(X, K, R, C, size)
    # Out of view because of the travel: a limb that reaches past the picture's border in
    # place (a tight drawing's raised arms) is no reason to move the camera.
    followed = shown_share(X - offsets[:, None], K, R, C, size)
    depth = (X[:, INDEX["pelvis"]] - C) @ R[2]
    ref = float(depth[0] if start_depth is None else start_depth)
    ratio = depth / ref
    bad_view = (share < IN_VIEW_SHARE) & (share < followed - TRAVEL_SHARE)
    bad_depth = (ratio > DEPTH_FACTOR) | (ratio < 1.0 / DEPTH_FACTOR)
    K = np.asarray(K, np.float64)
    pelvis = INDEX["pelvis"]
    rows = _pixels(_camera_coords(X, R, C), K)[..., 1]  # (F, J) picture rows
    moved = rows[:, pelvis] - _pixels(_camera_coords(X - offsets[:, None], R, C), K)[:, pelvis, 1]
    bad_float = np.abs(moved) > FLOAT_SHARE * float(np.ptp(rows[0]))
    bad = bad_view | bad_depth | bad_float
    if not bad.any():
        return RootPlan("keep", np.zeros((len(X), 3)), None)
    k = int(np.argmax(bad))
    frame = k if source_frames is None else float(np.asarray(source_frames)[k])
    if bad_view[k]:
        why = "leaves the picture"
    elif bad_depth[k]:
        why = "comes near the camera" if ratio[k] < 1 else "walks far from the camera"
    else:
        why = "lifts the figure off its floor on the picture"
    note = (
        f"the clip's travel {why} at clip frame {frame:.0f}: the view follows the figure "
        "(--root-motion keep to keep the travel, in-place to pin it)"
    )
    return RootPlan("follow", offsets, note)


def background_views(
    start_point: ArrayLike, offsets: ArrayLike, K: ArrayLike, R: ArrayLike, C: ArrayLike
) -> F64:
    """Per frame, the 2D similarity that shows the picture's background as seen from a
    camera moved by ``offsets``.

    The background is taken as the plane through ``start_point`` (the figure's place in
    the picture) facing the camera. The camera moved by ``d`` sees the plane's point where
    the figure would stand with its travel, ``a = P (start_point + d)``, at the figure's
    place ``b = P start_point``, magnified by the ratio of their depths (held within
    :data:`MAX_ZOOM`; a point that would come nearer than ``1 / MAX_ZOOM`` of the start
    depth is taken at that depth).

    Parameters
    ----------
    start_point : (3,) float array
    offsets : (F, 3) float array
    K, R, C : camera

    Returns
    -------
    (F, 2, 3) float array
        ``M`` per frame: a picture pixel ``u`` of the background is shown at
        ``M[:, :2] @ u + M[:, 2]`` (picture pixels); frame 0 with zero offset is the identity.
    """
    K = np.asarray(K, np.float64)
    R, C = np.asarray(R, np.float64), np.asarray(C, np.float64)
    p0 = np.asarray(start_point, np.float64)
    d = np.asarray(offsets, np.float64)
    q0 = _camera_coords(p0[None], R, C)[0]
    if not q0[2] > 0:
        raise InputError("the figure's start point is behind the camera")
    q = _camera_coords(p0 + d, R, C)
    q[:, 2] = np.maximum(q[:, 2], q0[2] / MAX_ZOOM)
    a = _pixels(q, K)
    b = _pixels(q0[None], K)[0]
    s = np.clip(q[:, 2] / q0[2], 1.0 / MAX_ZOOM, MAX_ZOOM)
    M = np.zeros((len(d), 2, 3))
    M[:, 0, 0] = M[:, 1, 1] = s
    M[:, :, 2] = b - s[:, None] * a
    return M


def extended_background(background: ArrayLike, pad: tuple[int, int, int, int]) -> NDArray[np.uint8]:
    """The picture's completed background extended beyond its borders.

    The border of ``pad = (left, top, right, bottom)`` pixels continues the picture as its
    mirror image across each border (the colours and texture at the border go on), blended
    with distance into a blur of that mirror (no recognisable detail far from the picture),
    made on the picture shrunk to :data:`EXTEND_AT_PX` pixels a side and enlarged back; the
    picture itself is kept pixel for pixel. A picture of one colour extends in that colour.

    Parameters
    ----------
    background : (H, W, 3|4) uint8 array
    pad : 4 non-negative ints

    Returns
    -------
    (H + top + bottom, W + left + right, C) uint8 array
    """
    import cv2

    bg = np.asarray(background)
    left, top, right, bottom = (max(0, int(v)) for v in pad)
    h, w = bg.shape[:2]
    if not (left or top or right or bottom):
        return bg.copy()
    full_w, full_h = w + left + right, h + top + bottom
    k = max(1.0, max(w, h) / EXTEND_AT_PX)
    sw, sh = max(2, round(w / k)), max(2, round(h / k))
    sl, st = int(np.ceil(left / k)), int(np.ceil(top / k))
    sr, sb = int(np.ceil(right / k)), int(np.ceil(bottom / k))
    small = cv2.resize(np.ascontiguousarray(bg), (sw, sh), interpolation=cv2.INTER_AREA)
    mirror = np.pad(small, ((st, sb), (sl, sr), (0, 0)), mode="symmetric").astype(np.float32)
    size = max(sw, sh)
    blurred = cv2.GaussianBlur(mirror, (0, 0), sigmaX=0.1 * size, borderType=cv2.BORDER_REFLECT)
    if blurred.ndim == 2:  # OpenCV drops a single channel's axis
        blurred = blurred[..., None]
    # Distance (small pixels) from the picture's rectangle: 0 inside, full blur from
    # BLUR_FROM of its size on (a mirror's sharp copy of what stands at a border -- a
    # skier's skis -- would read as a second object).
    x = np.arange(mirror.shape[1], dtype=np.float32)
    y = np.arange(mirror.shape[0], dtype=np.float32)
    dx = np.maximum(np.maximum(sl - x, x - (sl + sw - 1)), 0)
    dy = np.maximum(np.maximum(st - y, y - (st + sh - 1)), 0)
    t = np.clip(np.hypot(dx[None, :], dy[:, None]) / (BLUR_FROM * size), 0.0, 1.0)[..., None]
    small_out = np.clip(np.rint(mirror * (1 - t) + blurred * t), 0, 255).astype(np.uint8)
    # The small canvas covers at least the full one; enlarge it so its pixel (sl, st) lands
    # on the picture's (left, top).
    M = np.array([[k, 0.0, left - k * sl + 0.5 * (k - 1)], [0.0, k, top - k * st + 0.5 * (k - 1)]])
    out = cv2.warpAffine(
        small_out, M, (full_w, full_h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    if out.ndim == 2:
        out = out[..., None]
    out[top : top + h, left : left + w] = bg
    return out


def background_canvas(background: ArrayLike, views: ArrayLike) -> tuple[NDArray[np.uint8], F64]:
    """The background extended as far as ``views`` look past it (at most
    :data:`MAX_ZOOM` of its longer side), and the offset ``(x, y)`` of the picture's pixel
    ``(0, 0)`` in it.

    Parameters
    ----------
    background : (H, W, 3|4) uint8 array
    views : (F, 2, 3) float array
        Per frame, picture pixel ``u`` -> ``views[f, :, :2] @ u + views[f, :, 2]``, the
        shown picture-sized window (:func:`background_views`, then any zoom).
    """
    bg = np.asarray(background)
    h, w = bg.shape[:2]
    M = np.asarray(views, dtype=np.float64)
    corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]])
    # Invert u -> s u + t for the output's corners: where each view looks.
    s = M[:, 0, 0][:, None, None]
    u = (corners[None] - M[:, None, :, 2]) / s
    lo, hi = u.reshape(-1, 2).min(axis=0), u.reshape(-1, 2).max(axis=0)
    limit = MAX_ZOOM * max(w, h)
    left = int(np.ceil(np.clip(-lo[0], 0, limit)))
    top = int(np.ceil(np.clip(-lo[1], 0, limit)))
    right = int(np.ceil(np.clip(hi[0] - (w - 1), 0, limit)))
    bottom = int(np.ceil(np.clip(hi[1] - (h - 1), 0, limit)))
    canvas = extended_background(bg, (left, top, right, bottom))
    return np.ascontiguousarray(canvas), np.array([left, top], np.float64)
