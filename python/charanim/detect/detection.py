""":func:`detect`: the joints and the silhouette of the person in a picture, found by itself.

Two paths, and a chooser between them:

* the **photo** path (:mod:`charanim.detect.photo`): MediaPipe's BlazePose detector and
  landmark model;
* the **drawing** path (:mod:`charanim.detect.drawing`): the figure's mask from the paper
  background and joints from its shape, for children's drawings, on which BlazePose fails
  (it finds nobody, or a figure lying on its side).

With ``source="auto"`` the photo path runs first and is kept when it finds an upright person
(:data:`MAX_TILT_DEG`) that the landmark model confirms (pose presence at least
:data:`MIN_PRESENCE`); otherwise the drawing path runs. :attr:`Detection.reason` says why.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

import numpy as np

from charanim.errors import ImageError, InputError
from charanim.joints import MARGIN, Joints2D
from charanim.skeleton import JOINTS

#: Joints whose confidence is below this go to ``inactive``.
CONFIDENCE_THRESHOLD: Final[float] = 0.5

#: The photo path is trusted only for people this close to upright (degrees from vertical).
MAX_TILT_DEG: Final[float] = 45.0

#: ... and whose landmark model's pose presence flag is at least this.
MIN_PRESENCE: Final[float] = 0.5

#: The drawing path's answer is taken when its score is at least this (a figure without
#: limbs, fitted with standing proportions, scores 0.1).
MIN_DRAWING_SCORE: Final[float] = 0.2

#: The sources :func:`detect` takes.
SOURCES: Final[tuple[str, ...]] = ("auto", "photo", "drawing")


@dataclass(frozen=True)
class Detection:
    """What :func:`detect` found on a picture.

    Attributes
    ----------
    joints : Joints2D
        charanim's 16 joints, with each one's confidence; those below the threshold (or out of
        the picture) are ``inactive``.
    mask : (H, W) float32 array
        The person's soft silhouette, [0, 1].
    score : float
        How sure the path is that it found a person, [0, 1].
    box : (x0, y0, x1, y1)
        The person's box in pixels.
    source : str
        ``"photo"`` or ``"drawing"``: the path used.
    reason : str
        Why the chooser took that path.
    people : list of (x0, y0, x1, y1)
        Every person the photo path found (boxes, the most prominent first; the chosen one
        among them); empty for a drawing or a given box.
    person : int or None
        The index in ``people`` of the one chosen.
    warnings : tuple of str
        Things the user should know (joints cut by the border, several people).
    """

    joints: Joints2D
    mask: np.ndarray
    score: float
    box: tuple[float, float, float, float]
    source: str
    reason: str = ""
    people: list[tuple[float, float, float, float]] = field(default_factory=list)
    person: int | None = None
    warnings: tuple[str, ...] = ()


def _rgb_of(image: str | os.PathLike[str] | np.ndarray) -> tuple[np.ndarray, str, np.ndarray]:
    """The picture as (H, W, 3) uint8 RGB, what to call it, and the (H, W, 3|4) original."""
    if isinstance(image, str | os.PathLike):
        from charanim.image import read_image

        rgba = read_image(image)
        name = str(Path(image))
    else:
        arr = np.asarray(image)
        if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (3, 4):
            raise ImageError(
                "detect: the picture must be an (H, W, 3) or (H, W, 4) uint8 array, got "
                f"{arr.dtype} {arr.shape}"
            )
        if arr.shape[0] < 1 or arr.shape[1] < 1:
            raise ImageError(f"detect: the picture has no pixels ({arr.shape})")
        rgba = arr
        name = "the picture"
    return np.ascontiguousarray(rgba[..., :3]), name, rgba


def _clip_box(b: tuple[float, ...], w: int, h: int) -> tuple[float, float, float, float]:
    x0, y0, x1, y1 = (float(v) for v in b)
    return (max(0.0, x0), max(0.0, y0), min(float(w), x1), min(float(h), y1))


def _box_of(mask: np.ndarray, joints: dict[str, tuple[float, float]], w: int, h: int) -> tuple:
    inside = mask > 0.5
    rows, cols = np.flatnonzero(inside.any(axis=1)), np.flatnonzero(inside.any(axis=0))
    if len(cols):
        return (float(cols[0]), float(rows[0]), float(cols[-1] + 1), float(rows[-1] + 1))
    pts = np.array(list(joints.values()), dtype=np.float64).reshape(-1, 2)
    return _clip_box((*pts.min(0), *pts.max(0)), w, h)


def _joints2d(
    joints: dict[str, tuple[float, float]],
    confidence: dict[str, float],
    w: int,
    h: int,
    threshold: float,
) -> tuple[Joints2D, list[str], list[str]]:
    """Joints2D from a path's joints; also the joints outside the picture and the doubtful."""
    placed: dict[str, tuple[float, float]] = {}
    outside, doubtful = [], []
    for name in JOINTS:
        if name not in joints:
            continue
        x, y = joints[name]
        if not (0 <= x < w and 0 <= y < h):
            outside.append(name)
        elif confidence.get(name, 0.0) < threshold:
            doubtful.append(name)
        # Joints2D refuses a joint far beyond the border (a mistake in a hand-made file).
        if -MARGIN * w <= x <= (1 + MARGIN) * w and -MARGIN * h <= y <= (1 + MARGIN) * h:
            placed[name] = (round(float(x), 2), round(float(y), 2))  # a hundredth of a pixel
    conf = {n: float(np.clip(confidence.get(n, 0.0), 0.0, 1.0)) for n in joints if n in JOINTS}
    for n in outside:
        conf[n] = 0.0
    inactive = frozenset(outside + doubtful + [n for n in JOINTS if n not in joints])
    return Joints2D(w, h, placed, inactive, conf), outside, doubtful


