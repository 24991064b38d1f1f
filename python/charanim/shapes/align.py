"""The aligned shape T' (paper §6): the outline of D snapped to the character's silhouette.

Each layer's outline vertices are snapped (:func:`charanim.shapes.snap.snap_loop`) within
limits measured from its bones, smoothed, made a simple polygon again and cleaned for the
triangulator, and the layer is triangulated again inside it (:func:`snap_shape`); where that
cannot be done, D's mesh is kept and moved by ARAP with the snapped vertices as further
handles, or by a harmonic spread of their offsets where ARAP folds. The outline geometry
that keeps a snapped loop simple (edges that cross, found by a sweep over their boxes) and
:func:`outline_on_silhouette` (which vertices of T' found the edge) are here too."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
from numpy.typing import NDArray

from charanim.deform import Deformer
from charanim.errors import CharanimError, GeometryError, InputError
from charanim.mesh import LayeredMesh
from charanim.shapes.arap import bone_handle_positions
from charanim.shapes.folds import flipped_triangles
from charanim.shapes.silhouette import rasterize_triangles
from charanim.shapes.snap import EdgeField, snap_loop
from charanim.shapes.templates import (
    Template,
    figure_height,
    polygon_self_intersects,
    retriangulate,
    segment_distance,
)
from charanim.skeleton import BONES, INDEX

__all__ = ["outline_fits", "outline_on_silhouette", "snap_shape"]


F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


_PARENT_IDX = np.array([INDEX[p] for p, _ in BONES])
_CHILD_IDX = np.array([INDEX[c] for _, c in BONES])


def _evidence_maps(
    vertices: F64,
    mesh_triangles: I64,
    triangle_layer: I64,
    n_layers: int,
    shape: tuple[int, int],
    beyond: bool,
) -> tuple[list[NDArray[np.bool_]], list[NDArray[np.bool_] | None]]:
    """Per layer, where its outline has no silhouette evidence, and where the other layers
    lie.

    The first is the coverage of all the layers, eroded by 2 px: an outline vertex inside
    it lies over another layer or over another part of its own layer (an arm hanging over
    the trunk in the ``front`` template); a vertex on the figure's outer edge is never 2 px
    inside it. The second, with ``beyond`` and several layers, is the coverage of the
    *other* layers, eroded likewise: an edge that an outline's search reaches only through
    them is theirs (:func:`charanim.shapes.snap.snap_loop`'s ``through``); else None.
    """
    kernel = np.ones((5, 5), np.uint8)

    def eroded(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
        return np.asarray(cv2.erode(mask.astype(np.uint8), kernel) > 0)

    if not beyond or n_layers < 2:
        covered = eroded(rasterize_triangles(vertices, mesh_triangles, shape))
        return [covered] * n_layers, [None] * n_layers
    covers = [
        rasterize_triangles(vertices, mesh_triangles[triangle_layer == k], shape)
        for k in range(n_layers)
    ]
    covered = eroded(np.logical_or.reduce(covers))
    others = [
        eroded(np.logical_or.reduce([c for j, c in enumerate(covers) if j != k]))
        for k in range(n_layers)
    ]
    return [covered] * n_layers, list(others)


def _targets(
    template: Template, fitted: F64, joints: F64, field: EdgeField, snake: bool
) -> tuple[list[F64], list[NDArray[np.bool_]]]:
    """Per layer, the snapped outline positions of D and which vertices found an edge.

    Search limits: inwards 0.8 of the distance to the layer's nearest bone (the outline
    never crosses a bone), outwards 1.25 of it plus 3 % of the figure height.
    """
    mesh = template.mesh
    shape = field.silhouette.shape
    n_layers = mesh.n_layers
    # Half and side templates: a trunk edge found beyond the arm hanging beside it is the
    # arm's. The layered front template gives a limb a layer only where it lies *over* the
    # trunk, whose edge under it is unseen either way; reaching out to the limb's edge there
    # completes more of the trunk under it, which the part labels measure better (0.945
    # against 0.942, docs/fidelity.md).
    others, beyond = _evidence_maps(
        fitted, mesh.triangles, mesh.triangle_layer, n_layers, shape, template.name != "front"
    )
    h = figure_height(joints)
    targets, valids = [], []
    for k, loop in enumerate(template.outline):
        p = fitted[loop]
        bones = np.array(template.layer_bone_ids[k])
        d = segment_distance(p, joints[_PARENT_IDX[bones]], joints[_CHILD_IDX[bones]])
        # The outline must not cross a bone nor pass over any of the layer's points (joints,
        # bone vertices, the stitch points of other layers).
        pts = fitted[template.point_vertex[k]] if template.point_vertex else fitted[:0]
        if len(pts):
            d = np.hstack([d, np.linalg.norm(p[:, None] - pts[None], axis=2)])
        near = d.min(axis=1)
        inward = 0.8 * near
        outward = 1.25 * near + 0.03 * h
        xy = np.round(p).astype(np.int64)
        inside = (xy[:, 0] >= 0) & (xy[:, 0] < shape[1]) & (xy[:, 1] >= 0) & (xy[:, 1] < shape[0])
        blocked = np.zeros(len(p), dtype=bool)
        blocked[inside] = others[k][xy[inside, 1], xy[inside, 0]]
        t, v = snap_loop(p, field, inward, outward, blocked=blocked, through=beyond[k], snake=snake)
        targets.append(t)
        valids.append(v)
    return targets, valids


def snap_shape(
    template: Template,
    fitted: F64,
    joints: F64,
    silhouette: NDArray[np.float32] | EdgeField,
    *,
    snake: bool = True,
) -> tuple[Template, bool]:
    """Snap the outline of D to the silhouette: the aligned shape T' (paper §6).

    Each layer's outline vertices move to the silhouette's edge where they find it
    (:func:`charanim.shapes.snap.snap_loop`) and keep D's position elsewhere; the layer is
    then triangulated again inside its snapped outline, with its joints, bone vertices and
    stitch points where D has them (:func:`charanim.shapes.templates.retriangulate`), so
    T' has no folded triangle however far a limb had to shrink. Where a snapped outline
    is not a simple polygon, D's mesh is kept and its snapped outline vertices become
    ARAP handles instead (the ones that would fold a triangle are let go).

    Parameters
    ----------
    template : Template
        T.
    fitted : (V, 2) float array
        D, on T's vertices.
    joints : (16, 2) float array
        The joints D was fitted to.
    silhouette : (H, W) float32 array or EdgeField
        An :class:`~charanim.shapes.snap.EdgeField` of the silhouette is reused by every
        pass that snaps to it.
    snake : bool
        Refine the snapping with an active contour.

    Returns
    -------
    aligned : Template
        T' (its mesh's vertices are T'; joint vertices exactly at ``joints``).
    retriangulated : bool
        ``False`` when the fallback kept D's mesh.

    Raises
    ------
    GeometryError
        D folds triangles and neither way of snapping unfolds them (the joints cannot be
        fitted by this template).
    """
    field = silhouette if isinstance(silhouette, EdgeField) else EdgeField(silhouette)
    targets, valids = _targets(template, fitted, joints, field, snake)
    outlines = []
    for k, (t, v, loop) in enumerate(zip(targets, valids, template.outline, strict=True)):
        ring = _clean_polygon(_untangle(_smooth_loop(t, v), fitted[loop], v))
        if not outline_fits(template, fitted, k, ring):
            ring = _clean_polygon(fitted[loop])  # this layer keeps D's outline
        outlines.append(ring)
    try:
        aligned = retriangulate(template, fitted, outlines)
        if flipped_triangles(aligned.mesh.vertices, aligned.mesh.triangles).size == 0:
            return aligned, True
    except (GeometryError, InputError):
        pass
    rest, _ = _snap_by_handles(template, fitted, joints, targets, valids)
    mesh = template.mesh
    bad = flipped_triangles(rest, mesh.triangles)
    if bad.size:
        # D itself folds (no template fitted these joints cleanly) and snapping could not
        # unfold it: refuse with the layers at fault rather than build a folded mesh.
        names = sorted({mesh.layer_names[k] for k in mesh.triangle_layer[bad]})
        raise GeometryError(
            f"template {template.name!r}: fitted to the joints, {bad.size} triangles fold "
            f"over (layers {', '.join(map(repr, names))}); check the joints of those parts "
            "(two bones of one layer crossing, or a joint far from its place)"
        )
    moved = LayeredMesh(rest, mesh.triangles, mesh.triangle_layer, layer_names=mesh.layer_names)
    return replace(template, mesh=moved, skeleton=rest[template.joint_vertex]), False


def outline_fits(template: Template, vertices: F64, layer: int, ring: F64) -> bool:
    """Whether ``ring`` can outline ``layer``: simple, holding all the layer's points, crossed
    by none of its bones (the checks of :func:`charanim.shapes.templates.retriangulate`)."""
    from charanim.shapes.templates import _cross_pairs, _inside

    if len(ring) < 3 or polygon_self_intersects(ring):
        return False
    pts = vertices[template.point_vertex[layer]]
    if not _inside(ring, pts).all():
        return False
    segs = np.asarray(template.layer_inputs[layer].segments, dtype=np.int64).reshape(-1, 2)
    edges = _cross_pairs(pts[segs[:, 0]], pts[segs[:, 1]], ring, np.roll(ring, -1, axis=0))
    return not edges.any()


def _smooth_loop(points: F64, valid: NDArray[np.bool_]) -> F64:
    """A [1, 2, 1] / 4 pass over the snapped vertices (it takes out one-pixel zig-zags)."""
    avg = 0.25 * (np.roll(points, 1, axis=0) + 2 * points + np.roll(points, -1, axis=0))
    both = valid & np.roll(valid, 1) & np.roll(valid, -1)
    return np.where(both[:, None], avg, points)


def _clean_polygon(ring: F64, eps: float = 0.75, min_angle_deg: float = 15.0) -> F64:
    """Simplify a loop for the triangulator: no nearly collinear points, no sharp spikes.

    Sharp input corners make quality refinement cascade, so corners under
    ``min_angle_deg`` are cut off, a few rounds; the result stays simple or the input is
    returned.
    """
    simple = cv2.approxPolyDP(ring.astype(np.float32).reshape(-1, 1, 2), eps, True)
    poly = simple[:, 0].astype(np.float64)
    for _ in range(8):
        if len(poly) <= 4:
            break
        a, b = np.roll(poly, 1, axis=0) - poly, np.roll(poly, -1, axis=0) - poly
        cos = (a * b).sum(axis=1) / np.maximum(
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-12
        )
        sharp = cos > np.cos(np.radians(min_angle_deg))
        if not sharp.any():
            break
        # Drop every other sharp corner at most, so neighbours are re-examined.
        drop = sharp & ~np.roll(sharp, 1)
        poly = poly[~drop]
    return ring if len(poly) < 3 or polygon_self_intersects(poly) else poly


def _crossing_edges(ring: F64) -> NDArray[np.int64]:
    """Indices ``i`` of edges ``ring[i] - ring[i + 1]`` that cross a non-adjacent edge."""
    n = len(ring)
    b = np.roll(ring, -1, axis=0)
    i, j = _overlapping_boxes(ring, b)
    gap = np.abs(i - j)
    keep = (gap > 1) & (gap != n - 1)
    i, j = i[keep], j[keep]
    hit = _proper_crossings(ring[i], b[i], ring[j], b[j])
    return np.unique(np.concatenate([i[hit], j[hit]]))


def _proper_crossings(a: F64, b: F64, c: F64, d: F64) -> NDArray[np.bool_]:
    """(K,) bool: segment ``a[k]-b[k]`` properly crosses ``c[k]-d[k]``; the same test, to
    the bit, as :func:`charanim.shapes.templates._cross_pairs` on those pairs."""

    def orient(p: F64, q: F64, r: F64) -> F64:
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])

    o1, o2 = orient(a, b, c), orient(a, b, d)
    o3, o4 = orient(c, d, a), orient(c, d, b)
    return (o1 * o2 < 0) & (o3 * o4 < 0)


def _overlapping_boxes(a: F64, b: F64) -> tuple[I64, I64]:
    """Pairs ``i < j`` of segments ``a - b`` whose bounding boxes overlap (closed boxes):
    every pair that can cross. A sweep along the axis where fewer boxes overlap: the
    segments sorted by their low end, each paired with those that start within it."""
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    best = None
    for axis in (0, 1):
        order = np.argsort(lo[:, axis], kind="stable")
        starts = lo[order, axis]
        stop = np.searchsorted(starts, hi[order, axis], side="right")
        counts = np.maximum(stop - np.arange(1, len(a) + 1), 0)
        if best is None or counts.sum() < best[2].sum():
            best = (axis, order, counts)
    assert best is not None
    _, order, counts = best
    total = int(counts.sum())
    first = np.repeat(np.arange(len(a)), counts)
    # Partner positions first + 1, first + 2, ... for each run.
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    i, j = order[first], order[first + 1 + offsets]
    other = (lo[i] <= hi[j]).all(axis=1) & (lo[j] <= hi[i]).all(axis=1)
    i, j = i[other], j[other]
    return np.minimum(i, j), np.maximum(i, j)


def _untangle(snapped: F64, original: F64, valid: NDArray[np.bool_], rounds: int = 8) -> F64:
    """The snapped loop made simple again.

    Where the normals of a rounded end converge, snapped neighbours overtake each other;
    where two stretches of outline snapped onto the same edge (a narrow gap), the loop
    crosses itself. First the vertices of crossing edges are dropped (a few rounds, the
    rest of the loop still outlines the part); if that does not do, they and their
    neighbours go back to D's position (no evidence there), wider each round.
    """
    keep = np.ones(len(snapped), dtype=bool)
    for _ in range(rounds):
        ring = snapped[keep]
        bad = _crossing_edges(ring)
        if bad.size == 0:
            return ring
        idx = np.flatnonzero(keep)
        drop = np.concatenate([idx[bad], idx[(bad + 1) % len(idx)]])
        keep[drop] = False
        if keep.sum() < 3:
            break
    use = valid.copy()
    n = len(original)
    for r in range(rounds):
        ring = np.where(use[:, None], snapped, original)
        bad = _crossing_edges(ring)
        if bad.size == 0:
            return ring
        k = 2 + r
        spread = (bad[:, None] + np.arange(-k, k + 2)[None]) % n
        use[spread.ravel()] = False
    return np.where(use[:, None], snapped, original)


def outline_on_silhouette(
    vertices: F64,
    outline: tuple[I64, ...],
    silhouette: NDArray[np.float32] | EdgeField,
    tol: float = 1.0,
) -> tuple[NDArray[np.bool_], ...]:
    """Per layer, which outline vertices lie on the silhouette's edge (within ``tol`` px)."""
    field = silhouette if isinstance(silhouette, EdgeField) else EdgeField(silhouette)
    dist = field.edge_distance
    hgt, wid = dist.shape
    out = []
    for loop in outline:
        ij = np.round(vertices[loop]).astype(np.int64)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < wid) & (ij[:, 1] >= 0) & (ij[:, 1] < hgt)
        on = np.zeros(len(loop), dtype=bool)
        on[ok] = dist[ij[ok, 1], ij[ok, 0]] <= tol + 0.5
        out.append(on)
    return tuple(out)


