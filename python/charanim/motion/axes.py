"""Up axis of a clip: detecting it and turning a clip to charanim's world convention.

charanim's world is right-handed with **+Y up**, in the clip's own units. A clip whose
up axis is another one (the FAIR clips are Z-up) is turned by a proper rotation
(determinant +1), never mirrored, so left stays left.
"""

from __future__ import annotations

import numpy as np

from charanim.errors import InputError
from charanim.motion.kinematics import FloatArray

#: The up axes a clip may have, as accepted by ``up_axis=``.
UP_AXES = ("y", "z", "x", "-y", "-z", "-x")

# the rotation taking each up axis to +Y, chosen as a quarter (or half) turn about X for
# y/z and about Z for x
_TO_Y_UP = {
    "y": np.eye(3),
    "z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),  # (x, y, z) -> (x, z, -y)
    "x": np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]),  # (x, y, z) -> (-y, x, z)
    "-y": np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]]),
    "-z": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
    "-x": np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]]),
}


def up_rotation(up_axis: str) -> FloatArray:
    """The rotation that turns a clip with the given up axis to +Y up.

    Parameters
    ----------
    up_axis : str
        One of :data:`UP_AXES`.

    Returns
    -------
    (3, 3) float array
        ``R`` with ``det(R) = +1`` and ``R @ e_up = (0, 1, 0)``; apply it as
        ``points @ R.T``.
    """
    key = up_axis.lower() if isinstance(up_axis, str) else up_axis
    if key not in _TO_Y_UP:
        raise InputError(f"up_axis must be one of {', '.join(UP_AXES)} or None, got {up_axis!r}")
    return _TO_Y_UP[key].copy()


def detect_up_axis(head: FloatArray, feet: FloatArray) -> str:
    """The coordinate axis along which the figure stands, over the whole clip.

    Parameters
    ----------
    head : (F, 3) float array
        A point at the top of the figure (the head) in each frame.
    feet : (F, 3) float array
        A point at the bottom (e.g. the mean of the two ankles) in each frame.

    Returns
    -------
    str
        One of :data:`UP_AXES`: the signed axis with the largest median component of the
        unit feet-to-head direction. Frames where the figure lies or bends over count
        little: the median is taken per component over all frames.
    """
    d = np.asarray(head, dtype=np.float64) - np.asarray(feet, dtype=np.float64)
    n = np.linalg.norm(d, axis=1, keepdims=True)
    d = d / np.where(n > 0, n, 1.0)
    m = np.median(d, axis=0)
    k = int(np.argmax(np.abs(m)))
    return ("-" if m[k] < 0 else "") + "xyz"[k]


__all__ = ["UP_AXES", "detect_up_axis", "up_rotation"]
