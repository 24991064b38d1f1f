"""Read the joints of an AnimatedDrawings character (``char_cfg.yaml``).

AnimatedDrawings (Smith et al. 2023, facebookresearch/AnimatedDrawings, MIT) stores a drawn
character's rig as ``{width, height, skeleton: [{name, loc: [x, y], parent}, ...]}`` in pixels
of ``texture.png`` (origin top-left, y down). Its 16 names do not mean what charanim's names of
the same spelling mean, so each is mapped by what it *is*, not by how it is spelled.

What the names are: AnimatedDrawings makes the file from a COCO-17 pose estimate, in
``examples/image_to_annotations.py`` (commit 02a98210...): ``root`` and ``hip`` are both the
midpoint of COCO's two hips, ``torso`` the midpoint of the two shoulders, ``neck`` the **nose**,
``*_hand`` COCO's wrist, ``*_foot`` COCO's ankle, and the shoulders, elbows, hips and knees are
COCO's. Its retarget config ``examples/config/retarget/fair1_spf.yaml`` agrees: the bone ending at
``torso`` follows the BVH segment Hips->Spine3 (Spine3 is the top of the FAIR spine, just below
Neck), the one ending at ``neck`` follows Hips->Neck (the head's direction), ``right_hand``
follows RightForeArm->RightHand (the BVH ``RightHand`` joint is the wrist; the tip is
``RightHandEnd``) and ``right_foot`` follows RightLeg->RightFoot (``RightFoot`` is the ankle).
The bundled drawings bear this out: in ``ad_char1`` ``torso`` is the shoulders' midpoint and
``root`` the hips' midpoint to the pixel, and ``neck`` sits in the middle of the face.

The mapping, therefore:

=================================  =================  ====================================
AnimatedDrawings                   charanim           why
=================================  =================  ====================================
``root`` (``hip`` if no ``root``)  ``pelvis``         midpoint of the hips
``torso``                          ``neck``           midpoint of the shoulders: the base
                                                      of the neck (not the chest)
``neck``                           ``head``           the nose: the middle of the face, a
                                                      little below eye height
``{left,right}_shoulder``          ``[lr]_shoulder``  same joint
``{left,right}_elbow``             ``[lr]_elbow``     same joint
``{left,right}_hand``              ``[lr]_wrist``     COCO's wrist, not the hand tip
``{left,right}_hip``               ``[lr]_hip``       same joint
``{left,right}_knee``              ``[lr]_knee``      same joint
``{left,right}_foot``              ``[lr]_ankle``     COCO's ankle, not the toe
=================================  =================  ====================================

``spine`` is derived, as for COCO (:mod:`charanim.joints.coco`): the midpoint of ``pelvis`` and
``neck``, which is where :mod:`charanim.skeleton` defines it. No other joint is derived: the
drawings give no crown of the head, hand tip or toe. Left and right are the character's own in
both conventions, so they carry over unchanged. ``hip`` is the same point as ``root`` in every
file AnimatedDrawings writes and is read only when ``root`` is absent.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Final

from charanim.errors import JointsError
from charanim.joints.model import Joints2D, _check_point, _check_size

#: AnimatedDrawings joint name -> charanim joint name (``hip`` is handled apart: see above).
AD_TO_CANONICAL: Final[dict[str, str]] = {
    "root": "pelvis",
    "torso": "neck",
    "neck": "head",
    "left_shoulder": "l_shoulder",
    "left_elbow": "l_elbow",
    "left_hand": "l_wrist",
    "right_shoulder": "r_shoulder",
    "right_elbow": "r_elbow",
    "right_hand": "r_wrist",
    "left_hip": "l_hip",
    "left_knee": "l_knee",
    "left_foot": "l_ankle",
    "right_hip": "r_hip",
    "right_knee": "r_knee",
    "right_foot": "r_ankle",
}

#: Every name of AnimatedDrawings' 16-joint character skeleton.
AD_JOINTS: Final[frozenset[str]] = frozenset(AD_TO_CANONICAL) | {"hip"}


def is_char_cfg(data: object) -> bool:
    """Whether a parsed YAML/JSON document looks like an AnimatedDrawings ``char_cfg``."""
    return isinstance(data, Mapping) and "skeleton" in data


def joints_from_char_cfg(data: Mapping[str, Any], *, source: str = "<char_cfg>") -> Joints2D:
    """Convert a parsed AnimatedDrawings ``char_cfg`` to charanim's joints.

    Parameters
    ----------
    data : mapping
        The parsed ``char_cfg.yaml``: ``width``, ``height`` and ``skeleton``, a list of
        ``{name, loc: [x, y], parent}``.
    source : str
        What to call the file in error messages.

    Returns
    -------
    Joints2D
        Up to 16 joints (15 mapped and the derived ``spine``), as in the module's table.

    Raises
    ------
    JointsError
        If the size or skeleton is malformed, a name is not one of AnimatedDrawings' 16 (a
        custom rig, which cannot be mapped by name), or a name repeats.
    """
    if not is_char_cfg(data):
        raise JointsError(f"{source}: not an AnimatedDrawings char_cfg (no 'skeleton')")
    skeleton = data["skeleton"]
    if not isinstance(skeleton, list):
        raise JointsError(f"{source}: 'skeleton' must be a list of joints")
    width, height = _check_size(data.get("width"), data.get("height"), source)
    locs: dict[str, tuple[float, float]] = {}
    for i, entry in enumerate(skeleton):
        if not isinstance(entry, Mapping) or "name" not in entry or "loc" not in entry:
            raise JointsError(f"{source}: skeleton entry {i} must have 'name' and 'loc'")
        name = entry["name"]
        if not isinstance(name, str):
            raise JointsError(
                f"{source}: skeleton entry {i}'s name must be a string, got "
                f"{type(name).__name__} {_short(name)}"
            )
        if name not in AD_JOINTS:
            raise JointsError(
                f"{source}: unknown AnimatedDrawings joint {name!r} "
                f"(known: {', '.join(sorted(AD_JOINTS))})"
            )
        if name in locs:
            raise JointsError(f"{source}: AnimatedDrawings joint {name!r} appears twice")
        locs[name] = _check_point(name, entry["loc"], width, height, source)
    if "root" not in locs and "hip" in locs:
        locs["root"] = locs["hip"]
    locs.pop("hip", None)
    points = {AD_TO_CANONICAL[n]: loc for n, loc in locs.items()}
    if "pelvis" in points and "neck" in points:
        (px, py), (nx, ny) = points["pelvis"], points["neck"]
        points["spine"] = ((px + nx) / 2, (py + ny) / 2)
    return Joints2D._checked(width, height, points, (), source)


def _short(value: object, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


__all__ = ["AD_JOINTS", "AD_TO_CANONICAL", "is_char_cfg", "joints_from_char_cfg"]