def _drawing_module():  # type: ignore[no-untyped-def]
    try:
        from charanim.detect import drawing
    except ImportError:
        return None
    return drawing


def _parse_box(box: object) -> tuple[float, float, float, float] | None:
    if box is None:
        return None
    values = list(box)  # type: ignore[call-overload]
    if len(values) != 4 or not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
        raise InputError(f"box must be four finite numbers x0, y0, x1, y1, got {box!r}")
    return (float(values[0]), float(values[1]), float(values[2]), float(values[3]))


def detect(
    image: str | os.PathLike[str] | np.ndarray,
    *,
    person: int | None = None,
    box: tuple[float, float, float, float] | None = None,
    source: str = "auto",
    threshold: float = CONFIDENCE_THRESHOLD,
) -> Detection:
    """Find the joints and the silhouette of the person in a picture.

    Parameters
    ----------
    image : path-like or (H, W, 3|4) uint8 array
        The picture (a path is read with :func:`charanim.image.read_image`).
    person : int, optional
        Which of several people (0 = the most prominent, the default); photo path only.
    box : (x0, y0, x1, y1), optional
        The person's box in pixels: look there (photo path only).
    source : {"auto", "photo", "drawing"}
        The path; ``"auto"`` chooses (see the module).
    threshold : float
        Joints with a lower confidence go to ``inactive``.

    Returns
    -------
    Detection

    Raises
    ------
    InputError
        When nobody is found (the message names ``charanim edit``), ``person`` is out of range,
        ``box`` is malformed, or the drawing path is asked for and missing.
    ImageError
        If the picture cannot be read.
    ModelFileError
        If a model file is missing or corrupt.
    """
    if source not in SOURCES:
        raise InputError(f"source must be one of {', '.join(SOURCES)}, got {source!r}")
    if person is not None and (not isinstance(person, int) or person < 0):
        raise InputError(f"person must be a non-negative integer, got {person!r}")
    box = _parse_box(box)
    rgb, name, rgba = _rgb_of(image)
    h, w = rgb.shape[:2]
    # The drawing path (and scikit-image under it) is imported only when it is needed:
    # a photo the pose detector reads never loads it.
    drawing = _drawing_module() if source == "drawing" else None
    if source == "drawing" and drawing is None:
        raise InputError("the drawing path (charanim.detect.drawing) is not in this build")
    if source == "drawing" and (person is not None or box is not None):
        raise InputError("person= and box= apply only to the photo path")

    reason = ""
    if source in ("auto", "photo"):
        from charanim.detect.photo import detect_photo

        found = detect_photo(rgb, person=person, box=box)
        if found is not None:
            tilt = abs(math.degrees(found.person.roi.rotation))
            presence = found.landmarks.pose_presence
            upright = tilt <= MAX_TILT_DEG and presence >= MIN_PRESENCE
            if source == "photo" or upright or box is not None or person is not None:
                return _photo_detection(found, w, h, threshold, source, tilt, presence)
            reason = (
                f"the pose detector's person is tilted by {tilt:.0f} degrees"
                if tilt > MAX_TILT_DEG
                else f"the landmark model doubts its person (presence {presence:.2f})"
            )
        else:
            reason = "the pose detector finds no person"
        if source == "auto" and box is None and person is None:
            drawing = _drawing_module()
        if source == "photo" or drawing is None or box is not None or person is not None:
            raise InputError(
                f"no person found in {name} ({reason}); place the joints by hand with "
                f"`charanim edit {name if name != 'the picture' else 'PICTURE'}`, or point "
                "at the person with --box X0,Y0,X1,Y1"
            )
    assert drawing is not None
    alpha = rgba[..., 3] if rgba.shape[2] == 4 else None
    seed = None
    if alpha is not None and (alpha < 255).any():
        seed = (alpha.astype(np.float32) / 255.0).astype(np.float32)
    result = drawing.detect_drawing(rgb, seed)
    if not result.joints or result.score < MIN_DRAWING_SCORE:
        found = "no figure" if not result.joints else f"only a blob (score {result.score:.2f})"
        raise InputError(
            f"no person found in {name} ({reason + '; ' if reason else ''}the drawing path "
            f"finds {found}); place the joints by hand with `charanim edit "
            f"{name if name != 'the picture' else 'PICTURE'}`"
        )
    joints, outside, doubtful = _joints2d(result.joints, result.confidence, w, h, threshold)
    mask = np.clip(np.asarray(result.mask, dtype=np.float32), 0.0, 1.0)
    warnings = _warnings(outside, doubtful)
    return Detection(
        joints=joints,
        mask=mask,
        score=float(result.score),
        box=_box_of(mask, result.joints, w, h),
        source="drawing",
        reason=(reason + ": a drawing") if reason else "asked for the drawing path",
        warnings=warnings,
    )


