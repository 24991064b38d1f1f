"""Per-vertex weights of the fitted mesh, for animating it (paper §7): each vertex's blend
weights over the bones (:func:`vertex_bone_weights`, the local frames of the triangles near
a joint) and its inflation alpha (:func:`inflation_weights`, the height of a round
cross-section: zero on the outline, the limb's half-width at its bone)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from charanim.shapes.templates import segment_distance
from charanim.skeleton import BONES, INDEX

__all__ = ["inflation_weights", "vertex_bone_weights"]


F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


_PARENT_IDX = np.array([INDEX[p] for p, _ in BONES])
_CHILD_IDX = np.array([INDEX[c] for _, c in BONES])


def vertex_bone_weights(
    vertices: F64, joints: F64, layer_mask: NDArray[np.bool_], layer_bones: tuple, scale: float
) -> F64:
    """Blend weights of every vertex over the 15 bones (for the local frames of §7).

    A vertex takes the bones of its layers; its nearest bone gets weight 1 and any other
    within ``scale`` of that distance a smooth share, ``(1 - (d - d_min) / scale)^2``.

    Parameters
    ----------
    vertices : (V, 2) float array
        T'.
    joints : (16, 2) float array
    layer_mask : (V, L) bool array
    layer_bones : sequence of L sequences of int
    scale : float
        Pixels over which the weights of the bones at a joint fade.

    Returns
    -------
    (V, 15) float array
        Rows sum to 1.
    """
    d = segment_distance(vertices, joints[_PARENT_IDX], joints[_CHILD_IDX])  # (V, 15)
    member = np.zeros((layer_mask.shape[1], len(BONES)), dtype=bool)
    for k, bones in enumerate(layer_bones):
        member[k, list(bones)] = True
    allowed = (layer_mask.astype(np.int64) @ member.astype(np.int64)) > 0
    allowed[~allowed.any(axis=1)] = True
    d = np.where(allowed, d, np.inf)
    rel = (d - d.min(axis=1, keepdims=True)) / max(scale, 1e-9)
    w = np.clip(1.0 - rel, 0.0, 1.0) ** 2
    return w / w.sum(axis=1, keepdims=True)


def inflation_weights(
    vertices: F64,
    outline: tuple[I64, ...],
    layer_mask: NDArray[np.bool_],
    handles: I64,
    chunk: int = 512,
) -> F64:
    """The inflation alpha of §7 per vertex, in pixels.

    With ``d`` the distance to the outline of the vertex's layer and ``w`` the limb's
    half-width (``d`` at the nearest joint or bone vertex of that layer), alpha is the
    height of a round cross-section, ``sqrt(d' (2 w - d'))`` with ``d' = min(d, w)``: zero
    on the outline, ``w`` at the bone. A vertex on several layers takes the largest.

    Parameters
    ----------
    vertices : (V, 2) float array
    outline : tuple of (N_l,) int arrays
    layer_mask : (V, L) bool array
    handles : (H,) int array
        Joint and bone vertices.
    chunk : int
        Vertices measured at a time (memory: ``chunk`` times the outline's length).

    Returns
    -------
    (V,) float array
    """
    n = len(vertices)
    alpha = np.zeros(n)
    for k, loop in enumerate(outline):
        verts = np.flatnonzero(layer_mask[:, k])
        a = vertices[loop]
        b = vertices[np.roll(loop, -1)]
        d = _outline_distance(vertices[verts], a, b, chunk)
        dist = np.zeros(n)
        dist[verts] = d
        hk = handles[layer_mask[handles, k]]
        if hk.size == 0:
            continue
        nearest = np.argmin(
            np.linalg.norm(vertices[verts][:, None] - vertices[hk][None], axis=2), axis=1
        )
        w = np.maximum(dist[hk][nearest], 1e-9)
        dd = np.minimum(d, w)
        alpha[verts] = np.maximum(alpha[verts], np.sqrt(dd * (2 * w - dd)))
    return alpha


def _outline_distance(points: F64, a: F64, b: F64, chunk: int = 512) -> F64:
    """(N,) float array: each point's distance to the nearest of the segments ``a - b``
    (S, 2); ``segment_distance(points, a, b).min(axis=1)`` to the bit, in a fraction of
    its time and memory (the squared distances of a chunk of points, one root each)."""
    ab = b - a
    ll = np.maximum((ab**2).sum(axis=1), 1e-300)
    ax, ay, abx, aby = a[:, 0], a[:, 1], ab[:, 0], ab[:, 1]
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        px, py = points[s : s + chunk, 0:1], points[s : s + chunk, 1:2]
        t = ((px - ax) * abx + (py - ay) * aby) / ll
        np.clip(t, 0.0, 1.0, out=t)
        ex = px - (ax + t * abx)
        ey = py - (ay + t * aby)
        out[s : s + chunk] = np.sqrt((ex * ex + ey * ey).min(axis=1, initial=np.inf))
    return out
