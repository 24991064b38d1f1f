"""How each foot turns, frame by frame, from the clip's toe joints (beyond the paper).

The 16-joint skeleton ends at the ankles; a clip's ``*_toe`` extras (the end of the foot's
chain, :mod:`charanim.motion.mapping`: CMU's ``LeftToe/End``, FAIR's and Rokoko's
``LeftToeBase/End``) say where each foot points. :func:`foot_turns` reads them as one
rotation per foot and frame, in the body's own frame (the clip turned about the vertical so
that its :func:`~charanim.animate.clip.heading` is zero), that takes the *reference* foot's
ankle-to-toe direction onto the frame's:

* a **pitch** about the reference foot's own left-right axis (horizontal), positive toe
  down, unbounded: a raised heel pitches the foot toe down, a foot swung back with the knee
  bent points down and back (past 90°);
* then a **yaw** about the vertical, within ±90°: a foot that turns out or in.

Splitting it so keeps a drawn profile foot in its own plane, never rolled about its axis
nor turned by a half turn to show its mirror image (what the least rotation, or angles read
the other way round, do with a foot pointing down and back). Where the foot points nearly
straight down its direction about the vertical is undefined: the yaw fades out below
:data:`YAW_FADE` of horizontal share (the pitch alone then takes the foot there).

The reference is the foot the picture shows: where the character's start pose ``X_o`` is a
frame of the same clip, that frame's feet (so the start frame reproduces the picture, as
everywhere else in the pipeline); otherwise the clip's *flat stance* (a drawn foot is taken
to stand flat, as :func:`charanim.shapes.measure.toe_offsets` takes it).

Measured relative to the body, the rotations survive what :func:`~charanim.animate.animate`
does to the poses (a turn about the vertical, a uniform scale, a translation) and are
resampled and eased in as rotation vectors.

*Flat stance* (*choice*): per foot, the frames where it stands still on the floor -- its
ankle no higher than in half the clip's frames, and among those the :data:`FLAT_QUANTILE`
share with the least speed of ankle and toe together; the mean of the foot's unit
directions there. (The lowest frames are no guide: a stylised walk, CMU 131_01, digs its
toes below its heels' floor; nor is the skeleton's rest pose: Rokoko's points the feet
sideways.)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.animate.clip import heading
from charanim.errors import InputError
from charanim.skeleton import INDEX, JOINTS

F64 = NDArray[np.float64]

#: The share of a clip's low frames (those with the foot stillest) taken as its flat stance.
FLAT_QUANTILE = 0.2
#: Below this horizontal share of the foot (``cos`` of its slope, about 60°), its yaw fades
#: out.
YAW_FADE = 0.5

#: The sides, in the order of the second axis of :func:`foot_turns`.
SIDES = ("l", "r")

__all__ = [
    "FLAT_QUANTILE",
    "SIDES",
    "YAW_FADE",
    "foot_references",
    "foot_turns",
    "rotation_matrices",
    "turns_between",
]


def _wrap(a: F64) -> F64:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _unyaw(v: F64, theta: F64) -> F64:
    """``(F, 2, 3)`` vectors turned about +Y by ``-theta`` (``(F,)``, radians): into the frame
    of a body whose :func:`~charanim.animate.clip.heading` is ``theta``."""
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    out = v.copy()
    out[..., 0] = c * v[..., 0] - s * v[..., 2]
    out[..., 2] = s * v[..., 0] + c * v[..., 2]
    return out


def rotation_matrices(rotvec: ArrayLike) -> F64:
    """``(..., 3, 3)`` rotations of ``(..., 3)`` rotation vectors (axis times angle in
    radians; Rodrigues' formula)."""
    r = np.asarray(rotvec, dtype=np.float64)
    angle = np.linalg.norm(r, axis=-1)
    k = r / np.where(angle > 0, angle, 1.0)[..., None]
    cross = np.zeros((*r.shape[:-1], 3, 3))
    cross[..., 0, 1], cross[..., 0, 2] = -k[..., 2], k[..., 1]
    cross[..., 1, 0], cross[..., 1, 2] = k[..., 2], -k[..., 0]
    cross[..., 2, 0], cross[..., 2, 1] = -k[..., 1], k[..., 0]
    c, s = np.cos(angle)[..., None, None], np.sin(angle)[..., None, None]
    outer = k[..., :, None] * k[..., None, :]
    return c * np.eye(3) + s * cross + (1.0 - c) * outer


def _rotation_vectors(M: F64) -> F64:
    """``(..., 3)`` rotation vectors of ``(..., 3, 3)`` rotations (the inverse of
    :func:`rotation_matrices`, angles in 0..pi)."""
    cos = np.clip((np.trace(M, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    skew = np.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0]], axis=-1)
    skew = np.concatenate([skew, (M[..., 1, 0] - M[..., 0, 1])[..., None]], axis=-1)
    sin = np.linalg.norm(skew, axis=-1)
    axis = skew / np.where(sin > 0, sin, 1.0)[..., None]
    # Near a half turn the skew part vanishes: the axis is the longest column of (M + I) / 2.
    sym = (M + np.eye(3)) / 2.0
    col = np.argmax(np.diagonal(sym, axis1=-2, axis2=-1), axis=-1)
    half = np.take_along_axis(sym, col[..., None, None], axis=-1)[..., 0]
    half /= np.maximum(np.linalg.norm(half, axis=-1, keepdims=True), 1e-300)
    near_half = (cos < -0.999) & (sin < 1e-3)
    axis = np.where(near_half[..., None], half, axis)
    return axis * angle[..., None]


def _stance(ankle: F64, toe: F64) -> NDArray[np.bool_]:
    """``(F,)`` the frames of the flat stance of one foot (``(F, 3)`` ankle and toe; see the
    module doc)."""
    if len(ankle) < 2:
        return np.ones(len(ankle), dtype=bool)
    low = ankle[:, 1] <= np.median(ankle[:, 1])
    speed = np.linalg.norm(np.gradient(ankle, axis=0), axis=-1)
    speed += np.linalg.norm(np.gradient(toe, axis=0), axis=-1)
    return low & (speed <= np.quantile(speed[low], FLAT_QUANTILE))


def _directions(poses: ArrayLike, toes: ArrayLike) -> tuple[F64, F64, F64]:
    """The clip's ankles ``A``, toes ``T`` and unit ankle-to-toe directions in the body's
    frame ``u``, all ``(F, 2, 3)``, validated."""
    X = np.asarray(poses, dtype=np.float64)
    T = np.asarray(toes, dtype=np.float64)
    if X.ndim != 3 or X.shape[1:] != (len(JOINTS), 3) or len(X) == 0:
        raise InputError(f"poses must have shape (F, {len(JOINTS)}, 3), F > 0, got {X.shape}")
    if T.shape != (len(X), 2, 3):
        raise InputError(f"toes must have shape ({len(X)}, 2, 3), got {T.shape}")
    A = X[:, [INDEX["l_ankle"], INDEX["r_ankle"]]]  # (F, 2, 3)
    if not (np.isfinite(A).all() and np.isfinite(T).all()):
        raise InputError("the ankles and toes must have finite positions in every frame")
    d = T - A
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    if (length <= 0).any():
        f, s = np.argwhere(length[..., 0] <= 0)[0]
        raise InputError(f"frame {f}: the {SIDES[s]} toe lies on its ankle")
    return A, T, _unyaw(d / length, heading(X))


def foot_references(poses: ArrayLike, toes: ArrayLike, reference: int | None = None) -> F64:
    """The reference feet of :func:`foot_turns`: ``(2, 3)`` unit ankle-to-toe directions in
    the body's frame, left and right (the ``reference`` frame's, else the flat stance's)."""
    A, T, u = _directions(poses, toes)
    if reference is not None:
        if not 0 <= int(reference) < len(u):
            raise InputError(f"reference frame {reference} is outside the clip's 0..{len(u) - 1}")
        return np.array(u[int(reference)])
    ref = np.stack([u[_stance(A[:, s], T[:, s]), s].mean(axis=0) for s in range(2)])
    return ref / np.linalg.norm(ref, axis=-1, keepdims=True)


def turns_between(directions: ArrayLike, references: ArrayLike) -> F64:
    """The turns (pitch, then yaw: the module doc) that take each reference foot onto the
    foot's direction in every frame.

    Parameters
    ----------
    directions : (F, 2, 3) float array
        Unit ankle-to-toe directions in the body's frame, left and right.
    references : (2, 3) float array
        The reference feet, likewise.

    Returns
    -------
    (F, 2, 3) float array
        Rotation vectors (:func:`rotation_matrices`).
    """
    u = np.asarray(directions, dtype=np.float64)
    ref = np.asarray(references, dtype=np.float64)
    if u.ndim != 3 or u.shape[1:] != (2, 3) or ref.shape != (2, 3):
        raise InputError(f"directions must be (F, 2, 3) and references (2, 3), got {u.shape}")

    def azimuth(v: F64) -> F64:
        return np.arctan2(v[..., 0], v[..., 2])

    horizontal = np.hypot(u[..., 0], u[..., 2])
    a_ref = azimuth(ref)  # (2,)
    yaw = _wrap(azimuth(u) - a_ref)
    back = np.abs(yaw) > np.pi / 2  # read as a pitch past 90 degrees, not a half turn
    yaw = np.where(back, _wrap(yaw - np.pi), yaw)
    pitch = np.arctan2(-u[..., 1], np.where(back, -horizontal, horizontal))
    pitch = _wrap(pitch - np.arctan2(-ref[..., 1], np.hypot(ref[..., 0], ref[..., 2])))
    fade = np.clip(horizontal / YAW_FADE, 0.0, 1.0)
    yaw = yaw * fade * fade * (3.0 - 2.0 * fade)
    # Pitch about the reference foot's left (horizontal, perpendicular to its azimuth; a
    # positive turn brings its forward direction down), then yaw about +Y.
    left = np.stack([np.cos(a_ref), np.zeros(2), -np.sin(a_ref)], axis=-1)  # (2, 3)
    P = rotation_matrices(pitch[..., None] * left)
    Y = rotation_matrices(yaw[..., None] * np.array([0.0, 1.0, 0.0]))
    return _rotation_vectors(Y @ P)


def foot_turns(poses: ArrayLike, toes: ArrayLike, reference: int | None = None) -> F64:
    """Every foot's rotation against the reference foot, in every frame of a clip.

    Parameters
    ----------
    poses : (F, J, 3) float array
        The clip's canonical joints, Y up (all of its frames: the flat stance is found
        over them).
    toes : (F, 2, 3) float array
        The left and right ``*_toe`` joints of the same frames.
    reference : int, optional
        The frame whose feet the picture shows (the start frame of ``X_o``); default the
        flat stance.

    Returns
    -------
    (F, 2, 3) float array
        Per frame and side (:data:`SIDES`), the rotation vector (axis times angle in
        radians) in the body's frame, heading zero: the reference foot's pitch, then the
        yaw (see the module doc); zero in the reference.

    Raises
    ------
    InputError
        Mismatched shapes, non-finite positions, a toe on its ankle, or a reference
        frame outside the clip.
    """
    _, _, u = _directions(poses, toes)
    return turns_between(u, foot_references(poses, toes, reference))
