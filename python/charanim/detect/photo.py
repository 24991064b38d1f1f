"""The photo path of :func:`charanim.detect`: BlazePose's people, landmarks and mask -> joints.

MediaPipe runs its detector once on the whole picture, letterboxed to 224x224. On a wide
picture that makes every person small, and the detector then often finds only one of several
people, or not the one the picture is about. Here it also runs on square windows of the
picture (side: the picture's short side, overlapping by at least 40 %) and the detections of
all windows are merged by the same weighted non-max suppression, in picture pixels.

The 33 BlazePose landmarks map onto charanim's joints (:mod:`charanim.skeleton`; BlazePose's
"left" is the person's own left, as charanim's ``l_``):

=============  ===================================================================
``pelvis``     midpoint of the hips (23, 24)
``spine``      midpoint of ``pelvis`` and ``neck``
``neck``       midpoint of the shoulders (11, 12), as a BVH clip's neck is mapped
``head``       midpoint of the ears (7, 8): the head's centre at eye height
``l_*``        ``left_shoulder`` 11, ``left_elbow`` 13, ``left_wrist`` 15, ``left_hip`` 23,
               ``left_knee`` 25, ``left_ankle`` 27 (``r_*``: the even ones)
=============  ===================================================================

A joint's confidence is the model's visibility of its landmarks (the smallest, for a joint
made of two). A joint outside the picture gets confidence 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Final

import numpy as np

from charanim.detect.blazepose import (
    BlazePose,
    PersonBox,
    PoseLandmarks,
    detection_roi,
    weighted_nms,
)
from charanim.errors import InputError

#: charanim joint -> the BlazePose landmarks it is the mean of.
LANDMARKS_OF: Final[dict[str, tuple[int, ...]]] = {
    "pelvis": (23, 24),
    "neck": (11, 12),
    "head": (7, 8),
    "l_shoulder": (11,),
    "l_elbow": (13,),
    "l_wrist": (15,),
    "r_shoulder": (12,),
    "r_elbow": (14,),
    "r_wrist": (16,),
    "l_hip": (23,),
    "l_knee": (25,),
    "l_ankle": (27,),
    "r_hip": (24,),
    "r_knee": (26,),
    "r_ankle": (28,),
}

#: Windows are added when the picture's long side exceeds its short side by this factor.
TILE_ASPECT: Final[float] = 1.25

#: The largest step from one window to the next, as a fraction of the window's side.
WINDOW_STRIDE: Final[float] = 0.6


def windows(width: int, height: int) -> list[tuple[int, int, int]]:
    """The square windows the detector runs on: ``(x0, y0, side)`` in picture pixels.

    The first is the whole picture (letterboxed by the detector). A picture whose long side
    is more than :data:`TILE_ASPECT` times its short side also gets windows of the short
    side's size along the long side, at most :data:`WINDOW_STRIDE` of a window apart (so
    that each overlaps the next by at least 40 %: a standing person fits the picture's
    height, and is whole in at least one window unless wider than 0.4 of it).
    """
    out = [(0, 0, max(width, height))]
    side = min(width, height)
    long = max(width, height)
    if long <= TILE_ASPECT * side:
        return out
    n = math.ceil((long - side) / (WINDOW_STRIDE * side)) + 1
    for k in range(n):
        start = round(k * (long - side) / (n - 1))
        out.append((start, 0, side) if width >= height else (0, start, side))
    return out


def _shift(p: PersonBox, dx: float, dy: float) -> PersonBox:
    kp = p.keypoints + np.array([dx, dy])
    return PersonBox(p.score, p.face_box + np.array([dx, dy, dx, dy]), kp, detection_roi(kp))


def _radius(p: PersonBox) -> float:
    (x0, y0), (x1, y1) = p.keypoints[0], p.keypoints[1]
    return math.hypot(x1 - x0, y1 - y0)


def prominence(p: PersonBox) -> float:
    """How much a person is the picture's subject: the detector's score times the size of the
    body (the radius of its body circle, pixels)."""
    return p.score * _radius(p)


def find_people(model: BlazePose, rgb: np.ndarray) -> list[PersonBox]:
    """Every person on ``rgb``, the most prominent first (:func:`prominence`).

    Parameters
    ----------
    model : BlazePose
    rgb : (H, W, 3) uint8 array
    """
    h, w = rgb.shape[:2]
    wins = windows(w, h)
    # A window is a view: the detector's crop resamples it as it is, with no copy. The
    # windows' passes run side by side where there are cores for them (detect_many).
    views = [
        rgb if (x0, y0, side) == (0, 0, max(w, h)) else rgb[y0 : y0 + side, x0 : x0 + side]
        for x0, y0, side in wins
    ]
    found: list[PersonBox] = []
    for (x0, y0, _), people in zip(wins, model.detect_many(views), strict=True):
        found += [_shift(p, x0, y0) for p in people]
    if not found:
        return []
    boxes, kps, scores = weighted_nms(
        np.array([p.face_box for p in found]),
        np.array([p.keypoints for p in found]),
        np.array([p.score for p in found]),
    )
    people = sorted(
        (
            PersonBox(float(s), b.astype(np.float64), k.astype(np.float64), detection_roi(k))
            for b, k, s in zip(boxes, kps, scores, strict=True)
        ),
        key=prominence,
        reverse=True,
    )
    # Windows see one person at different scales, and their face boxes may not overlap
    # enough to merge: a person whose hip centre lies within a third of a more prominent
    # person's body radius, at a similar size, is that person.
    kept: list[PersonBox] = []
    for p in people:
        r = _radius(p)
        if not any(
            np.hypot(*(p.keypoints[0] - q.keypoints[0])) < _radius(q) / 3
            and 2 / 3 < r / _radius(q) < 3 / 2
            for q in kept
        ):
            kept.append(p)
    return kept


def person_in_box(
    model: BlazePose, rgb: np.ndarray, box: tuple[float, float, float, float]
) -> PersonBox:
    """The person inside ``box`` (``x0, y0, x1, y1`` pixels), found by running the detector on
    the box and a margin around it; when it finds nobody there, a region made from the box
    itself (upright, centred on it).

    Raises
    ------
    InputError
        If the box is empty or outside the picture.
    """
    h, w = rgb.shape[:2]
    x0, y0, x1, y1 = (float(v) for v in box)
    if not (x1 > x0 and y1 > y0):
        raise InputError(f"--box {x0:g},{y0:g},{x1:g},{y1:g}: x1 must exceed x0 and y1 y0")
    if x1 <= 0 or y1 <= 0 or x0 >= w or y0 >= h:
        raise InputError(f"--box {x0:g},{y0:g},{x1:g},{y1:g} lies outside the {w}x{h} picture")
    margin = 0.25 * max(x1 - x0, y1 - y0)
    cx0, cy0 = max(0, int(x0 - margin)), max(0, int(y0 - margin))
    cx1, cy1 = min(w, math.ceil(x1 + margin)), min(h, math.ceil(y1 + margin))
    sub = np.ascontiguousarray(rgb[cy0:cy1, cx0:cx1])
    inside = [
        p
        for p in find_people(model, sub)
        if x0 <= p.keypoints[0, 0] + cx0 <= x1 and y0 <= p.keypoints[0, 1] + cy0 <= y1
    ]
    if inside:
        return _shift(inside[0], cx0, cy0)
    side = max(x1 - x0, y1 - y0)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    kp = np.array([[cx, cy], [cx, cy - side / 2], [cx, cy - side / 4], [cx, cy - side / 2]])
    return PersonBox(0.0, np.array([x0, y0, x1, y1]), kp, detection_roi(kp))


@dataclass(frozen=True)
class PhotoResult:
    """What the photo path found on one picture.

    Attributes
    ----------
    joints : dict[str, tuple[float, float]]
        charanim joint -> ``(x, y)`` pixels (may lie outside the picture).
    confidence : dict[str, float]
        charanim joint -> [0, 1].
    landmarks : PoseLandmarks
        BlazePose's answer, in picture pixels.
    person : PersonBox
        The person chosen.
    people : list[PersonBox]
        Everyone found, the most prominent first (empty when a box was given).
    index : int or None
        ``person``'s index in ``people`` (None when a box was given).
    """

    joints: dict[str, tuple[float, float]]
    confidence: dict[str, float]
    landmarks: PoseLandmarks
    person: PersonBox
    people: list[PersonBox]
    index: int | None = None


def joints_from_landmarks(
    lm: PoseLandmarks, width: int, height: int
) -> tuple[dict[str, tuple[float, float]], dict[str, float]]:
    """charanim's joints and their confidence from BlazePose's landmarks (see the module).

    Returns
    -------
    joints : dict[str, tuple[float, float]]
    confidence : dict[str, float]
    """
    pts = lm.points
    vis = np.asarray(lm.visibility, dtype=np.float64)
    joints: dict[str, tuple[float, float]] = {}
    conf: dict[str, float] = {}
    for name, ids in LANDMARKS_OF.items():
        xy = pts[list(ids)].mean(axis=0)
        joints[name] = (float(xy[0]), float(xy[1]))
        conf[name] = float(vis[list(ids)].min())
    joints["spine"] = (
        (joints["pelvis"][0] + joints["neck"][0]) / 2,
        (joints["pelvis"][1] + joints["neck"][1]) / 2,
    )
    conf["spine"] = min(conf["pelvis"], conf["neck"])
    for name, (x, y) in joints.items():
        if not (0 <= x < width and 0 <= y < height):
            conf[name] = 0.0
    return joints, conf


def detect_photo(
    rgb: np.ndarray,
    *,
    person: int | None = None,
    box: tuple[float, float, float, float] | None = None,
    passes: int = 1,
    model: BlazePose | None = None,
) -> PhotoResult | None:
    """Find the joints of one person on a photo with BlazePose.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array
    person : int, optional
        Which person (0 = the most prominent); default 0.
    box : (x0, y0, x1, y1), optional
        Look for the person inside this box (pixels) instead.
    passes : int
        Landmark passes: the first on the detector's region, each further one on the region
        the previous landmarks define (as MediaPipe's tracking does on the next video frame).
    model : BlazePose, optional
        A loaded model (default: a new one; the interpreters are cached).

    Returns
    -------
    PhotoResult or None
        None when the detector finds nobody (and no box was given).

    Raises
    ------
    InputError
        If ``person`` is out of range.
    """
    model = BlazePose() if model is None else model
    h, w = rgb.shape[:2]
    if box is not None:
        people: list[PersonBox] = []
        chosen = person_in_box(model, rgb, box)
        k = None
    else:
        people = find_people(model, rgb)
        if not people:
            return None
        k = 0 if person is None else person
        if not 0 <= k < len(people):
            raise InputError(
                f"--person {k}: the picture has {len(people)} person(s) found (0.."
                f"{len(people) - 1})"
            )
        chosen = people[k]
    roi = chosen.roi
    lm = model.landmarks(rgb, roi)
    for _ in range(max(1, passes) - 1):
        roi = detection_roi(lm.auxiliary)  # pose_landmarks_to_roi.pbtxt: the same options
        lm = model.landmarks(rgb, roi)
    joints, conf = joints_from_landmarks(lm, w, h)
    chosen = replace(chosen, roi=roi) if passes > 1 else chosen
    return PhotoResult(joints, conf, lm, chosen, people, k)


__all__ = [
    "LANDMARKS_OF",
    "PhotoResult",
    "detect_photo",
    "find_people",
    "joints_from_landmarks",
    "person_in_box",
    "prominence",
    "windows",
]
