"""Outline rings of the shape templates (paper §6): the boundary loop of a triangulation, and
the geometry that keeps a ring simple and clear of its layer's points and bones (densify,
clear, self-intersection, distances to segments)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "boundary_loop",
    "clear_ring",
    "densify_ring",
    "polygon_self_intersects",
    "segment_distance",
]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


def segment_distance(p: F64, a: F64, b: F64) -> F64:
    """Distances from points to segments.

    Parameters
    ----------
    p : (N, 2) float array
    a, b : (S, 2) float arrays
        Segment end points (a segment may be a single point).

    Returns
    -------
    (N, S) float array
    """
    ab = b - a
    ll = np.maximum((ab**2).sum(axis=1), 1e-300)
    t = ((p[:, None, :] - a[None]) * ab[None]).sum(axis=2) / ll
    t = np.clip(t, 0.0, 1.0)
    q = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None, :] - q, axis=2)


def boundary_loop(triangles: I64, n_vertices: int) -> I64:
    """The outer boundary of a triangulated region, as an ordered vertex loop.

    Parameters
    ----------
    triangles : (T, 3) int array
        One layer's triangles, positive signed area, forming a disc.
    n_vertices : int

    Returns
    -------
    (N,) int64 array
        The boundary vertices in the order of the triangles' edges (the region lies to the
        left of each step in (x, y)); the longest loop when there are several.
    """
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    key = e[:, 0] * n_vertices + e[:, 1]
    rev = e[:, 1] * n_vertices + e[:, 0]
    b = e[~np.isin(key, rev)]
    nxt = np.full(n_vertices, -1, dtype=np.int64)
    nxt[b[:, 0]] = b[:, 1]
    # Order each loop by pointer doubling (log2 N vectorised steps, no loop over vertices).
    best = np.zeros(0, dtype=np.int64)
    left = np.zeros(n_vertices, dtype=bool)
    left[b[:, 0]] = True
    while left.any() and left.sum() > len(best):
        start = int(np.argmax(left))
        order = np.array([start], dtype=np.int64)
        jump = nxt.copy()
        while True:
            new = jump[order]
            stop = np.flatnonzero((new == start) | (new < 0))
            if stop.size:
                order = np.concatenate([order, new[: stop[0]]])
                break
            order = np.concatenate([order, new])
            jump = np.where(jump >= 0, jump[np.maximum(jump, 0)], -1)
        left[order] = False
        if len(order) > len(best):
            best = order
    return best


def _inside(poly: F64, pts: F64) -> NDArray[np.bool_]:
    """Points strictly inside a polygon (even-odd rule), vectorised."""
    x, y = pts[:, 0:1], pts[:, 1:2]
    a, b = poly, np.roll(poly, -1, axis=0)
    cond = (a[None, :, 1] > y) != (b[None, :, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = a[None, :, 0] + (y - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (
            b[None, :, 1] - a[None, :, 1]
        )
    return ((cond & (x < xs)).sum(axis=1) % 2) == 1


def densify_ring(ring: F64, step: float) -> F64:
    """A closed polygon with every edge longer than ``step`` split evenly.

    The outline vertices are what snapping moves (:mod:`charanim.shapes.snap`), so they
    are given at about the template's spacing: the triangulator splits an outline edge
    only where its quality bounds need it, which leaves long straight stretches with few
    vertices to follow a silhouette that is not straight.

    Parameters
    ----------
    ring : (N, 2) float array
        The polygon, implicitly closed.
    step : float
        Longest edge wanted, pixels (positive).

    Returns
    -------
    (M, 2) float array
        ``ring``'s vertices, in order, with points added along its long edges.
    """
    ring = np.asarray(ring, dtype=np.float64)
    d = np.roll(ring, -1, axis=0) - ring
    pieces = np.maximum(np.ceil(np.linalg.norm(d, axis=1) / step), 1).astype(np.int64)
    edge = np.repeat(np.arange(len(ring)), pieces)
    first = np.repeat(np.cumsum(pieces) - pieces, pieces)
    t = (np.arange(len(edge)) - first) / pieces[edge]
    return ring[edge] + t[:, None] * d[edge]


def _bones_cross(ring: F64, points: F64, segments: I64) -> bool:
    """Whether a bone (a pair of indices into ``points``) crosses an edge of ``ring``."""
    a, b = points[segments[:, 0]], points[segments[:, 1]]
    return bool(_cross_pairs(a, b, ring, np.roll(ring, -1, axis=0)).any())


def clear_ring(ring: F64, points: F64, segments: I64, clearance: float, rounds: int = 3) -> F64:
    """A layer's outline kept ``clearance`` away from its points, its bones and itself.

    Snapping may bring an outline within a hair of a joint near the silhouette's edge (an
    ankle at the tip of a foot); the triangulation between them would be as fine as the gap
    (triangles of a thousandth of a square pixel, folding freely in animation); or bring
    two stretches of one outline within a hair of each other (an arm's outline snapped
    against the trunk's); or leave two vertices a hair apart on one corner. Edges shorter
    than half the clearance lose a vertex; where an edge passes closer than ``clearance``
    to a point, vertices go in around the closest place, half a clearance apart; every
    vertex closer than that to a point, a bone or an edge of the outline further along it
    then moves along the outline's normal, away from it, until it is ``clearance`` away
    (by at most ``clearance`` a round).

    Parameters
    ----------
    ring : (N, 2) float array
        The outline, a simple polygon holding the points.
    points : (P, 2) float array
        The layer's points (joints, bone vertices, stitch points).
    segments : (S, 2) int array
        The bones, as pairs of indices into ``points``.
    clearance : float
        Pixels.
    rounds : int
        Passes of splitting and moving (a moved vertex may bring its edges near another
        point).

    Returns
    -------
    (M, 2) float array
        The moved outline (not checked: the caller checks it is still simple and holds the
        points); ``ring`` itself where nothing is too close.
    """
    segs = np.asarray(segments, dtype=np.int64).reshape(-1, 2)
    pts = np.asarray(points, dtype=np.float64)
    a = np.vstack([pts[segs[:, 0]], pts])  # the bones, then every point on its own
    b = np.vstack([pts[segs[:, 1]], pts])
    out = np.asarray(ring, dtype=np.float64)
    for _ in range(rounds):
        # An edge shorter than half the clearance (two snapped vertices on one corner) is a
        # feature that small too: drop its second vertex (not two neighbours at once).
        short = np.linalg.norm(np.roll(out, -1, axis=0) - out, axis=1) < 0.5 * clearance
        drop = np.roll(short, 1)
        drop &= ~np.roll(drop, 1)
        if not drop.any() or len(out) - drop.sum() < 3:
            break
        out = out[~drop]
    offsets = 0.5 * clearance * np.arange(-2, 3)  # along the edge, around the closest place
    for _ in range(rounds):
        # Edges passing a point closer than the clearance between their ends: split there.
        d = np.roll(out, -1, axis=0) - out
        length = np.maximum(np.linalg.norm(d, axis=1), 1e-300)
        s = ((pts[:, None, :] - out[None]) * d[None]).sum(axis=2) / length  # (P, N)
        foot = out[None] + (np.clip(s / length, 0.0, 1.0)[..., None] * d[None])
        gap = np.linalg.norm(pts[:, None, :] - foot, axis=2)
        inner = (s > 0.4 * clearance) & (s < length - 0.4 * clearance)
        gap = np.where(inner, gap, np.inf)
        nearest = np.argmin(gap, axis=0)  # (N,) the closest point to each edge
        edge = np.flatnonzero(gap[nearest, np.arange(len(out))] < clearance)
        if edge.size:
            at = s[nearest[edge], edge][:, None] + offsets[None]  # (E, 5) along the edge
            ok = (at > 0.4 * clearance) & (at < length[edge, None] - 0.4 * clearance)
            e, k = np.nonzero(ok)
            t = at[e, k] / length[edge[e]]
            new = out[edge[e]] + t[:, None] * d[edge[e]]
            key = np.concatenate([np.arange(len(out), dtype=np.float64), edge[e] + t])
            out = np.vstack([out, new])[np.argsort(key, kind="stable")]
        # Vertices closer than the clearance to a point, a bone or an edge of the outline
        # further along it (where two stretches of outline nearly touch): along the normal,
        # away from it, by at most the clearance.
        dist = segment_distance(out, a, b)
        j = np.argmin(dist, axis=1)
        near = dist[np.arange(len(out)), j]
        q = _closest_on_segments(out, a[j], b[j])
        q_self, near_self = _nearest_other_edge(out, clearance)
        self_first = near_self < near
        near = np.where(self_first, near_self, near)
        q = np.where(self_first[:, None], q_self, q)
        move = np.flatnonzero(near < clearance)
        if move.size == 0:
            if edge.size == 0:
                break
            continue
        w = out[move] - q[move]  # from the obstacle
        n = _ring_normals(out)[move]
        n = np.where(((w * n).sum(axis=1) < 0)[:, None], -n, n)  # away from the obstacle
        bw = (w * n).sum(axis=1)
        h = -bw + np.sqrt(np.maximum(bw**2 - (w**2).sum(axis=1) + clearance**2, 0.0))
        out = out.copy()
        out[move] += np.minimum(h, clearance)[:, None] * n
    return out


def _closest_on_segments(p: F64, a: F64, b: F64) -> F64:
    """(N, 2) closest point to ``p[i]`` on the segment ``a[i]-b[i]``."""
    ab = b - a
    u = ((p - a) * ab).sum(axis=1) / np.maximum((ab**2).sum(axis=1), 1e-300)
    return a + np.clip(u, 0.0, 1.0)[:, None] * ab


def _nearest_other_edge(ring: F64, radius: float) -> tuple[F64, F64]:
    """For every vertex of a closed polygon, the closest point on an edge more than two
    edges away along it, and its distance (``inf`` where none is within ``radius``).

    Returns
    -------
    q : (N, 2) float array
    dist : (N,) float array
    """
    from scipy.spatial import cKDTree

    n = len(ring)
    nxt = np.roll(ring, -1, axis=0)
    half = 0.5 * np.linalg.norm(nxt - ring, axis=1)
    # Candidate (vertex, edge) pairs: the edge's midpoint within radius + its half-length.
    pairs = cKDTree(ring).sparse_distance_matrix(
        cKDTree(0.5 * (ring + nxt)), radius + float(half.max(initial=0.0)), output_type="ndarray"
    )
    i, e = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    steps = (e - i) % n
    keep = (steps > 2) & (steps < n - 3)  # edges i-3 .. i+2 are the vertex's own corner
    i, e = i[keep], e[keep]
    q_pair = _closest_on_segments(ring[i], ring[e], nxt[e])
    d_pair = np.linalg.norm(ring[i] - q_pair, axis=1)
    q = np.zeros_like(ring)
    dist = np.full(n, np.inf)
    order = np.lexsort((d_pair, i))  # by vertex, nearest first
    first = order[np.r_[True, i[order][1:] != i[order][:-1]]] if order.size else order
    q[i[first]] = q_pair[first]
    dist[i[first]] = d_pair[first]
    return q, dist


def _ring_normals(ring: F64) -> F64:
    """(N, 2) unit normals of a closed polygon at its vertices (either side)."""
    d_next = np.roll(ring, -1, axis=0) - ring
    d_prev = ring - np.roll(ring, 1, axis=0)
    d = d_next / np.maximum(np.linalg.norm(d_next, axis=1, keepdims=True), 1e-12)
    d += d_prev / np.maximum(np.linalg.norm(d_prev, axis=1, keepdims=True), 1e-12)
    n = np.stack([d[:, 1], -d[:, 0]], axis=1)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _cross_pairs(a: F64, b: F64, c: F64, d: F64) -> NDArray[np.bool_]:
    """(N, M) bool: segment ``a[i]-b[i]`` properly crosses segment ``c[j]-d[j]``."""

    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    A, B = a[:, None], b[:, None]
    C, D = c[None], d[None]
    o1, o2 = orient(A, B, C), orient(A, B, D)
    o3, o4 = orient(C, D, A), orient(C, D, B)
    return (o1 * o2 < 0) & (o3 * o4 < 0)


def _segments_cross(a: F64, b: F64) -> bool:
    """Whether any two of the segments ``a[i] - b[i]`` cross at interior points."""
    d = b - a
    cr = d[:, None, 0] * d[None, :, 1] - d[:, None, 1] * d[None, :, 0]
    w = a[None] - a[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * d[None, :, 1] - w[..., 1] * d[None, :, 0]) / cr
        u = (w[..., 0] * d[:, None, 1] - w[..., 1] * d[:, None, 0]) / cr
    eps = 1e-6
    hit = (np.abs(cr) > 1e-12) & (t > eps) & (t < 1 - eps) & (u > eps) & (u < 1 - eps)
    return bool(hit.any())


def polygon_self_intersects(ring: F64) -> bool:
    """Whether two non-adjacent edges of a closed polygon cross (or it repeats a point)."""
    n = len(ring)
    a, b = ring, np.roll(ring, -1, axis=0)
    hit = _cross_pairs(a, b, a, b)
    i = np.arange(n)
    adjacent = (np.abs(i[:, None] - i[None]) <= 1) | (np.abs(i[:, None] - i[None]) == n - 1)
    if (hit & ~adjacent).any():
        return True
    d = np.linalg.norm(a - b, axis=1)
    return bool((d < 1e-9).any())
