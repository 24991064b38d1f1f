"""What the benchmark measures: silhouette IoU, the do-nothing baseline, camera errors, the
part-label accuracy (:func:`part_accuracy`) and the figure's residue on the completed
background (:func:`background_residue`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.camera.model import project
from charanim.errors import InputError
from charanim.fidelity.scene import TruthCamera
from charanim.skeleton import INDEX

F64 = NDArray[np.float64]

#: Alpha (0-1) from which a rendered pixel counts as covered.
ALPHA_THRESHOLD = 0.5


def iou(a: ArrayLike, b: ArrayLike) -> F64:
    """Intersection over union of boolean masks, per leading index.

    Parameters
    ----------
    a, b : (..., H, W) bool arrays

    Returns
    -------
    (...) float array
        1 where both masks are empty.
    """
    a = np.asarray(a, dtype=bool)
    b = np.asarray(b, dtype=bool)
    inter = np.logical_and(a, b).sum(axis=(-2, -1))
    union = np.logical_or(a, b).sum(axis=(-2, -1))
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


def frame_iou(rendered: ArrayLike, truth: ArrayLike) -> F64:
    """:func:`iou` per frame, NaN where the true silhouette is empty (the figure has left
    the picture: the frame says nothing about the animation).

    Parameters
    ----------
    rendered, truth : (N, H, W) bool arrays

    Returns
    -------
    (N,) float array
    """
    t = np.asarray(truth, dtype=bool)
    return np.where(t.any(axis=(-2, -1)), iou(rendered, t), np.nan)


def coverage(frames: ArrayLike) -> NDArray[np.bool_]:
    """Rendered RGBA frames to silhouettes: alpha at or above :data:`ALPHA_THRESHOLD`.

    Parameters
    ----------
    frames : (N, H, W, 4) uint8 array

    Returns
    -------
    (N, H, W) bool array
    """
    f = np.asarray(frames)
    return f[..., 3] >= round(ALPHA_THRESHOLD * 255)


def rigid_baseline(mask: ArrayLike, P: ArrayLike, poses: ArrayLike) -> NDArray[np.bool_]:
    """The do-nothing animation: the start mask moved rigidly with the projected pelvis.

    Parameters
    ----------
    mask : (H, W) bool array
        The picture's silhouette (frame 0).
    P : (3, 4) float array
        The camera the pelvis is projected with.
    poses : (N, 16, 3) float array
        The poses shown; pose 0 is the picture's.

    Returns
    -------
    (N, H, W) bool array
        ``mask`` translated (bilinear, then thresholded at 0.5) by the projected pelvis's
        displacement from pose 0.
    """
    m = np.asarray(mask, dtype=np.float32)
    pelvis = project(P, np.asarray(poses, dtype=np.float64)[:, INDEX["pelvis"]])
    shift = pelvis - pelvis[0]
    h, w = m.shape
    out = np.empty((len(shift), h, w), dtype=bool)
    for k, (dx, dy) in enumerate(shift):  # one warp per frame, not per pixel
        M = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]], dtype=np.float64)
        moved = cv2.warpAffine(m, M, (w, h), flags=cv2.INTER_LINEAR, borderValue=0.0)
        out[k] = moved >= 0.5
    return out


#: Groups of body parts the misses are attributed to (:func:`missed_by_group`).
PART_GROUPS: dict[str, tuple[str, ...]] = {
    "head": ("head", "neck"),
    "trunk": ("chest", "abdomen", "l_clavicle", "r_clavicle"),
    "arms": ("l_upper_arm", "r_upper_arm", "l_forearm", "r_forearm"),
    "hands": ("l_hand", "r_hand"),
    "legs": ("l_thigh", "r_thigh", "l_shin", "r_shin"),
    "feet": ("l_foot", "r_foot"),
}


def missed_by_group(
    rendered: ArrayLike, labels: ArrayLike, part_names: tuple[str, ...]
) -> dict[str, F64]:
    """Where a rendering differs from the truth, per part group: the share of the frame's
    true silhouette that belongs to the group and is not covered, and the covered pixels
    outside the truth whose nearest true pixel belongs to the group (``"extra:<group>"``),
    both as shares of the true silhouette; ``"extra"`` is the sum of the latter.

    Parameters
    ----------
    rendered : (N, H, W) bool array
    labels : (N, H, W) int array
        The truth's part labels (-1 outside the body).
    part_names : tuple of str
        Names of the label values.

    Returns
    -------
    dict of str to (N,) float array
        Keys: the :data:`PART_GROUPS`, ``"extra:"`` + each of them, and ``"extra"``; NaN in
        frames whose truth is empty. The shares and the IoU ``J`` are tied: with ``m`` the
        sum of the group misses and ``e`` the extra share, ``J = (1 - m) / (1 + e)``.
    """
    from scipy.ndimage import distance_transform_edt

    r = np.asarray(rendered, dtype=bool)
    lab = np.asarray(labels)
    truth = lab >= 0
    area = truth.sum(axis=(-2, -1)).astype(np.float64)
    area[area == 0] = np.nan
    miss = truth & ~r
    extra = r & ~truth
    # The label of the nearest true pixel, for every pixel (one distance transform a frame).
    nearest = np.full(lab.shape, -1, dtype=np.int64)
    for k in range(len(lab)):
        if truth[k].any() and extra[k].any():
            iy, ix = distance_transform_edt(~truth[k], return_distances=False, return_indices=True)
            nearest[k] = lab[k][iy, ix]
    out = {}
    for group, names in PART_GROUPS.items():
        ids = [i for i, n in enumerate(part_names) if n in names]
        out[group] = (miss & np.isin(lab, ids)).sum(axis=(-2, -1)) / area
    for group, names in PART_GROUPS.items():
        ids = [i for i, n in enumerate(part_names) if n in names]
        out[f"extra:{group}"] = (extra & np.isin(nearest, ids)).sum(axis=(-2, -1)) / area
    out["extra"] = extra.sum(axis=(-2, -1)) / area
    return out


@dataclass(frozen=True)
class CameraError:
    """How far a fitted camera and start frame are from the truth.

    Attributes
    ----------
    start_frame, true_start_frame : int
    pose_error : float
        Mean joint distance between the fitted and the true start pose after removing
        translation, as a fraction of the figure height (0 when the frame is the true one).
    rms_px : float
        The fit's own reprojection RMS against the (possibly noisy) joints it was given.
    truth_px : float
        RMS pixel distance between the true start pose projected by the fitted camera and
        by the true camera (the exact, noise-free joints).
    rotation_deg : float
        Angle of ``R_fit R_true^T``.
    centre_error : float
        ``|C_fit - C_true|`` as a fraction of the true camera's distance to the figure.
    fov_deg, true_fov_deg : float
        Fitted and true horizontal fields of view.
    """

    start_frame: int
    true_start_frame: int
    pose_error: float
    rms_px: float
    truth_px: float
    rotation_deg: float
    centre_error: float
    fov_deg: float
    true_fov_deg: float


def pose_error(a: ArrayLike, b: ArrayLike, height: float) -> float:
    """Mean joint distance of poses ``a``, ``b`` (J, 3) after removing translation / height."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    d = (a - a.mean(axis=0)) - (b - b.mean(axis=0))
    return float(np.mean(np.linalg.norm(d, axis=1)) / height)


