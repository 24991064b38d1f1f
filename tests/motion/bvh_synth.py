"""Writing small synthetic BVH files for the motion tests, and a slow FK reference."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ROT3 = ("Zrotation", "Xrotation", "Yrotation")
POS3 = ("Xposition", "Yposition", "Zposition")


#: A valid BVH, two joints and two frames, that the error tests break line by line.
# Line numbers: 1 HIERARCHY, 2 ROOT, 5 Hips CHANNELS, 6 JOINT Spine, 8 OFFSET, 9 CHANNELS,
# 10 End Site, 14 closes Spine, 15 closes Hips, 16 MOTION, 17 Frames, 18 Frame Time,
# 19 and 20 the two frames.
SMALL_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 0 0 0 0 0 0 0 0
1 2 3 10 20 30 40 50 60
"""


@dataclass
class Node:
    """A joint of a synthetic skeleton; ``name=None`` makes an End Site."""

    name: str | None
    offset: tuple[float, float, float]
    channels: tuple[str, ...] = ROT3
    children: list[Node] = field(default_factory=list)


def hierarchy_lines(root: Node) -> list[str]:
    lines = ["HIERARCHY"]

    def emit(node: Node, depth: int, is_root: bool) -> None:
        pad = "\t" * depth
        if node.name is None:
            lines.append(f"{pad}End Site")
        else:
            lines.append(f"{pad}{'ROOT' if is_root else 'JOINT'} {node.name}")
        lines.append(pad + "{")
        lines.append(f"{pad}\tOFFSET {' '.join(repr(float(v)) for v in node.offset)}")
        if node.name is not None:
            lines.append(f"{pad}\tCHANNELS {len(node.channels)} {' '.join(node.channels)}")
        for c in node.children:
            emit(c, depth + 1, False)
        lines.append(pad + "}")

    emit(root, 0, True)
    return lines


def n_channels(root: Node) -> int:
    return (len(root.channels) if root.name else 0) + sum(n_channels(c) for c in root.children)


def bvh_text(
    root: Node,
    motion: np.ndarray,
    frame_time: str = "0.0333333",
    fmt: str = "%.10g",
) -> str:
    """The whole file, LF line endings."""
    lines = hierarchy_lines(root)
    lines += ["MOTION", f"Frames: {len(motion)}", f"Frame Time: {frame_time}"]
    lines += [" ".join(fmt % v for v in row) for row in np.atleast_2d(motion)]
    return "\n".join(lines) + "\n"


def write(path: Path, text: str | bytes) -> Path:
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def humanoid(names: dict[str, str], extra: dict[str, list[Node]] | None = None) -> Node:
    """A T-posed, Y-up, +Z-facing humanoid (character's left on +X) with the given names.

    ``names`` maps roles (``hips spine chest neck head lclav lsh lel lwr lhip lkn lan ltoe``,
    ``r*`` likewise) to joint names; a role absent from ``names`` is left out (its
    children attach to its parent). ``extra`` hangs additional nodes under a role.
    """
    extra = extra or {}

    def n(role: str, offset, children: Sequence[Node] = ()) -> list[Node]:
        kids = [*children, *extra.get(role, [])]
        if role not in names:
            return kids
        return [Node(names[role], offset, ROT3, kids)]

    def arm(s: str, sign: float) -> list[Node]:
        hand = n(f"{s}wr", (sign * 6.0, 0, 0), [Node(None, (sign * 2.0, 0, 0))])
        return n(
            f"{s}clav",
            (sign * 1.0, 3.0, 0),
            n(f"{s}sh", (sign * 3.0, 0, 0), n(f"{s}el", (sign * 7.0, 0, 0), hand)),
        )

    def leg(s: str, sign: float) -> list[Node]:
        toe = n(f"{s}toe", (0, -1.0, 3.0), [Node(None, (0, 0, 1.0))])
        return n(
            f"{s}hip",
            (sign * 2.0, -1.0, 0),
            n(f"{s}kn", (0, -9.0, 0), n(f"{s}an", (0, -9.0, 0), toe)),
        )

    head = n("head", (0, 2.0, 0), [Node(None, (0, 4.0, 0))])
    neck = n("neck", (0, 4.0, 0), head)
    chest = n("chest", (0, 3.0, 0), [*neck, *arm("l", 1.0), *arm("r", -1.0)])
    spine = n("spine", (0, 3.0, 0), chest)
    kids = [*spine, *leg("l", 1.0), *leg("r", -1.0)]
    root = Node(names["hips"], (0, 20.0, 0), (*POS3, *ROT3), kids)
    return root


def reference_fk(bvh, frames: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Slow forward kinematics, frame by frame and joint by joint, with scipy rotations.

    Returns positions (len(frames), J, 3) and rotation matrices (len(frames), J, 3, 3).
    """
    n_joints = len(bvh.joint_names)
    pos = np.zeros((len(frames), n_joints, 3))
    rot = np.zeros((len(frames), n_joints, 3, 3))
    for fi, f in enumerate(frames):
        world: list[Rotation] = []
        for j in range(n_joints):
            t = np.array(bvh.offsets[j], dtype=float)
            order, angles = "", []
            for k, ch in enumerate(bvh.channels[j]):
                v = bvh.motion[f, bvh.channel_start[j] + k]
                if ch.endswith("position"):
                    t["XYZ".index(ch[0])] = v
                else:
                    order += ch[0]
                    angles.append(v)
            local = (
                Rotation.from_euler(order, angles, degrees=True) if order else Rotation.identity()
            )
            p = int(bvh.parents[j])
            if p < 0:
                world.append(local)
                pos[fi, j] = t
            else:
                world.append(world[p] * local)
                pos[fi, j] = pos[fi, p] + world[p].apply(t)
            rot[fi, j] = world[j].as_matrix()
    return pos, rot
