"""Twisted perspective: each limb group seen in the plane that shows it best.

A front drawing shows the figure from the front, so a limb that moves in depth -- the
zombie walk's arms reaching towards the camera, a stride's legs -- projects, plainly, onto
a foreshortened stub that folds across the trunk or the face. AnimatedDrawings (Smith et
al. 2023) projects each body part on its own plane instead ("twisted perspective", as
Egyptian reliefs draw a frontal chest over profile legs): the trunk frontally, a limb
group frontally or sagittally, whichever plane its motion spans (a PCA of the group's
joints over the clip).

Here the choice is made on the 3D poses, which the rest of the pipeline (targets, depth
order, camera) then uses unchanged. Offsets from each limb's root (shoulder, hip) are
measured in the body's own frame -- lateral ``L`` (the character's right to left, from
:func:`~charanim.animate.clip.heading` smoothed over a second) and forward ``F = L x up``.

*Which groups.* A limb group (:data:`LIMB_GROUPS`) whose joints lie more along ``F`` than
along ``L`` over the whole selection (mean squared offset ``E[(d.F)^2] > E[(d.L)^2]``: the
plane AnimatedDrawings' PCA would pick is the side one) is turned; the others, the trunk
(pelvis, spine, neck, head) and the limbs' roots are left as they are, so the trunk keeps
facing the viewer. By default only the arms may turn (:data:`TWIST_GROUPS`): a stride's
legs swung out as below splay sideways like a side-step, and turned side-on one way they
cross each other under the pelvis (benches/bench_twist.py, docs/fidelity.md).

*Swing.* A turned limb is rotated, every frame, about the vertical through its root by the
angle that brings its horizontal direction (the sum of its joints' offsets, projected on
the ground) onto its own outward side (``+L`` for a left limb, ``-L`` for a right one), so
a limb reaching forward or back is drawn out to the side at full length instead of as a
stub over the trunk or the face, and a limb held out sideways -- the picture's own pose,
often -- does not move at all. The angle tapers to zero where the limb points inward
beyond :data:`SWING_MAX` (so it never jumps) and where the limb is nearer vertical than
horizontal (its horizontal share from :data:`SWING_FULL` down to :data:`SWING_START`: a
walk's swinging arms stay as they are, reaching arms turn), and is smoothed over
:data:`SWING_SMOOTH` seconds. Bone lengths and the joints' heights are kept (a rotation
about the vertical).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.animate.clip import heading, moving_average
from charanim.errors import InputError
from charanim.skeleton import INDEX, JOINTS

F64 = NDArray[np.float64]

#: The projections ``animate(projection=...)`` and ``--projection`` take.
PROJECTIONS = ("plain", "twisted")


@dataclass(frozen=True)
class Limb:
    """One limb chain: its root joint, the joints it carries and its side (+1: a left
    limb, outward is ``+L``; -1: a right one)."""

    root: str
    joints: tuple[str, ...]
    side: int


#: The limb groups a twisted projection turns as one (one decision per group).
LIMB_GROUPS: dict[str, tuple[Limb, ...]] = {
    "arms": (
        Limb("l_shoulder", ("l_elbow", "l_wrist"), +1),
        Limb("r_shoulder", ("r_elbow", "r_wrist"), -1),
    ),
    "legs": (
        Limb("l_hip", ("l_knee", "l_ankle"), +1),
        Limb("r_hip", ("r_knee", "r_ankle"), -1),
    ),
}

#: The limb groups a twisted projection turns by default.
TWIST_GROUPS: tuple[str, ...] = ("arms",)
#: Largest turn of a limb (degrees): a limb pointing further inward than this from outward
#: turns less, down to none when it points straight inward (so the turn stays continuous).
SWING_MAX = 150.0
#: Horizontal share of a limb (its joints' offsets from the root: the sine of a straight
#: limb's angle from the vertical) below which it does not turn, and from which it turns
#: fully: a limb that hangs or swings below the shoulder (a walk's arms) stays as it is,
#: a limb raised towards the horizontal (reaching) turns.
SWING_START = 0.5
SWING_FULL = 0.85
#: Seconds over which the turn is smoothed.
SWING_SMOOTH = 0.2

__all__ = [
    "LIMB_GROUPS",
    "PROJECTIONS",
    "Limb",
    "check_projection",
    "group_extent",
    "twisted_poses",
]


def check_projection(projection: object) -> str:
    """``projection`` itself if it is one of :data:`PROJECTIONS`, else a one-line error."""
    if not isinstance(projection, str) or projection not in PROJECTIONS:
        raise InputError(f"projection must be one of {', '.join(PROJECTIONS)}, got {projection!r}")
    return projection


def _body_axes(poses: F64, fps: float) -> tuple[F64, F64]:
    """``(F, 3)`` lateral and forward unit vectors of every pose (heading smoothed over
    one second, so a step's sway does not swing the axes)."""
    h = moving_average(heading(poses), max(1, round(fps)))
    lateral = np.stack([np.cos(h), np.zeros_like(h), -np.sin(h)], axis=1)
    forward = np.cross(lateral, np.array([0.0, 1.0, 0.0]))
    return lateral, forward


def group_extent(poses: ArrayLike, group: str, fps: float) -> tuple[float, float]:
    """How much of a limb group lies sideways and how much forward, over a clip.

    Parameters
    ----------
    poses : (F, J, 3) float array
    group : a key of :data:`LIMB_GROUPS`
    fps : float
        Frame rate of ``poses`` (for the heading's smoothing).

    Returns
    -------
    lateral, forward : float
        ``E[(d.L)^2]`` and ``E[(d.F)^2]`` over every frame and joint of the group, ``d`` a
        joint's offset from its limb's root (squared world units).
    """
    X = np.asarray(poses, dtype=np.float64)
    lateral, forward = _body_axes(X, fps)
    lat, fwd = [], []
    for limb in LIMB_GROUPS[group]:
        d = X[:, [INDEX[j] for j in limb.joints]] - X[:, INDEX[limb.root]][:, None]
        lat.append(np.einsum("fjk,fk->fj", d, lateral))
        fwd.append(np.einsum("fjk,fk->fj", d, forward))
    return float(np.mean(np.square(lat))), float(np.mean(np.square(fwd)))


def swing_angles(poses: ArrayLike, limb: Limb, lateral: F64, forward: F64) -> F64:
    """``(F,)`` turn of a limb about the vertical through its root, radians (see the
    module docstring's *swing*): minus its horizontal direction's angle from outward,
    tapered to zero towards inward and where the limb hangs vertically."""
    X = np.asarray(poses, dtype=np.float64)
    d = X[:, [INDEX[j] for j in limb.joints]] - X[:, INDEX[limb.root]][:, None]
    w = d.sum(axis=1)  # (F, 3)
    a = limb.side * np.einsum("fk,fk->f", w, lateral)  # outward
    b = np.einsum("fk,fk->f", w, forward)
    phi = np.arctan2(b, a)
    cap = np.radians(SWING_MAX)
    mag = np.abs(phi)
    g = np.where(mag <= cap, mag, cap * (np.pi - mag) / (np.pi - cap))
    horizontal = np.hypot(a, b) / np.maximum(np.linalg.norm(d, axis=-1).sum(axis=1), 1e-12)
    u = np.clip((horizontal - SWING_START) / (SWING_FULL - SWING_START), 0.0, 1.0)
    return -np.sign(phi) * g * u * u * (3.0 - 2.0 * u)


def twisted_poses(
    poses: ArrayLike, fps: float, groups: tuple[str, ...] | None = None
) -> tuple[F64, tuple[str, ...]]:
    """The twisted-perspective poses of a clip (see the module docstring).

    Parameters
    ----------
    poses : (F, J, 3) float array
        World units, Y up, the figure facing the camera (a front character's clip, its
        heading kept).
    fps : float
        Frame rate of ``poses``.
    groups : tuple of str, optional
        The limb groups that may turn (keys of :data:`LIMB_GROUPS`); default
        :data:`TWIST_GROUPS`.

    Returns
    -------
    poses : (F, J, 3) float array
        The turned groups' limbs rotated about their roots; everything else as given.
    turned : tuple of str
        The groups turned, possibly none.
    """
    X = np.array(poses, dtype=np.float64)
    if X.ndim != 3 or X.shape[1:] != (len(JOINTS), 3):
        raise InputError(f"poses must have shape (F, {len(JOINTS)}, 3), got {X.shape}")
    lateral, forward = _body_axes(X, fps)
    turned = []
    for group in TWIST_GROUPS if groups is None else groups:
        lat, fwd = group_extent(X, group, fps)
        if not fwd > lat:
            continue
        moved = False
        for limb in LIMB_GROUPS[group]:
            psi = moving_average(
                swing_angles(X, limb, lateral, forward), max(1, round(SWING_SMOOTH * fps))
            )
            k = np.flatnonzero(np.abs(psi) > 1e-9)  # frames that turn (the others stay exact)
            if k.size == 0:
                continue
            moved = True
            L, F = lateral[k][:, None], forward[k][:, None]  # (n, 1, 3)
            root = X[k, INDEX[limb.root]][:, None]
            idx = [INDEX[j] for j in limb.joints]
            d = X[k][:, idx] - root
            # In the (outward, forward) plane, z = out + i fwd turns by psi.
            s = float(limb.side)
            out = s * (d * L).sum(axis=-1)
            f = (d * F).sum(axis=-1)
            c, n = np.cos(psi[k])[:, None], np.sin(psi[k])[:, None]
            out2, f2 = c * out - n * f, n * out + c * f
            vertical = d - (s * out)[..., None] * L - f[..., None] * F
            X[np.ix_(k, idx)] = root + vertical + (s * out2)[..., None] * L + f2[..., None] * F
        if moved:
            turned.append(group)
    return X, tuple(turned)