def camera_error(
    fit: dict, positions: ArrayLike, true_start: int, truth: TruthCamera, height: float
) -> CameraError:
    """Compare ``charanim fit --json``'s output with the truth camera.

    Parameters
    ----------
    fit : dict
        The JSON object of ``charanim fit --json`` (``start_frame``, ``P``, ``R``, ``C``,
        ``rms_px``, ``fov_deg``).
    positions : (F, 16, 3) float array
        The clip's joints.
    true_start : int
    truth : TruthCamera
    height : float
        The figure height (world units).
    """
    X = np.asarray(positions, dtype=np.float64)
    f = int(fit["start_frame"])
    R = np.asarray(fit["R"], dtype=np.float64)
    C = np.asarray(fit["C"], dtype=np.float64)
    P = np.asarray(fit["P"], dtype=np.float64)
    cos = np.clip((np.trace(R @ truth.R.T) - 1.0) / 2.0, -1.0, 1.0)
    x_fit = project(P, X[true_start])
    x_true = project(truth.P, X[true_start])
    return CameraError(
        start_frame=f,
        true_start_frame=int(true_start),
        pose_error=pose_error(X[f], X[true_start], height),
        rms_px=float(fit["rms_px"]),
        truth_px=float(np.sqrt(np.mean(np.sum((x_fit - x_true) ** 2, axis=1)))),
        rotation_deg=float(np.degrees(np.arccos(cos))),
        centre_error=float(np.linalg.norm(C - truth.C) / truth.distance),
        fov_deg=float(fit["fov_deg"]),
        true_fov_deg=float(truth.fov_deg),
    )


