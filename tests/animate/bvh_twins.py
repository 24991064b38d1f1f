"""Twins of a BVH clip in other conventions: another up axis, other units, far from the
origin. Each twin is the same motion written as another exporter would write it, so that
``load_motion`` and ``animate`` must treat it like the original.

Only the root carries position channels in the clips this is used on (checked); the root's
rotation is composed with the turn of the axes and written back in its own channel order.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _channels(lines: list[str]) -> list[list[str]]:
    return [ln.split()[2:] for ln in lines if ln.strip().startswith("CHANNELS")]


def make_twin(
    source: str | Path,
    out: str | Path,
    *,
    turn: np.ndarray | None = None,
    scale: float = 1.0,
    shift: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Path:
    """Write ``source`` with every world point ``p`` taken to ``scale * turn @ p + shift``.

    Parameters
    ----------
    turn : (3, 3) proper rotation, optional
        E.g. the turn from Y-up to Z-up, ``(x, y, z) -> (x, -z, y)``.
    scale : float
        Units: 0.01 writes a centimetre clip in metres.
    shift : (3,) float
        Added to the root's position (after the turn and scale), in the twin's units.
    """
    Q = np.eye(3) if turn is None else np.asarray(turn, dtype=np.float64)
    text = Path(source).read_text()
    head, motion = text.split("MOTION", 1)
    lines = head.splitlines()
    chans = _channels(lines)
    root = chans[0]
    assert root[:3] == ["Xposition", "Yposition", "Zposition"], root
    assert all(not any(c.endswith("position") for c in ch) for ch in chans[1:]), "positions"
    order = "".join(c[0] for c in root[3:6])  # e.g. "ZYX"
    out_lines = []
    seen_root_offset = False
    for ln in lines:
        m = re.match(rf"^(\s*)OFFSET\s+({_NUM})\s+({_NUM})\s+({_NUM})\s*$", ln)
        if m:
            v = np.array([float(m.group(k)) for k in (2, 3, 4)])
            # The root's offset is in the world's axes; the others in their parent's frame,
            # which the turned root carries along: only the scale applies to them.
            v = scale * (Q @ v) if not seen_root_offset else scale * v
            seen_root_offset = True
            ln = f"{m.group(1)}OFFSET {v[0]:.6f} {v[1]:.6f} {v[2]:.6f}"
        out_lines.append(ln)
    mlines = motion.strip("\n").splitlines()
    header, rows = mlines[:2], mlines[2:]
    data = np.array([[float(x) for x in r.split()] for r in rows if r.strip()])
    pos = data[:, 0:3] @ Q.T * scale + np.asarray(shift)
    rot = Rotation.from_euler(order.upper(), data[:, 3:6], degrees=True)
    new = Rotation.from_matrix(Q) * rot
    data[:, 0:3] = pos
    data[:, 3:6] = new.as_euler(order.upper(), degrees=True)
    body = "\n".join(" ".join(f"{x:.6f}" for x in row) for row in data)
    p = Path(out)
    p.write_text("\n".join(out_lines) + "\nMOTION\n" + "\n".join(header) + "\n" + body + "\n")
    return p


#: The turn that writes a Y-up clip Z-up: (x, y, z) -> (x, -z, y), the inverse of the one
#: ``charanim.motion.axes`` applies to a Z-up file.
Y_TO_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
