"""The joints an editing session takes in: a joints file's when it starts (:func:`read_start`),
or those :func:`charanim.detect` finds, when it starts without a file or when the page's Detect
button asks (:func:`detect_request`, :func:`detected_joints`). Either way every joint the page
edits is there: the missing ones start on the standing skeleton
(:func:`charanim.edit.initial.initial_joints`), marked inactive, so that the fit leaves them
out until the user places them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from charanim.errors import InputError
from charanim.joints import Joints2D, read_joints
from charanim.skeleton import JOINTS


def read_start(
    path: Path, picture: Path, width: int, height: int, initial: Joints2D
) -> tuple[Joints2D, str | None]:
    """The joints of the file ``path`` that a session on ``picture`` starts from.

    Parameters
    ----------
    path : Path
        The joints file.
    picture : Path
        The picture (named in the error).
    width, height : int
        The picture's size.
    initial : Joints2D
        The standing skeleton on the picture.

    Returns
    -------
    (Joints2D, str or None)
        The joints, and a line naming those the file lacks (None when it has them all).

    Raises
    ------
    InputError
        An unreadable joints file, or one placed on a picture of another size.
    """
    notice = None
    joints = read_joints(path)
    if (joints.width, joints.height) != (width, height):
        raise InputError(
            f"{path}: the joints were placed on a {joints.width}x{joints.height} picture "
            f"but {picture} is {width}x{height}"
        )
    missing = [n for n in JOINTS if n not in joints.joints]
    if missing:
        # The page edits every joint: the missing ones start on the standing skeleton,
        # inactive, so that the fit leaves them out until the user places them.
        placed = dict(joints.joints)
        placed.update({n: initial.joints[n] for n in missing})
        joints = Joints2D(width, height, placed, joints.inactive | frozenset(missing))
        notice = (
            f"{path.name} has no {', '.join(missing)}: they start on a standing skeleton, "
            "marked inactive"
        )
    return joints, notice


def detect_request(
    doc: object,
) -> tuple[tuple[float, float, float, float] | None, tuple[float, float] | None]:
    """Check the page's detect request (``POST /api/detect``): ``{"box": [x0, y0, x1, y1]}``,
    ``{"point": [x, y]}`` (an Alt-click on the picture), or neither.

    Returns
    -------
    (box or None, point or None)

    Raises
    ------
    InputError
        A malformed box or point.
    """
    box = point = None
    if isinstance(doc, dict) and doc.get("box") is not None:
        b = doc["box"]
        if not (isinstance(b, list) and len(b) == 4):
            raise InputError("detect: 'box' must be [x0, y0, x1, y1]")
        box = tuple(b)
    if isinstance(doc, dict) and doc.get("point") is not None:
        p = doc["point"]
        ok = isinstance(p, list) and len(p) == 2
        if not ok or not all(isinstance(v, (int, float)) and np.isfinite(v) for v in p):
            raise InputError("detect: 'point' must be [x, y]")
        point = (float(p[0]), float(p[1]))
    return box, point  # type: ignore[return-value]


def detected_joints(
    picture: Path,
    width: int,
    height: int,
    initial: Joints2D,
    box: tuple[float, float, float, float] | None = None,
    point: tuple[float, float] | None = None,
) -> tuple:
    """The joints :func:`charanim.detect` finds (missing ones on the standing skeleton,
    inactive) and a line saying so; with ``point``, of the person whose box holds it.

    Parameters
    ----------
    picture : Path
    width, height : int
        The picture's size.
    initial : Joints2D
        The standing skeleton on the picture.
    box : (x0, y0, x1, y1), optional
        Where to look.
    point : (x, y), optional
        Of the person whose box holds it (the smallest such box).

    Returns
    -------
    (Joints2D, str)

    Raises
    ------
    InputError
        Nobody found, or nobody at ``point``.
    """
    from charanim.detect import detect

    if point is None:
        d = detect(picture, box=box)
    else:
        d = detect(picture)
        x, y = point
        holding = [
            (float((b[2] - b[0]) * (b[3] - b[1])), k)
            for k, b in enumerate(d.people)
            if b[0] <= x <= b[2] and b[1] <= y <= b[3]
        ]
        if holding:
            d = detect(picture, person=min(holding)[1])
        elif not (d.box[0] <= x <= d.box[2] and d.box[1] <= y <= d.box[3]):
            found = ", ".join(
                f"({b[0]:.0f},{b[1]:.0f},{b[2]:.0f},{b[3]:.0f})" for b in (d.people or [d.box])
            )
            raise InputError(
                f"detect: nobody found at ({x:.0f}, {y:.0f}); the people found: {found}"
            )
    placed = {n: d.joints.joints.get(n, initial.joints[n]) for n in JOINTS}
    missing = frozenset(n for n in JOINTS if n not in d.joints.joints)
    joints = Joints2D(width, height, placed, d.joints.inactive | missing, d.joints.confidence)
    notice = f"joints detected by the {d.source} path: check them, then save"
    if d.warnings:
        notice += " (" + "; ".join(d.warnings) + ")"
    return joints, notice


__all__ = ["detect_request", "detected_joints", "read_start"]
