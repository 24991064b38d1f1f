"""The joints of a picture for ``fit``, ``prepare``, ``animate`` and ``edit``: a given or found
joints file, else detected (:func:`charanim.detect`).

Detected joints are written where the commands and the editor look for a picture's joints,
``NAME.joints.json`` beside the picture (for a bundled character: in the current folder), so
that the user can correct them with ``charanim edit PICTURE`` and run the command again. An
existing file is never replaced.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from charanim.errors import InputError, JointsError
from charanim.joints import Joints2D

#: A soft mask value at least this is the figure, when the mask seeds the silhouette.
MASK_THRESHOLD = 0.5


@dataclass(frozen=True)
class ResolvedJoints:
    """Where a picture's joints came from.

    Attributes
    ----------
    joints : Joints2D
    origin : str
        One line for the user: the file read, or the detection and where it was written.
    path : Path or None
        The joints file read or written (None when a detection could not be written).
    mask : (H, W) uint8 array or None
        The detected silhouette (0 or 255), when the joints were detected.
    detection : Detection or None
    """

    joints: Joints2D
    origin: str
    path: Path | None
    mask: np.ndarray | None = None
    detection: object | None = None


def detected_joints_path(picture_arg: str | os.PathLike[str], picture: Path) -> Path:
    """Where detected joints of ``picture`` go: ``NAME.joints.json`` beside it, or in the
    current folder for a bundled character (``picture_arg`` its name)."""
    from charanim import data

    if str(picture_arg) in data.characters() and not Path(picture_arg).exists():
        return Path.cwd() / f"{picture_arg}.joints.json"
    return picture.with_suffix(".joints.json")


def resolve_joints(
    picture_arg: str | os.PathLike[str],
    joints_arg: str | os.PathLike[str] | None,
    picture: Path,
    *,
    warn: Callable[[str], None] | None = None,
) -> ResolvedJoints:
    """The joints of ``picture``: ``joints_arg`` when given, else the file beside the picture
    (:func:`charanim.inputs.joints_path`), else :func:`charanim.detect` (written beside it).

    Parameters
    ----------
    picture_arg : str or path-like
        What the user named (a path or a bundled character).
    joints_arg : str or path-like, optional
        ``--joints``.
    picture : Path
        The picture file.
    warn : callable, optional
        Called with each warning of the detection (and when it cannot be written).

    Raises
    ------
    InputError
        An unreadable joints file; no person found (the message names ``charanim edit``).
    """
    from charanim.inputs import joints_path
    from charanim.joints import read_joints, write_joints

    try:
        path = joints_path(Path(picture_arg), None if joints_arg is None else Path(joints_arg))
    except InputError:
        path = None
    if path is not None:
        how = "given" if joints_arg is not None else "found"
        return ResolvedJoints(read_joints(path), f"joints: {path} ({how})", path)

    from charanim.detect import detect

    try:
        d = detect(picture)
    except InputError as exc:
        raise InputError(
            f"no joints given for {picture_arg} (pass --joints FILE, or put NAME.joints.json "
            f"beside the picture) and detecting them failed: {exc}"
        ) from None
    for line in d.warnings:
        if warn is not None:
            warn(line)
    target = detected_joints_path(picture_arg, picture)
    try:
        write_joints(target, d.joints)
        written: Path | None = target
        where = f"written to {target} (correct them with `charanim edit {picture_arg}`)"
    except (JointsError, OSError) as exc:
        written = None
        where = "not written"
        if warn is not None:
            warn(f"the detected joints could not be written to {target}: {exc}")
    mask = np.where(d.mask >= MASK_THRESHOLD, 255, 0).astype(np.uint8)
    origin = f"joints: detected by the {d.source} path ({d.reason}), {where}"
    return ResolvedJoints(d.joints, origin, written, mask if mask.any() else None, d)


def detected_silhouette(picture: Path, joints: Joints2D) -> np.ndarray | None:
    """The silhouette (H, W) uint8 (0 or 255) the detector finds for the person of
    ``joints``, or None: when the detector finds nobody, or someone else (fewer than 80 % of
    the joints inside its box, grown by a tenth).

    The joints of a second run on a bare picture are read from the file the first run's
    detection wrote; the same mask then seeds the silhouette, so that the character comes
    out the same whether or not it was cached.
    """
    from charanim.detect import detect

    try:
        d = detect(picture)
    except InputError:
        return None
    pts = joints.to_array()
    pts = pts[np.isfinite(pts).all(axis=1)]
    x0, y0, x1, y1 = d.box
    gx, gy = 0.1 * (x1 - x0), 0.1 * (y1 - y0)
    inside = (
        (pts[:, 0] >= x0 - gx)
        & (pts[:, 0] <= x1 + gx)
        & (pts[:, 1] >= y0 - gy)
        & (pts[:, 1] <= y1 + gy)
    )
    if pts.size == 0 or inside.mean() < 0.8:
        return None
    mask = np.where(d.mask >= MASK_THRESHOLD, 255, 0).astype(np.uint8)
    return mask if mask.any() else None


def seed_mask(picture: Path, resolved: ResolvedJoints) -> np.ndarray | None:
    """The mask that seeds the silhouette when the user gave none: the detection's, when the
    joints were detected now or read from a detector's file (one with a confidence map);
    None for joints placed by hand (the shape fit then starts from its own guess)."""
    if resolved.detection is not None:
        return resolved.mask
    if resolved.joints.confidence:
        return detected_silhouette(picture, resolved.joints)
    return None


__all__ = [
    "MASK_THRESHOLD",
    "ResolvedJoints",
    "detected_joints_path",
    "detected_silhouette",
    "resolve_joints",
    "seed_mask",
]