def _snap_by_handles(
    template: Template,
    fitted: F64,
    joints: F64,
    targets: list[F64],
    valids: list[NDArray[np.bool_]],
    rounds: int = 10,
) -> tuple[F64, tuple[NDArray[np.bool_], ...]]:
    """Fallback T': D's own mesh, the snapped outline vertices as extra ARAP handles.

    Joint and bone vertices stay where the fit put them; outline vertices with evidence
    move to their snapped position and become handles too; everything else follows by ARAP
    from T, or, where that folds triangles, by spreading the offsets harmonically over D.
    Outline handles of triangles that would still fold are let go, a few rounds.

    Parameters
    ----------
    template : Template
    fitted : (V, 2) float array
        D.
    joints : (16, 2) float array
    targets, valids : lists of (N_l, 2) float and (N_l,) bool arrays
        Per layer, the snapped outline positions and which have evidence.

    Returns
    -------
    rest : (V, 2) float array
        T' on D's mesh.
    snapped : tuple of (N_l,) bool arrays
        Per layer, the outline vertices that are snapped handles in T'.
    """
    mesh = template.mesh
    base = template.handle_indices
    q0 = bone_handle_positions(joints, template.bone_vertex_bone, template.bone_vertex_t)
    loops = np.concatenate(template.outline)
    tpos = np.concatenate(targets)
    use = np.concatenate(valids)
    # A vertex on several layers' outlines (none by construction) is snapped once.
    _, first = np.unique(loops, return_index=True)
    once = np.zeros(len(loops), dtype=bool)
    once[first] = True
    use &= once & ~np.isin(loops, base)
    rest = fitted
    tri = mesh.triangles
    for grow in range(1, rounds + 1):
        if not use.any():
            rest = fitted
            break
        handles = np.concatenate([base, loops[use]])
        q = np.vstack([q0, tpos[use]])
        try:
            deformer = Deformer(mesh.vertices, tri, handles)
        except CharanimError:
            rest, use[:] = fitted, False
            break
        # ARAP from T first. Where a limb is much thinner than the template ARAP, which
        # keeps triangle sizes, folds the compressed triangles; the fallback spreads the
        # snapping offsets harmonically over D instead (a convex combination of the
        # neighbours' offsets, so a squeezed limb stays unfolded).
        rest = deformer.solve(q)
        bad = flipped_triangles(rest, tri, mesh.vertices)
        if bad.size:
            harm = _harmonic(fitted, tri, handles, q)
            bad_h = flipped_triangles(harm, tri, mesh.vertices)
            if bad_h.size < bad.size:
                rest, bad = harm, bad_h
        if bad.size == 0:
            break
        # Let go of the outline handles of folded triangles, then ever wider around them.
        around = np.unique(tri[bad])
        for _ in range(max(0, grow - 3)):
            around = np.unique(tri[np.isin(tri, around).any(axis=1)])
        use &= ~np.isin(loops, around)
    else:
        rest, use[:] = fitted, False
    if flipped_triangles(rest, tri).size:
        rest, use[:] = fitted, False
    out, start = [], 0
    for loop in template.outline:
        out.append(use[start : start + len(loop)].copy())
        start += len(loop)
    return rest, tuple(out)


def _harmonic(base: F64, triangles: I64, handles: I64, positions: F64) -> F64:
    """``base`` moved by the handles' offsets spread with the graph Laplacian (harmonic)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import spsolve

    n = len(base)
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    i = np.concatenate([e[:, 0], e[:, 1]])
    j = np.concatenate([e[:, 1], e[:, 0]])
    adj = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
    deg = np.asarray(adj.sum(axis=1)).ravel()
    lap = (coo_matrix((deg, (np.arange(n), np.arange(n))), shape=(n, n)) - adj).tocsr()
    fixed = np.zeros(n, dtype=bool)
    fixed[handles] = True
    free = np.flatnonzero(~fixed & (deg > 0))
    offset = np.zeros((n, 2))
    offset[handles] = positions - base[handles]
    if free.size:
        rhs = -(lap[free][:, handles] @ offset[handles])
        sol = spsolve(lap[free][:, free].tocsc(), rhs)
        offset[free] = np.asarray(sol).reshape(-1, 2)
    return base + offset