__all__ = [
    "ALPHA_THRESHOLD",
    "LABEL_COLOURS",
    "PART_GROUPS",
    "PART_LABELS",
    "CameraError",
    "background_residue",
    "camera_error",
    "coverage",
    "frame_iou",
    "iou",
    "label_index",
    "label_picture",
    "missed_by_group",
    "outline_mask",
    "part_accuracy",
    "pose_error",
    "rigid_baseline",
]


#: The part-label measure's labels (issue 18): every part of the truth's body
#: (:mod:`charanim.fidelity.body`) belongs to one, painted one flat colour in the label
#: picture (:func:`label_picture`). Neck and clavicles count as trunk, hands as forearms,
#: feet as shins.
PART_LABELS: dict[str, tuple[str, ...]] = {
    "trunk": ("chest", "abdomen", "l_clavicle", "r_clavicle", "neck"),
    "head": ("head",),
    **{f"{s}_upper_arm": (f"{s}_upper_arm",) for s in "lr"},
    **{f"{s}_lower_arm": (f"{s}_forearm", f"{s}_hand") for s in "lr"},
    **{f"{s}_upper_leg": (f"{s}_thigh",) for s in "lr"},
    **{f"{s}_lower_leg": (f"{s}_shin", f"{s}_foot") for s in "lr"},
}
#: The flat colour (RGB, 0-255) of every label of :data:`PART_LABELS`, at least 120 apart
#: (Euclidean RGB) from each other.
LABEL_COLOURS: dict[str, tuple[int, int, int]] = {
    "trunk": (230, 30, 30),
    "head": (250, 220, 0),
    "l_upper_arm": (0, 160, 0),
    "r_upper_arm": (0, 0, 220),
    "l_lower_arm": (0, 230, 230),
    "r_lower_arm": (230, 0, 230),
    "l_upper_leg": (110, 70, 20),
    "r_upper_leg": (0, 90, 110),
    "l_lower_leg": (250, 150, 110),
    "r_lower_leg": (110, 0, 160),
}


def label_index(labels: ArrayLike, part_names: tuple[str, ...]) -> NDArray[np.int64]:
    """The truth's part labels mapped onto :data:`PART_LABELS` (their order), -1 outside the
    body (and for a part of no label).

    Parameters
    ----------
    labels : (..., H, W) int array
        Indices into ``part_names``, -1 where the ray missed.
    part_names : tuple of str
    """
    lab = np.asarray(labels)
    lut = np.full(len(part_names) + 1, -1, dtype=np.int64)  # the last entry: label -1
    for k, parts in enumerate(PART_LABELS.values()):
        for i, n in enumerate(part_names):
            if n in parts:
                lut[i] = k
    return lut[np.where(lab >= 0, lab, len(part_names))]


def label_picture(
    labels: ArrayLike, part_names: tuple[str, ...], background: ArrayLike
) -> NDArray[np.uint8]:
    """A picture with every label of :data:`PART_LABELS` painted its flat colour.

    Parameters
    ----------
    labels : (H, W) int array
        The truth's part labels of the picture (-1 outside the body).
    part_names : tuple of str
    background : (H, W, 3) uint8 array
        What shows outside the body (the scene's picture there).

    Returns
    -------
    (H, W, 3) uint8 array
    """
    idx = label_index(labels, part_names)
    colours = np.array(list(LABEL_COLOURS.values()), dtype=np.uint8)
    out = np.array(background, dtype=np.uint8, copy=True)
    out[idx >= 0] = colours[idx[idx >= 0]]
    return out


