"""Reading a BVH joint name as a side and a body-part key, for the skeleton matcher
(:mod:`charanim.motion.mapping`): a namespace or ``Bip01`` prefix dropped, words split
(camelCase, ``_``, ``.``, ``-``, spaces), a side marker taken from the start or the end, and the
synonyms of each body part."""

from __future__ import annotations

import re
from dataclasses import dataclass

_SIDES = {"left": "l", "l": "l", "lf": "l", "right": "r", "r": "r", "rt": "r"}
_PREFIX_RE = re.compile(r"^(bip0*1|mixamorig\d*)[\s_.\-]*", re.IGNORECASE)
_WORD_RE = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")

_CENTRE = {
    "pelvis": {"hips", "hip", "pelvis", "root"},
    "neck": {"neck", "lowerneck", "upperneck"},
    "head": {"head"},
}
_LIMB = {
    "clavicle": {"collar", "clavicle", "collarbone", "scapula"},
    "upperarm": {"arm", "upperarm", "uparm", "humerus", "shldr"},
    "forearm": {"forearm", "lowerarm", "loarm", "lowarm", "elbow"},
    "hand": {"hand", "wrist"},
    "thigh": {"upleg", "upperleg", "thigh", "hip", "femur"},
    "shin": {"leg", "lowerleg", "loleg", "lowleg", "shin", "knee", "calf", "tibia"},
    "foot": {"foot", "ankle"},
    "toe": {"toe", "toes", "toebase", "ball"},
}
_KNOWN_KEYS = set().union(*_LIMB.values(), {"shoulder"})
_NOT_CROWN = ("eye", "jaw", "ear", "nose", "tongue", "mouth", "brow", "lip", "teeth", "cheek")
_SIDE_FINGERS = ("thumb", "index", "pinky", "ring", "little")


@dataclass(frozen=True)
class JointName:
    """A BVH joint name read as a side and a body-part key.

    Attributes
    ----------
    side : {"l", "r"} or None
        The side marker, if the name has one.
    key : str
        The lower-case words without the side marker and digits, joined
        (``"mixamorig:LeftUpLeg"`` -> ``"upleg"``, ``"Thigh.R"`` -> ``"thigh"``).
    """

    side: str | None
    key: str


def parse_joint_name(name: str) -> JointName:
    """Read a side marker and a body-part key from a joint name.

    Parameters
    ----------
    name : str
        A BVH joint name such as ``"mixamorig:LeftArm"``, ``"upperarm_l"``, ``"L_Knee"``.

    Returns
    -------
    JointName
    """
    base = re.split(r"[:|]", name)[-1]
    base = _PREFIX_RE.sub("", base)
    words: list[str] = []
    for part in re.split(r"[\s_.\-/]+", base):
        words += [w.lower() for w in _WORD_RE.findall(part)]
    side = None
    if len(words) > 1 and words[0] in _SIDES:
        side, words = _SIDES[words[0]], words[1:]
    elif len(words) > 1 and words[-1] in _SIDES:
        side, words = _SIDES[words[-1]], words[:-1]
    elif words:
        rest = "".join(w for w in words[1:] if not w.isdigit())
        for prefix in ("left", "right", "l", "r"):
            if words[0].startswith(prefix) and (words[0][len(prefix) :] + rest) in _KNOWN_KEYS:
                side = _SIDES[prefix]
                words = [words[0][len(prefix) :], *words[1:]]
                break
    return JointName(side, "".join(w for w in words if not w.isdigit()))


__all__ = ["JointName", "parse_joint_name"]
