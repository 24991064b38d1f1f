"""Meshes for the deformer tests: the shared corpus (tests/corpus.py, triangulated
templates with their joints) plus structured grids, discs and annuli built with numpy
(and scipy's Delaunay)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.spatial import Delaunay


def grid(nx: int, ny: int, jitter: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An nx × ny grid of spacing 1, every quad split along alternating diagonals."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    v = np.stack([i.ravel(), j.ravel()], axis=1).astype(float)
    if jitter:
        v += np.random.default_rng(seed).uniform(-jitter, jitter, v.shape)
    ii, jj = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
    ii, jj = ii.ravel(), jj.ravel()
    a, b = ii + jj * nx, ii + 1 + jj * nx
    c, d = a + nx, b + nx
    even = (ii + jj) % 2 == 0
    t1 = np.where(even[:, None], np.stack([a, b, d], 1), np.stack([a, b, c], 1))
    t2 = np.where(even[:, None], np.stack([a, d, c], 1), np.stack([b, d, c], 1))
    return v, np.concatenate([t1, t2]).astype(np.int64)


def _rings(inner: int, rings: int) -> np.ndarray:
    pts = [np.zeros((1, 2))] if inner == 0 else []
    for r in range(max(inner, 1), rings + 1):
        a = 2 * np.pi * (np.arange(6 * r) + 0.5 * (r % 2)) / (6 * r)
        pts.append(r * np.stack([np.cos(a), np.sin(a)], axis=1))
    return np.concatenate(pts)


def disc(rings: int) -> tuple[np.ndarray, np.ndarray]:
    """A disc of concentric rings (ring r holds 6 r vertices), Delaunay-triangulated."""
    v = _rings(0, rings)
    return v, Delaunay(v).simplices.astype(np.int64)


def annulus(inner: int, rings: int) -> tuple[np.ndarray, np.ndarray]:
    """Rings inner..rings, triangulated, with the triangles over the hole removed."""
    v = _rings(inner, rings)
    t = Delaunay(v).simplices
    centre = np.linalg.norm(v[t].mean(axis=1), axis=1)
    return v, t[centre > inner].astype(np.int64)


def _shared_corpus(large: bool) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """The triangulator's corpus (tests/corpus.py), with its joints as handles."""
    root = str(Path(__file__).resolve().parents[1])
    if root not in sys.path:  # conftest.py normally does this
        sys.path.insert(0, root)
    from corpus import make_corpus

    return [
        (f"corpus-{name}", m.vertices, m.triangles, m.joint_indices)
        for name, m in make_corpus(large).items()
    ]


def corpus(large: bool = True) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray | None]]:
    """(name, vertices, triangles, joints or None): a few hundred to about 20k vertices."""
    meshes: list[tuple[str, np.ndarray, np.ndarray, np.ndarray | None]] = [
        ("grid-300", *grid(20, 15, jitter=0.2, seed=1), None),
        ("disc-1k", *disc(18), None),
        ("annulus-2k", *annulus(8, 28), None),
        ("grid-5k", *grid(80, 64, jitter=0.15, seed=2), None),
    ]
    if large:
        meshes.append(("disc-20k", *disc(81), None))
    return meshes + _shared_corpus(large)


def handles_for(v: np.ndarray, joints: np.ndarray | None, k: int, seed: int = 0) -> np.ndarray:
    """The mesh's joints when it has them (the skeleton handles of paper §6), else k spread
    vertices."""
    if joints is not None and len(joints) >= 2:
        return np.asarray(joints, dtype=np.int64)
    return spread_handles(v, k, seed)


def spread_handles(v: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """k distinct handle vertices: the extreme points in x and y, then random ones."""
    rng = np.random.default_rng(seed)
    ext = [int(np.argmin(v[:, 0])), int(np.argmax(v[:, 0])), int(np.argmax(v[:, 1]))]
    others = rng.choice(len(v), size=k + 3, replace=False).tolist()
    return np.array(list(dict.fromkeys(ext + others))[:k], dtype=np.int64)