def part_accuracy(frames: ArrayLike, labels: ArrayLike, part_names: tuple[str, ...]) -> F64:
    """Per frame, the share of the figure's pixels drawn with the right part's colour.

    Over the pixels that both the truth's silhouette and the rendering cover (alpha at
    least :data:`ALPHA_THRESHOLD`; the IoU measures the rest), a pixel is right when its
    nearest colour of :data:`LABEL_COLOURS` is the truth's label there. A ghost sleeve (an
    arm's colour left on the trunk when the arm rises) or an arm drawn behind the trunk it
    is in front of is wrong.

    Parameters
    ----------
    frames : (N, H, W, 4) uint8 array
        The animation of the label picture (:func:`label_picture`), straight RGBA.
    labels : (N, H, W) int array
        The truth's part labels of every frame.
    part_names : tuple of str

    Returns
    -------
    (N,) float array
        NaN where the two share no pixel.
    """
    f = np.asarray(frames)
    truth = label_index(labels, part_names)
    if f.ndim != 4 or f.shape[-1] != 4 or f.shape[:3] != truth.shape:
        raise InputError(f"frames {f.shape} do not match the labels {truth.shape} (N, H, W, 4)")
    colours = np.array(list(LABEL_COLOURS.values()), dtype=np.float64)
    out = np.full(len(f), np.nan)
    for k in range(len(f)):
        both = (truth[k] >= 0) & (f[k, ..., 3] >= ALPHA_THRESHOLD * 255)
        if not both.any():
            continue
        rgb = f[k, ..., :3][both].astype(np.float64)
        d = ((rgb[:, None, :] - colours[None]) ** 2).sum(axis=2)
        out[k] = float((np.argmin(d, axis=1) == truth[k][both]).mean())
    return out


def outline_mask(polygons: Sequence[ArrayLike], shape: tuple[int, int]) -> NDArray[np.bool_]:
    """The pixels whose centre lies inside the union of ``polygons`` (a hand-drawn outline).

    Parameters
    ----------
    polygons : sequence of (K, 2) float arrays
        ``x, y`` in picture pixels with pixel corners at integers (COCO's convention: the
        centre of pixel ``(row i, column j)`` is ``(j + 0.5, i + 0.5)``).
    shape : (H, W)

    Returns
    -------
    (H, W) bool array
    """
    h, w = shape
    yc, xc = np.mgrid[0:h, 0:w].astype(np.float64) + 0.5  # pixel centres
    out = np.zeros(shape, dtype=bool)
    for poly in polygons:
        p = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
        if len(p) < 3 or not np.isfinite(p).all():
            raise InputError(f"an outline polygon needs 3 or more finite vertices, got {p.shape}")
        # Even-odd rule: a centre is inside when a ray to +x crosses the outline an odd
        # number of times (an edge counts where it spans the centre's y, half-open).
        inside = np.zeros(shape, dtype=bool)
        for (x0, y0), (x1, y1) in zip(p, np.roll(p, -1, axis=0), strict=True):
            spans = (y0 <= yc) != (y1 <= yc)
            with np.errstate(divide="ignore", invalid="ignore"):
                x_at = x0 + (yc - y0) * (x1 - x0) / (y1 - y0)
            inside ^= spans & (xc < x_at)
        out |= inside
    return out


def background_residue(
    picture: ArrayLike, background: ArrayLike, figure: ArrayLike
) -> tuple[float, NDArray[np.bool_]]:
    """The share of the figure left on the completed background (issue 18).

    Completion (:func:`charanim.completion.complete`) replaces the pixels of its hole and
    keeps every other pixel of the picture exactly, so a pixel of the figure whose colour
    the background kept unchanged was never completed: it is residue (a beanie on the snow
    after the skier walks away).

    Parameters
    ----------
    picture : (H, W, 3|4) uint8 array
        The picture the character was prepared from.
    background : (H, W, 3|4) uint8 array
        The completed background (``background.png``).
    figure : (H, W) bool array
        The true figure (a hand-drawn outline: :func:`outline_mask`, or a truth scene's
        mask).

    Returns
    -------
    share : float
        Residue pixels over the figure's pixels.
    residue : (H, W) bool array
    """
    pic = np.asarray(picture)[..., :3]
    bg = np.asarray(background)[..., :3]
    fig = np.asarray(figure, dtype=bool)
    if pic.shape != bg.shape or pic.shape[:2] != fig.shape or not fig.any():
        raise InputError(
            f"picture {pic.shape}, background {bg.shape} and a non-empty figure {fig.shape} "
            "must share their size"
        )
    residue = fig & (pic == bg).all(axis=-1)
    return float(residue.sum() / fig.sum()), residue
