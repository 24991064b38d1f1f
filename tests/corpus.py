"""A corpus of template-like regions and their triangulations, shared by the test suites.

``make_corpus()`` returns ``{name: CorpusMesh}``; each entry keeps the region it was made
from (so invariants can be checked against the input) and the output vertex indices of
its "joints" (the skeleton joints where there is a skeleton, else a few spread-out
outline vertices), ready to serve as deformation handles. Sizes range from a few hundred
to about 20k vertices. ``make_corpus(large=False)`` leaves out the largest entries.

Import it as ``from corpus import make_corpus`` (``tests/`` is on ``sys.path`` through
``tests/conftest.py``), or use the ``mesh_corpus`` fixture.
"""

from __future__ import annotations

from functools import cache
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from charanim.mesh import triangulate


class CorpusRegion(NamedTuple):
    """The input of one corpus entry (see :func:`charanim.triangulate`)."""

    outline: list[NDArray[np.float64]]
    holes: list[NDArray[np.float64]]
    points: NDArray[np.float64]
    segments: NDArray[np.int64]
    min_angle_deg: float
    max_area: float | None


class CorpusMesh(NamedTuple):
    """One triangulated corpus entry."""

    vertices: NDArray[np.float64]
    triangles: NDArray[np.int64]
    joint_indices: NDArray[np.int64]
    region: CorpusRegion


def circle(center: tuple[float, float], radius: float, n: int) -> NDArray[np.float64]:
    """``n`` points counter-clockwise on a circle."""
    t = 2 * np.pi * np.arange(n) / n
    return np.stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)], axis=1)


def star() -> NDArray[np.float64]:
    """A five-pointed star with 72° tips (no input angle below 30°)."""
    i = np.arange(10)
    t = np.pi * i / 5 + 0.1
    r = np.where(i % 2 == 0, 10.0, 6.0)
    return np.stack([r * np.cos(t), r * np.sin(t)], axis=1)


def l_shape() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """An L-shaped outline and a square hole in its corner."""
    outline = np.array([[0, 0], [6, 0], [6, 2], [2, 2], [2, 6], [0, 6]], dtype=float)
    hole = np.array([[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]])
    return outline, hole


def humanoid() -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], int]:
    """A humanoid silhouette (y up, arms out, legs apart) and a 16-joint skeleton.

    Returns ``(outline, points, segments, n_joints)``: the first ``n_joints`` points are
    the joints; every bone is split into three segments by two extra constraint vertices
    (paper §6), which follow the joints in ``points``.
    """
    head = [
        (17 * np.cos(t), 195 + 17 * np.sin(t)) for t in np.radians(np.linspace(-62.0, 242.0, 21))
    ]
    right = [(-40, 0), (-20, 0), (0, 80), (20, 0), (40, 0), (15, 100), (15, 140), (70, 120)]
    right += [(75, 130), (20, 165), (8, 170), (8, 178)]
    left = [(-8, 178), (-8, 170), (-20, 165), (-75, 130), (-70, 120), (-15, 140), (-15, 100)]
    outline = np.array([*right, *head, *left], dtype=float)
    joints = np.array(
        [
            (0, 95), (0, 130), (0, 168), (0, 192),  # pelvis, spine, neck, head
            (-10, 92), (-18, 45), (-28, 8),  # left hip, knee, ankle
            (10, 92), (18, 45), (28, 8),  # right hip, knee, ankle
            (-18, 160), (-45, 143), (-68, 128),  # left shoulder, elbow, wrist
            (18, 160), (45, 143), (68, 128),  # right shoulder, elbow, wrist
        ],
        dtype=float,
    )  # fmt: skip
    bones = np.array(
        [[0, 1], [1, 2], [2, 3], [0, 4], [4, 5], [5, 6], [0, 7], [7, 8], [8, 9], [2, 10]]
    )
    bones = np.concatenate([bones, [[10, 11], [11, 12], [2, 13], [13, 14], [14, 15]]])
    n = len(joints)
    a, b = joints[bones[:, 0]], joints[bones[:, 1]]
    extra = np.concatenate([a + (b - a) / 3, a + 2 * (b - a) / 3])  # (2B, 2)
    nb = len(bones)
    first, second = n + np.arange(nb), n + nb + np.arange(nb)
    pieces = [(bones[:, 0], first), (first, second), (second, bones[:, 1])]
    segments = np.concatenate([np.stack(p, 1) for p in pieces])
    return outline, np.concatenate([joints, extra]), segments.astype(np.int64), n


def regions(large: bool = True) -> dict[str, CorpusRegion]:
    """The corpus inputs by name."""
    no_points = np.zeros((0, 2))
    no_segments = np.zeros((0, 2), dtype=np.int64)
    l_outline, l_hole = l_shape()
    h_outline, h_points, h_segments, _ = humanoid()
    out = {
        "circle": CorpusRegion([circle((0, 0), 10, 64)], [], no_points, no_segments, 25.0, 1.0),
        "star": CorpusRegion([star()], [], no_points, no_segments, 25.0, 0.2),
        "l_hole": CorpusRegion([l_outline], [l_hole], no_points, no_segments, 28.0, 0.01),
        "humanoid": CorpusRegion([h_outline], [], h_points, h_segments, 25.0, 10.0),
    }
    if large:
        out["humanoid_fine"] = CorpusRegion([h_outline], [], h_points, h_segments, 25.0, 0.45)
        out["circle_fine"] = CorpusRegion(
            [circle((0, 0), 10, 256)], [], no_points, no_segments, 30.0, 0.01
        )
    return out


@cache
def make_corpus(large: bool = True) -> dict[str, CorpusMesh]:
    """Triangulate every corpus region; ``{name: CorpusMesh}`` (cached, do not mutate)."""
    out = {}
    n_joints = humanoid()[3]
    for name, r in regions(large).items():
        tri = triangulate(
            r.outline,
            holes=r.holes,
            points=r.points,
            segments=r.segments,
            min_angle_deg=r.min_angle_deg,
            max_area=r.max_area,
        )
        n_rings = sum(len(o) for o in r.outline) + sum(len(h) for h in r.holes)
        if name.startswith("humanoid"):
            joints = tri.input_index[n_rings : n_rings + n_joints]
        else:
            n = len(r.outline[0])
            joints = tri.input_index[[0, n // 3, 2 * n // 3]]
        out[name] = CorpusMesh(tri.vertices, tri.triangles, joints, r)
    return out
