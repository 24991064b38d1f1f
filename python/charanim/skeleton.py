"""charanim's canonical skeleton: the named joints that pictures and clips share.

Left and right are the *character's own* (``l_wrist`` is the wrist of the character's
left arm, which appears on the right of a picture of someone facing the camera).

Where each joint sits, so that a person clicking on a picture and a BVH clip agree:

============  =======================================================================
``pelvis``    centre of the pelvis, midway between the two hip joints (near a BVH root,
              which in CMU clips sits higher, at the lower back)
``spine``     the chest: centre of the torso at the bottom of the rib cage, about
              halfway between ``pelvis`` and ``neck``
``neck``      base of the neck, between the shoulders (where the neck meets the torso)
``head``      centre of the head: between the ears, at eye height
``*_shoulder``  the shoulder joint, i.e. the top of the upper arm (not the clavicle)
``*_elbow``   the elbow
``*_wrist``   the wrist (where the hand starts)
``*_hip``     the hip joint, i.e. the top of the thigh
``*_knee``    the knee
``*_ankle``   the ankle
============  =======================================================================

On a BVH clip (:mod:`charanim.motion.mapping`), ``pelvis`` is the midpoint of the two hip
joints, ``neck`` the point of the root-to-head chain level with the two shoulder joints,
``spine`` the point halfway along that chain between them, and ``head`` the midpoint of
the head joint and its End Site (the crown, ``head_top``).

Optional extras, used where present: ``head_top`` (the crown of the head), ``*_hand``
(the tip of the hand), ``*_toe`` (the tip of the foot).
"""

from __future__ import annotations

from typing import Final

#: The joints every stage of charanim understands, in a fixed order. Arrays of canonical
#: joint data, such as (F, J, 3) positions, use this order.
JOINTS: Final[tuple[str, ...]] = (
    "pelvis",
    "spine",
    "neck",
    "head",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
    "l_hip",
    "l_knee",
    "l_ankle",
    "r_hip",
    "r_knee",
    "r_ankle",
)

#: Optional joints: mapped from a clip when it has them, never required.
EXTRA_JOINTS: Final[tuple[str, ...]] = ("head_top", "l_hand", "r_hand", "l_toe", "r_toe")

#: Every name a joints file or mapping may use.
ALL_JOINTS: Final[tuple[str, ...]] = JOINTS + EXTRA_JOINTS

#: Parent of each joint (``pelvis`` is the root); the bones of the stylised skeleton.
PARENT: Final[dict[str, str | None]] = {
    "pelvis": None,
    "spine": "pelvis",
    "neck": "spine",
    "head": "neck",
    "head_top": "head",
    "l_shoulder": "neck",
    "l_elbow": "l_shoulder",
    "l_wrist": "l_elbow",
    "l_hand": "l_wrist",
    "r_shoulder": "neck",
    "r_elbow": "r_shoulder",
    "r_wrist": "r_elbow",
    "r_hand": "r_wrist",
    "l_hip": "pelvis",
    "l_knee": "l_hip",
    "l_ankle": "l_knee",
    "l_toe": "l_ankle",
    "r_hip": "pelvis",
    "r_knee": "r_hip",
    "r_ankle": "r_knee",
    "r_toe": "r_ankle",
}

#: Bones between the required joints, as (parent, child) name pairs.
BONES: Final[tuple[tuple[str, str], ...]] = tuple(
    (p, c) for c, p in PARENT.items() if p is not None and c in JOINTS
)

#: Index of each required joint in :data:`JOINTS`.
INDEX: Final[dict[str, int]] = {name: i for i, name in enumerate(JOINTS)}


def mirror_name(name: str) -> str:
    """Return the joint on the other side (``l_elbow`` <-> ``r_elbow``); centre joints map to
    themselves."""
    if name.startswith("l_"):
        return "r_" + name[2:]
    if name.startswith("r_"):
        return "l_" + name[2:]
    return name


#: For each index of :data:`JOINTS`, the index of its mirror joint (left/right swapped).
MIRROR: Final[tuple[int, ...]] = tuple(INDEX[mirror_name(n)] for n in JOINTS)

__all__ = [
    "ALL_JOINTS",
    "BONES",
    "EXTRA_JOINTS",
    "INDEX",
    "JOINTS",
    "MIRROR",
    "PARENT",
    "mirror_name",
]
