"""Rotations from BVH Euler channels and vectorised forward kinematics.

BVH convention (Biovision; see Meredith & Maddock, "Motion Capture File Formats
Explained", 2001, §2.2): a joint's rotation channels are applied in the order they are
listed on its CHANNELS line, as *intrinsic* rotations, i.e. for ``Zrotation Xrotation
Yrotation`` the local rotation is ``R = Rz(a) @ Rx(b) @ Ry(c)``, angles in degrees. A
joint's local transform is ``T(t) @ R`` where ``t`` is its OFFSET, or its position
channels where it has them (they replace the OFFSET component by component). World
transforms compose from the root down.

Every function here is vectorised over frames; the only Python loop is over joints in
hierarchy order.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_AXES = "XYZ"


def axis_rotation(axis: str, angles_deg: FloatArray) -> FloatArray:
    """Rotation matrices about one coordinate axis.

    Parameters
    ----------
    axis : {"X", "Y", "Z"}
        The axis (case-insensitive).
    angles_deg : (F,) float array
        Angles in degrees, counter-clockwise looking down the axis (right-handed).

    Returns
    -------
    (F, 3, 3) float array
    """
    a = np.deg2rad(np.asarray(angles_deg, dtype=np.float64))
    c, s = np.cos(a), np.sin(a)
    m = np.zeros((*a.shape, 3, 3))
    i = _AXES.index(axis.upper())
    j, k = (i + 1) % 3, (i + 2) % 3
    m[..., i, i] = 1.0
    m[..., j, j] = c
    m[..., k, k] = c
    m[..., j, k] = -s
    m[..., k, j] = s
    return m


def euler_to_matrix(order: str, angles_deg: FloatArray) -> FloatArray:
    """Compose intrinsic Euler rotations in the given order, as BVH does.

    Parameters
    ----------
    order : str
        One letter per angle, e.g. ``"ZXY"``: the axes as listed on a CHANNELS line.
    angles_deg : (F, len(order)) float array
        The angles, in degrees, column ``k`` about axis ``order[k]``.

    Returns
    -------
    (F, 3, 3) float array
        ``R_order[0](a0) @ R_order[1](a1) @ ...``; identity where ``order`` is empty.
    """
    angles = np.asarray(angles_deg, dtype=np.float64)
    n = angles.shape[0]
    out = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    for k, axis in enumerate(order):
        out = out @ axis_rotation(axis, angles[:, k])
    return out


def forward_kinematics(
    parents: NDArray[np.intp],
    offsets: FloatArray,
    channels: tuple[tuple[str, ...], ...],
    channel_start: NDArray[np.intp],
    motion: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """World positions and orientations of every joint in every frame.

    Parameters
    ----------
    parents : (J,) int array
        Parent index of each joint, ``-1`` for a root; parents come before children.
    offsets : (J, 3) float array
        Each joint's OFFSET from its parent, in the parent's frame.
    channels : tuple of J tuples of str
        Each joint's channel names (``"Xposition"``, ``"Zrotation"``, ...) in file order.
    channel_start : (J,) int array
        Column of ``motion`` holding each joint's first channel.
    motion : (F, C) float array
        Channel values per frame (positions in file units, rotations in degrees).

    Returns
    -------
    positions : (F, J, 3) float array
        World position of each joint.
    rotations : (F, J, 3, 3) float array
        World orientation of each joint (columns: its local axes in world coordinates).
        A joint without rotation channels (an End Site) takes its parent's orientation.
    """
    motion = np.asarray(motion, dtype=np.float64)
    n_frames = motion.shape[0]
    n_joints = len(parents)
    positions = np.empty((n_frames, n_joints, 3))
    rotations = np.empty((n_frames, n_joints, 3, 3))
    for j in range(n_joints):
        names = channels[j]
        start = int(channel_start[j])
        local_t = np.broadcast_to(offsets[j], (n_frames, 3)).copy()
        order = ""
        rot_cols = []
        for k, name in enumerate(names):
            axis, kind = name[0].upper(), name[1:].lower()
            if kind == "position":
                local_t[:, _AXES.index(axis)] = motion[:, start + k]
            else:
                order += axis
                rot_cols.append(start + k)
        p = parents[j]
        if p < 0:
            positions[:, j] = local_t
            rotations[:, j] = euler_to_matrix(order, motion[:, rot_cols])
            continue
        parent_r = rotations[:, p]
        positions[:, j] = positions[:, p] + np.einsum("fab,fb->fa", parent_r, local_t)
        if order:
            rotations[:, j] = parent_r @ euler_to_matrix(order, motion[:, rot_cols])
        else:
            rotations[:, j] = parent_r
    return positions, rotations


__all__ = ["axis_rotation", "euler_to_matrix", "forward_kinematics"]
