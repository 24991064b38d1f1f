"""Meshes for the deformer tests: the shared corpus (tests/corpus.py) when it is there,
plus structured grids, discs and annuli built with numpy (and scipy's Delaunay)."""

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


def _corpus() -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The triangulator's shared corpus, if present (best effort: its API may vary)."""
    root = str(Path(__file__).resolve().parents[1])
    if not (Path(root) / "corpus.py").exists():
        return []
    if root not in sys.path:
        sys.path.insert(0, root)
    try:
        import corpus  # type: ignore[import-not-found]
    except Exception:
        return []
    found = []
    for name, mesh in getattr(corpus, "MESHES", {}).items():
        try:
            v, t = (mesh() if callable(mesh) else mesh)[:2]
            found.append((f"corpus-{name}", np.asarray(v, float), np.asarray(t, np.int64)))
        except Exception:
            continue
    return found


def corpus(large: bool = True) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, vertices, triangles) from a few hundred to about 20k vertices."""
    meshes = [
        ("grid-300", *grid(20, 15, jitter=0.2, seed=1)),
        ("disc-1k", *disc(18)),
        ("annulus-2k", *annulus(8, 28)),
        ("grid-5k", *grid(80, 64, jitter=0.15, seed=2)),
    ]
    if large:
        meshes.append(("disc-20k", *disc(81)))
    return meshes + _corpus()


def spread_handles(v: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """k distinct handle vertices: the extreme points in x and y, then random ones."""
    rng = np.random.default_rng(seed)
    ext = [int(np.argmin(v[:, 0])), int(np.argmax(v[:, 0])), int(np.argmax(v[:, 1]))]
    others = rng.choice(len(v), size=k + 3, replace=False).tolist()
    return np.array(list(dict.fromkeys(ext + others))[:k], dtype=np.int64)
