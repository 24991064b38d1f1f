"""A motion clip on charanim's canonical skeleton, in charanim's world: :func:`load_motion`.

World convention: right-handed, **+Y up**, in the units of the BVH file (CMU clips are
in CMU units, about 22 to the figure's height; Rokoko/Mixamo in cm). A clip with another
up axis (the FAIR clips are Z-up) is turned to Y-up by a proper rotation; the forward
direction and the position on the floor are left as the clip has them.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from charanim.motion.axes import detect_up_axis, up_rotation
from charanim.motion.bvh import BVH, read_bvh
from charanim.motion.kinematics import FloatArray
from charanim.motion.mapping import (
    JointSource,
    evaluate_mapping,
    map_skeleton,
    read_mapping,
)
from charanim.skeleton import EXTRA_JOINTS, INDEX


@dataclass(frozen=True, eq=False)
class Motion:
    """A clip's canonical joints and full skeleton, frame by frame, Y-up.

    Attributes
    ----------
    name : str
        The file's stem (``"walk_cmu131_01"``).
    frame_time : float
        Seconds per frame.
    up_axis : str
        The file's up axis, detected or given (``"y"``, ``"z"``, ...); the arrays here are
        already turned to +Y up.
    positions : (F, len(JOINTS), 3) float array
        The canonical joints (:data:`charanim.skeleton.JOINTS` order) in every frame.
    extras : dict of str to (F, 3) float array
        The :data:`charanim.skeleton.EXTRA_JOINTS` the clip has.
    mapping : dict of str to JointSource
        Where each canonical joint (and extra) sits on the BVH skeleton.
    bvh : BVH
        The file as read (its own axes).
    bvh_joint_names : tuple of Jb str
        The BVH joints, End Sites (``"<joint>/End"``) included.
    bvh_parents : (Jb,) int array
        Parent of each BVH joint, ``-1`` for a root.
    bvh_positions : (F, Jb, 3) float array
        World positions of every BVH joint, Y-up.
    bvh_rotations : (F, Jb, 3, 3) float array
        World orientations of every BVH joint, Y-up (proper rotations).
    """

    name: str
    frame_time: float
    up_axis: str
    positions: FloatArray
    extras: dict[str, FloatArray]
    mapping: dict[str, JointSource]
    bvh: BVH
    bvh_joint_names: tuple[str, ...]
    bvh_parents: NDArray[np.intp]
    bvh_positions: FloatArray
    bvh_rotations: FloatArray

    def __post_init__(self) -> None:
        for a in (self.positions, self.bvh_positions, self.bvh_rotations, *self.extras.values()):
            a.flags.writeable = False

    @property
    def n_frames(self) -> int:
        """Number of frames F."""
        return int(self.positions.shape[0])

    @property
    def fps(self) -> float:
        """Frames per second, ``1 / frame_time``."""
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        """Length of the clip in seconds, ``n_frames * frame_time``."""
        return self.n_frames * self.frame_time

    def joint(self, name: str) -> FloatArray:
        """The ``(F, 3)`` track of one canonical joint or mapped extra."""
        if name in INDEX:
            return self.positions[:, INDEX[name]]
        if name in self.extras:
            return self.extras[name]
        raise KeyError(f"{self.name} has no joint {name!r}")

    def height(self) -> float:
        """A robust figure height: the median over frames of the height of the crown
        (``head_top``, else ``head``) above the lower ankle, in file units."""
        top = self.extras.get("head_top", self.joint("head"))[:, 1]
        ankles = np.minimum(self.joint("l_ankle")[:, 1], self.joint("r_ankle")[:, 1])
        return float(np.median(top - ankles))


def load_motion(
    path: str | os.PathLike[str],
    *,
    up_axis: str | None = None,
    mapping: str | os.PathLike[str] | Mapping[str, Any] | None = None,
) -> Motion:
    """Read a BVH clip and put it on the canonical skeleton, Y-up.

    Parameters
    ----------
    path : str or path-like
        The BVH file.
    up_axis : {"y", "z", "x", "-y", "-z", "-x"} or None
        The file's up axis; None detects it from the feet-to-head direction over all
        frames.
    mapping : path, mapping or None
        A ``charanim.mapping/1`` file or document (see :mod:`charanim.motion.mapping`),
        or a dict of canonical joint -> :class:`JointSource`; its entries override the
        automatic matcher.

    Returns
    -------
    Motion

    Raises
    ------
    BVHError
        If the file is malformed.
    SkeletonMappingError
        If the skeleton cannot be mapped onto the canonical joints.
    InputError
        If ``up_axis`` is not one of the accepted values.
    """
    rotation_given = up_rotation(up_axis) if up_axis is not None else None
    bvh = read_bvh(path)
    positions, rotations = bvh.forward_kinematics()
    user = None
    if mapping is not None:
        if isinstance(mapping, Mapping) and all(
            isinstance(v, JointSource | None) for v in mapping.values()
        ):
            user = dict(mapping)
        else:
            user = read_mapping(mapping)
    joint_map = map_skeleton(bvh, positions, user)
    joints, extras = evaluate_mapping(joint_map, bvh, positions)

    if up_axis is None:
        feet = 0.5 * (joints[:, INDEX["l_ankle"]] + joints[:, INDEX["r_ankle"]])
        up_axis = detect_up_axis(joints[:, INDEX["head"]], feet)
        r = up_rotation(up_axis)
    else:
        up_axis = up_axis.lower()
        r = rotation_given
    if not np.array_equal(r, np.eye(3)):
        positions = positions @ r.T
        rotations = r @ rotations
        joints = joints @ r.T
        extras = {k: v @ r.T for k, v in extras.items()}
    return Motion(
        name=Path(path).stem,
        frame_time=bvh.frame_time,
        up_axis=up_axis,
        positions=np.ascontiguousarray(joints),
        extras={k: np.ascontiguousarray(extras[k]) for k in EXTRA_JOINTS if k in extras},
        mapping=joint_map,
        bvh=bvh,
        bvh_joint_names=bvh.joint_names,
        bvh_parents=bvh.parents,
        bvh_positions=np.ascontiguousarray(positions),
        bvh_rotations=np.ascontiguousarray(rotations),
    )


__all__ = ["Motion", "load_motion"]
