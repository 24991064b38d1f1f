"""The inflated ground-truth body: capsules and ellipsoids built around a clip's bones.

One :class:`Body` per pose. Its parts, all sized in fractions of the clip's figure height
``h`` (:meth:`charanim.motion.Motion.height`) so every clip gets the same proportions:

================  ==========================================================================
part              primitive
================  ==========================================================================
``head``          ellipsoid centred on the ``head`` joint, long axis along neck -> head_top
``neck``          capsule ``neck`` -> ``head``, radius 0.028 h
``chest``         ellipsoid around ``spine`` -> ``neck`` (half-width 0.8 of the shoulders')
``abdomen``       ellipsoid around ``pelvis`` -> ``spine`` (half-width 1.25 of the hips')
``*_clavicle``    capsule ``neck`` -> ``*_shoulder``, radius 0.035 h (joins arm and trunk)
``*_upper_arm``   capsule ``*_shoulder`` -> ``*_elbow``, radius 0.034 h
``*_forearm``     capsule ``*_elbow`` -> ``*_wrist``, radius 0.028 h
``*_hand``        capsule ``*_wrist`` -> ``*_hand`` (or 0.06 h on along the forearm), 0.026 h
``*_thigh``       capsule ``*_hip`` -> ``*_knee``, radius 0.052 h
``*_shin``        capsule ``*_knee`` -> ``*_ankle``, radius 0.038 h
``*_foot``        capsule ``*_ankle`` -> ``*_toe`` (if the clip has toes), radius 0.026 h
================  ==========================================================================

The trunk is two ellipsoids, so trunk and limbs are distinct primitives whose silhouettes
overlap at the shoulders and hips, as a person's do. Every joint of the 16-joint skeleton
lies inside the body (so a joint always projects onto the silhouette).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.errors import InputError
from charanim.skeleton import INDEX, JOINTS

F64 = NDArray[np.float64]

#: Capsule parts: name -> (from joint, to joint, radius / figure height). ``*_hand`` and
#: ``*_foot`` end at the clip's extra joints when it has them (see :func:`body_from_pose`).
CAPSULES: dict[str, tuple[str, str, float]] = {
    **{f"{s}_clavicle": ("neck", f"{s}_shoulder", 0.035) for s in ("l", "r")},
    "neck": ("neck", "head", 0.028),
    **{
        f"{s}_{part}": (f"{s}_{a}", f"{s}_{b}", r)
        for s in ("l", "r")
        for part, a, b, r in (
            ("upper_arm", "shoulder", "elbow", 0.034),
            ("forearm", "elbow", "wrist", 0.028),
            ("hand", "wrist", "hand", 0.026),
            ("thigh", "hip", "knee", 0.052),
            ("shin", "knee", "ankle", 0.038),
            ("foot", "ankle", "toe", 0.026),
        )
    },
}
#: Hand length along the forearm when the clip has no ``*_hand`` joint (fraction of h).
HAND_LENGTH = 0.06
#: Head semi-axes (fraction of h): across, along the neck-head axis, front-back.
HEAD_AXES = (0.058, 0.07, 0.062)
#: Trunk depth (front-back semi-axis, fraction of h).
TRUNK_DEPTH = 0.07


class TrunkPart(NamedTuple):
    """How one trunk ellipsoid sits on its segment ``bottom`` -> ``top`` (:data:`TRUNK`).

    Its centre is ``bottom + centre * (top - bottom)``; its semi-axes are, across,
    ``max(width * |l_side - r_side|, 0.06 h)``; along the segment,
    ``length * |top - bottom| + pad * h``; and front to back, ``depth * TRUNK_DEPTH * h``.
    """

    bottom: str
    top: str
    side: str
    centre: float
    width: float
    length: float
    pad: float
    depth: float


#: The trunk's ellipsoids, bottom to top of each, in the trunk's own frame (up along the
#: segment, across from the right ``side`` joint to the left one).
TRUNK: dict[str, TrunkPart] = {
    "chest": TrunkPart("spine", "neck", "shoulder", 0.45, 0.4, 0.72, 0.02, 1.0),
    "abdomen": TrunkPart("pelvis", "spine", "hip", 0.35, 0.625, 0.75, 0.03, 0.9),
}

#: Colour of every part (RGB 0-1): skin for head, neck and hands, a shirt, trousers, shoes.
PART_COLOURS: dict[str, tuple[float, float, float]] = {
    "head": (0.93, 0.76, 0.62),
    "neck": (0.90, 0.72, 0.58),
    "chest": (0.20, 0.45, 0.80),
    "abdomen": (0.85, 0.55, 0.15),
    **{f"{s}_clavicle": (0.22, 0.50, 0.85) for s in "lr"},
    "l_upper_arm": (0.15, 0.65, 0.45),
    "r_upper_arm": (0.70, 0.25, 0.55),
    "l_forearm": (0.30, 0.75, 0.55),
    "r_forearm": (0.80, 0.35, 0.60),
    **{f"{s}_hand": (0.92, 0.74, 0.60) for s in "lr"},
    "l_thigh": (0.25, 0.25, 0.55),
    "r_thigh": (0.45, 0.20, 0.20),
    "l_shin": (0.35, 0.35, 0.70),
    "r_shin": (0.60, 0.30, 0.25),
    **{f"{s}_foot": (0.15, 0.12, 0.10) for s in "lr"},
}


@dataclass(frozen=True)
class Capsule:
    """The points within ``radius`` of the segment ``a`` -> ``b``.

    Attributes
    ----------
    name : str
    a, b : (3,) float arrays
    radius : float
    """

    name: str
    a: F64
    b: F64
    radius: float


@dataclass(frozen=True)
class Ellipsoid:
    """``{centre + axes @ (s * u) : |u| <= 1}``.

    Attributes
    ----------
    name : str
    centre : (3,) float array
    axes : (3, 3) float array
        Orthonormal columns: the directions of the three semi-axes.
    radii : (3,) float array
        The semi-axis lengths.
    """

    name: str
    centre: F64
    axes: F64
    radii: F64


Primitive = Capsule | Ellipsoid


@dataclass(frozen=True)
class Body:
    """The primitives of one pose, in a fixed order (part index = position in ``parts``).

    Attributes
    ----------
    parts : tuple of Capsule | Ellipsoid
    height : float
        The figure height ``h`` the sizes are fractions of (world units).
    """

    parts: tuple[Primitive, ...]
    height: float

    @property
    def names(self) -> tuple[str, ...]:
        """The part names, in order."""
        return tuple(p.name for p in self.parts)

    def colours(self) -> F64:
        """(P, 3) float array: the RGB colour of every part."""
        return np.array([PART_COLOURS[n] for n in self.names], dtype=np.float64)


def _unit(v: F64, fallback: F64) -> F64:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else fallback


def _frame(up: F64, side: F64) -> F64:
    """Orthonormal columns (side, up, front) with ``up`` exact and ``side`` orthogonalised."""
    u = _unit(up, np.array([0.0, 1.0, 0.0]))
    s = side - u * float(side @ u)
    s = _unit(s, _unit(np.cross(u, [0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])))
    f = np.cross(s, u)
    return np.stack([s, u, f], axis=1)


def _trunk_ellipsoid(name: str, part: TrunkPart, X: F64, h: float) -> Ellipsoid:
    """The ellipsoid ``part`` of :data:`TRUNK` on pose ``X (16, 3)``, figure height ``h``."""
    bottom = X[INDEX[part.bottom]]
    up = X[INDEX[part.top]] - bottom
    side = X[INDEX[f"l_{part.side}"]] - X[INDEX[f"r_{part.side}"]]
    radii = [
        max(part.width * float(np.linalg.norm(side)), 0.06 * h),
        part.length * float(np.linalg.norm(up)) + part.pad * h,
        part.depth * TRUNK_DEPTH * h,
    ]
    return Ellipsoid(name, bottom + part.centre * up, _frame(up, side), np.array(radii))


def body_from_pose(
    pose: ArrayLike, height: float, extras: dict[str, ArrayLike] | None = None
) -> Body:
    """The inflated body around one pose of the canonical skeleton.

    Parameters
    ----------
    pose : (16, 3) float array
        Joint positions in :data:`charanim.skeleton.JOINTS` order (world units, Y up).
    height : float
        Figure height ``h`` the part sizes scale with (e.g. :meth:`Motion.height`).
    extras : dict of str to (3,) float array, optional
        The clip's extra joints in this frame (``head_top``, ``*_hand``, ``*_toe``); hands
        without them are extrapolated along the forearm, feet are left out.

    Returns
    -------
    Body

    Raises
    ------
    InputError
        A pose of the wrong shape or with non-finite positions, or a height that is not
        positive.
    """
    X = np.asarray(pose, dtype=np.float64)
    if X.shape != (len(JOINTS), 3) or not np.isfinite(X).all():
        raise InputError(f"pose must be a finite ({len(JOINTS)}, 3) array, got shape {X.shape}")
    h = float(height)
    if not (np.isfinite(h) and h > 0):
        raise InputError(f"figure height must be positive, got {height!r}")
    ex = {k: np.asarray(v, dtype=np.float64) for k, v in (extras or {}).items()}
    ex = {k: v for k, v in ex.items() if v.shape == (3,) and np.isfinite(v).all()}

    def joint(name: str) -> F64:
        return X[INDEX[name]] if name in INDEX else ex[name]

    parts: list[Primitive] = []
    # The head: centred on the head joint, long axis along the neck -> head(-top) direction.
    head = X[INDEX["head"]]
    up = (ex["head_top"] if "head_top" in ex else 2.0 * head - X[INDEX["neck"]]) - head
    side = X[INDEX["l_shoulder"]] - X[INDEX["r_shoulder"]]
    parts.append(Ellipsoid("head", head.copy(), _frame(up, side), h * np.array(HEAD_AXES)))
    # The trunk: chest and abdomen ellipsoids in the trunk's own frame.
    parts.extend(_trunk_ellipsoid(name, part, X, h) for name, part in TRUNK.items())
    for name, (a, b, r) in CAPSULES.items():
        pa = joint(a)
        if b in INDEX or b in ex:
            pb = joint(b)
        elif name.endswith("_hand"):
            s = name[0]
            along = X[INDEX[f"{s}_wrist"]] - X[INDEX[f"{s}_elbow"]]
            pb = pa + HAND_LENGTH * h * _unit(along, np.array([0.0, -1.0, 0.0]))
        else:
            continue  # no toes in this clip: no feet
        parts.append(Capsule(name, pa.copy(), np.array(pb, dtype=np.float64), r * h))
    return Body(parts=tuple(parts), height=h)


__all__ = [
    "CAPSULES",
    "PART_COLOURS",
    "TRUNK",
    "Body",
    "Capsule",
    "Ellipsoid",
    "Primitive",
    "TrunkPart",
    "body_from_pose",
]
