"""The editor's starting skeleton when a picture has no joints yet (paper §4).

A standing figure facing the viewer, arms a little away from the body so that no two joints
sit on each other, scaled into the figure's bounding box: the picture's non-transparent part
or the mask when there is one, else the picture with a margin. The character's left is on the
right of the picture (left and right are the character's own, see :mod:`charanim.skeleton`).
"""

from __future__ import annotations

from typing import Final

import numpy as np

from charanim.joints import Joints2D

#: The standing figure: ``(x, y)`` of each joint in units of the figure's height, ``x`` from
#: the centre line (positive = the picture's right = the character's left), ``y`` from the
#: top of the head down.
STANDING: Final[dict[str, tuple[float, float]]] = {
    "pelvis": (0.0, 0.50),
    "spine": (0.0, 0.34),
    "neck": (0.0, 0.18),
    "head": (0.0, 0.08),
    "l_shoulder": (0.10, 0.20),
    "l_elbow": (0.16, 0.34),
    "l_wrist": (0.21, 0.47),
    "r_shoulder": (-0.10, 0.20),
    "r_elbow": (-0.16, 0.34),
    "r_wrist": (-0.21, 0.47),
    "l_hip": (0.07, 0.51),
    "l_knee": (0.085, 0.73),
    "l_ankle": (0.095, 0.95),
    "r_hip": (-0.07, 0.51),
    "r_knee": (-0.085, 0.73),
    "r_ankle": (-0.095, 0.95),
}

#: Width of :data:`STANDING` over its height (wrist to wrist, with a little room).
ASPECT: Final[float] = 0.5

#: Share of the picture left free on each side when there is no silhouette to go by.
MARGIN: Final[float] = 0.08


def figure_box(
    width: int, height: int, coverage: np.ndarray | None = None
) -> tuple[float, float, float, float]:
    """The box the starting skeleton is scaled into.

    Parameters
    ----------
    width, height : int
        The picture's size in pixels.
    coverage : (H, W) float or bool array, optional
        The figure's silhouette (non-zero = figure): the picture's alpha or a mask. Ignored
        when it covers nothing or everything.

    Returns
    -------
    (x0, y0, x1, y1) : tuple of float
        Pixel coordinates (pixel centres at integers) of the box's corners.
    """
    if coverage is not None:
        inside = np.asarray(coverage) > 0
        if inside.shape != (height, width):
            raise ValueError(f"coverage is {inside.shape[::-1]}, the picture {width}x{height}")
        if inside.any() and not inside.all():
            rows = np.flatnonzero(inside.any(axis=1))
            cols = np.flatnonzero(inside.any(axis=0))
            return float(cols[0]), float(rows[0]), float(cols[-1]), float(rows[-1])
    mx, my = MARGIN * width, MARGIN * height
    return mx, my, width - 1 - mx, height - 1 - my


def initial_joints(width: int, height: int, coverage: np.ndarray | None = None) -> Joints2D:
    """A standing skeleton scaled to the figure's box (:func:`figure_box`).

    The figure takes the box's height unless the box is too narrow for its arms, and is
    centred in the box.

    Parameters
    ----------
    width, height : int
        The picture's size in pixels.
    coverage : (H, W) array, optional
        The silhouette, see :func:`figure_box`.

    Returns
    -------
    Joints2D
        Every joint of :data:`charanim.skeleton.JOINTS`, none inactive, rounded to 0.5 px.
    """
    x0, y0, x1, y1 = figure_box(width, height, coverage)
    box_w, box_h = max(x1 - x0, 1.0), max(y1 - y0, 1.0)
    size = min(box_h, box_w / ASPECT)
    cx = 0.5 * (x0 + x1)
    top = y0 + 0.5 * (box_h - size)
    joints = {
        name: (round(2 * (cx + u * size)) / 2, round(2 * (top + v * size)) / 2)
        for name, (u, v) in STANDING.items()
    }
    return Joints2D(width, height, joints)


__all__ = ["ASPECT", "STANDING", "figure_box", "initial_joints"]
