"""Choosing the shape template from the fitted camera and the start pose (paper §6).

"A shape template can be automatically selected by exploiting the reconstructed extrinsic
camera data R and C in relation to the best-matching model pose X_o." The body's facing
direction is the cross product of its left-right axis (from the right to the left hip and
shoulder) and its up axis (pelvis to neck); the view angle is the angle, about the up axis,
between that direction and the direction from the body to the camera centre C. Front and
back views (near 0° or 180°) use the one-layer ``front`` template, views near 45° or 135°
the ``half`` template and views near 90° the ``side`` template. The arm and leg nearer the
camera (the smaller depth in the camera frame) are the foremost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from charanim.errors import InputError
from charanim.shapes.templates import TEMPLATES
from charanim.skeleton import INDEX, JOINTS

__all__ = ["TemplateChoice", "select_template", "view_angle"]


@dataclass(frozen=True)
class TemplateChoice:
    """The template for a view.

    Attributes
    ----------
    template : str
        ``"front"``, ``"half"`` or ``"side"``.
    foremost : str
        The character's side nearer the camera, ``"l"`` or ``"r"``.
    angle_deg : float
        The view angle in [0, 180]: 0 the camera in front of the body, 180 behind it.
    """

    template: str
    foremost: str
    angle_deg: float


def _pose(start_pose: ArrayLike) -> np.ndarray:
    X = np.asarray(start_pose, dtype=np.float64)
    if X.shape != (len(JOINTS), 3) or not np.isfinite(X).all():
        raise InputError(f"start_pose must be a finite ({len(JOINTS)}, 3) array, got {X.shape}")
    return X


def view_angle(R: ArrayLike, C: ArrayLike, start_pose: ArrayLike) -> float:
    """The angle in degrees between the body's facing direction and the camera (§6).

    Parameters
    ----------
    R : (3, 3) float array
        World-to-camera rotation (unused beyond validation: the angle needs only ``C``).
    C : (3,) float array
        Camera centre, world units.
    start_pose : (16, 3) float array
        The start pose X_o in :data:`charanim.skeleton.JOINTS` order, Y up.

    Returns
    -------
    float
        In [0, 180]: 0 the camera faces the body's front, 90 its side, 180 its back.
    """
    X = _pose(start_pose)
    c = np.asarray(C, dtype=np.float64).reshape(3)
    np.asarray(R, dtype=np.float64).reshape(3, 3)
    up = X[INDEX["neck"]] - X[INDEX["pelvis"]]
    up = up / max(float(np.linalg.norm(up)), 1e-12)
    left = (X[INDEX["l_hip"]] - X[INDEX["r_hip"]]) + (
        X[INDEX["l_shoulder"]] - X[INDEX["r_shoulder"]]
    )
    left = left - up * float(left @ up)
    # Right-handed, Y up: a body facing +Z has its left towards +X, and left x up = +Z.
    facing = np.cross(left, up)
    to_cam = c - X[INDEX["pelvis"]]
    to_cam = to_cam - up * float(to_cam @ up)
    nf, nc = float(np.linalg.norm(facing)), float(np.linalg.norm(to_cam))
    if nf < 1e-12 or nc < 1e-12:
        return 0.0
    cos = float(facing @ to_cam) / (nf * nc)
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def select_template(
    R: ArrayLike, C: ArrayLike, start_pose: ArrayLike, *, template: str | None = None
) -> TemplateChoice:
    """Pick the shape template for a fitted camera (paper §6).

    Parameters
    ----------
    R : (3, 3) float array
        World-to-camera rotation of the fit.
    C : (3,) float array
        Camera centre.
    start_pose : (16, 3) float array
        X_o, world units.
    template : {"front", "half", "side"}, optional
        Override the choice by angle (the foremost side is still computed).

    Returns
    -------
    TemplateChoice
    """
    if template is not None and template not in TEMPLATES:
        raise InputError(f"template must be one of {TEMPLATES} or None, got {template!r}")
    X = _pose(start_pose)
    Rm = np.asarray(R, dtype=np.float64).reshape(3, 3)
    c = np.asarray(C, dtype=np.float64).reshape(3)
    angle = view_angle(Rm, c, X)
    folded = min(angle, 180.0 - angle)  # 0: front or back, 90: side
    if template is None:
        template = "front" if folded < 22.5 else "half" if folded < 67.5 else "side"
    depth = (Rm @ (X - c).T)[2]
    near = {k: depth[INDEX[f"{k}_shoulder"]] + depth[INDEX[f"{k}_hip"]] for k in "lr"}
    foremost = "l" if near["l"] <= near["r"] else "r"
    return TemplateChoice(template=template, foremost=foremost, angle_deg=angle)