def _warnings(outside: list[str], doubtful: list[str]) -> tuple[str, ...]:
    out = []
    if outside:
        out.append(
            f"the person seems cut by the picture's border: {', '.join(outside)} outside it, "
            "marked inactive"
        )
    if doubtful:
        out.append(f"not clearly visible, marked inactive: {', '.join(doubtful)}")
    return tuple(out)


def _photo_detection(
    found: object, w: int, h: int, threshold: float, source: str, tilt: float, presence: float
) -> Detection:
    from charanim.detect.photo import PhotoResult

    assert isinstance(found, PhotoResult)
    joints, outside, doubtful = _joints2d(found.joints, found.confidence, w, h, threshold)
    people = [_clip_box(p.body_box, w, h) for p in found.people]
    index = None
    warnings = list(_warnings(outside, doubtful))
    if found.people:
        index = found.index
        if len(people) > 1:
            others = ", ".join(
                f"{i}: ({b[0]:.0f},{b[1]:.0f},{b[2]:.0f},{b[3]:.0f})"
                for i, b in enumerate(people)
                if i != index
            )
            warnings.append(
                f"{len(people)} people found; using person {index}, the "
                f"{'most prominent' if index == 0 else 'one asked for'}; the others: {others} "
                "(pick one with --person N or --box X0,Y0,X1,Y1)"
            )
    score = presence if found.person.score == 0 else min(found.person.score, presence)
    why = {
        "photo": "asked for the photo path",
        "auto": f"the pose detector finds an upright person (tilt {tilt:.0f} degrees, "
        f"presence {presence:.2f})",
    }[source]
    return Detection(
        joints=joints,
        mask=found.landmarks.mask,
        score=float(score),
        box=_box_of(found.landmarks.mask, found.joints, w, h),
        source="photo",
        reason=why,
        people=people,
        person=index,
        warnings=tuple(warnings),
    )


__all__ = ["CONFIDENCE_THRESHOLD", "SOURCES", "Detection", "detect"]
