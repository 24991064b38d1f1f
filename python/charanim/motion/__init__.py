"""Motion data: BVH files, forward kinematics and the canonical skeleton.

* :func:`read_bvh` reads a BVH file as it is (:class:`BVH`: hierarchy, channel layout,
  ``(F, C)`` channel values) and :meth:`BVH.forward_kinematics` gives world joint
  positions ``(F, J, 3)`` and orientations ``(F, J, 3, 3)``.
* :func:`load_motion` also maps the skeleton onto charanim's canonical joints
  (:mod:`charanim.skeleton`) and turns the clip to charanim's world, right-handed and
  +Y up in the file's units: a :class:`Motion`.
"""

from __future__ import annotations

from charanim.motion.axes import UP_AXES, detect_up_axis, up_rotation
from charanim.motion.bvh import BVH, read_bvh
from charanim.motion.kinematics import euler_to_matrix, forward_kinematics
from charanim.motion.mapping import (
    MAPPING_FORMAT,
    JointSource,
    map_skeleton,
    mapping_document,
    parse_joint_name,
    read_mapping,
)
from charanim.motion.motion import Motion, load_motion

__all__ = [
    "BVH",
    "MAPPING_FORMAT",
    "UP_AXES",
    "JointSource",
    "Motion",
    "detect_up_axis",
    "euler_to_matrix",
    "forward_kinematics",
    "load_motion",
    "map_skeleton",
    "mapping_document",
    "parse_joint_name",
    "read_bvh",
    "read_mapping",
    "up_rotation",
]
