"""Fitting a shape template to a picture: T -> D -> T' -> T_o (paper §6).

1. The template T for the view (:func:`charanim.shapes.select.select_template`) is built
   on the start pose projected by the fitted camera, P X_o: it has the picture's view and
   the clip's proportions (:func:`charanim.shapes.templates.build_template`).
2. One ARAP step T -> I -> F -> D fits it to the user's joints, the joint vertices and the
   extra bone vertices being the handles (:func:`fit_template`).
3. The outline of D is snapped to the character's silhouette (:mod:`charanim.shapes.snap`)
   and the interior re-solved with the snapped outline vertices as further handles: the
   aligned shape T' (:func:`snap_shape`).
4. A last ARAP step T' -> I -> F -> T_o maps the picture's pose onto the projected start
   pose P X_o (:func:`start_shape`).

:func:`fit_shape` runs all of it and returns a :class:`FittedShape`, everything a
:class:`charanim.character.Character` needs from this stage.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.deform import Deformer, check_rest_triangles
from charanim.errors import CharanimError, GeometryError, InputError, NumericalError
from charanim.mesh import LayeredMesh
from charanim.shapes.foldfree import folded, untangle_region
from charanim.shapes.limbs import LIMB_LAYER_MODES, front_layers
from charanim.shapes.select import select_template
from charanim.shapes.silhouette import (
    clean_silhouette,
    grabcut_silhouette,
    rasterize_triangles,
    silhouette_source,
)
from charanim.shapes.snap import EdgeField, snap_loop
from charanim.shapes.templates import (
    Template,
    build_template,
    figure_height,
    layer_bones,
    part_radii,
    polygon_self_intersects,
    retriangulate,
    segment_distance,
    spread_limbs,
    uncross_bones,
)
from charanim.skeleton import BONES, INDEX, JOINTS

__all__ = [
    "FittedShape",
    "bone_handle_positions",
    "fit_shape",
    "fit_template",
    "flipped_triangles",
    "held_bone_vertices",
    "inflation_weights",
    "measure_widths",
    "outline_on_silhouette",
    "snap_shape",
    "start_shape",
    "vertex_bone_weights",
]

if TYPE_CHECKING:
    from charanim.camera import CameraFit
    from charanim.joints import Joints2D

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

_PARENT_IDX = np.array([INDEX[p] for p, _ in BONES])
_CHILD_IDX = np.array([INDEX[c] for _, c in BONES])

#: The smallest picture side a shape is fitted in, in pixels (a thinner picture has no room
#: for a figure, nor for GrabCut to sample a background).
MIN_PICTURE_SIDE = 16

#: Fraction of the skeleton (sampled along the bones) that must lie on the silhouette.
MIN_ON_SILHOUETTE = 0.5


@dataclass(frozen=True, eq=False)
class FittedShape:
    """A template fitted to a picture (paper §6): what a Character takes from this stage.

    Attributes
    ----------
    template : str
        ``"front"``, ``"half"`` or ``"side"``.
    foremost : str
        The character's side nearer the camera (``"l"`` or ``"r"``).
    view_angle_deg : float
        Angle between the body's facing direction and the camera, 0 to 180.
    rest_vertices : (V, 2) float array
        T', the aligned shape in picture pixels (also the texture coordinates).
    start_vertices : (V, 2) float array
        T_o, T' mapped by ARAP onto the projected start pose P X_o.
    triangles : (T, 3) int64 array
        Positive signed area in T' (and, in a clean fit, in T_o: see ``start_flipped``).
    triangle_layer : (T,) int64 array
        0 = foremost.
    layer_names : tuple of str
    joint_vertex : (16,) int64 array
        The vertex of each joint of :data:`charanim.skeleton.JOINTS`;
        ``rest_vertices[joint_vertex]`` are the (completed) user joints.
    bone_vertex, bone_vertex_bone : (K,) int64 arrays
        Extra handle vertices along bones and their bone (index into BONES).
    bone_vertex_t : (K,) float array
        Position along the bone, 0 at the parent joint, 1 at the child.
    vertex_bone_weights : (V, 15) float array
        Rows sum to 1; vertices near a joint blend the bones meeting there (paper §7).
    inflation : (V,) float array
        The inflation alpha of §7 in pixels: 0 on a layer's outline, the limb's half-width
        at its bone (a round cross-section).
    outline : tuple of (N_l,) int64 arrays
        Per layer, its outline vertices in order.
    snapped : tuple of (N_l,) bool arrays
        Per layer, the outline vertices of T' on the silhouette's edge (the others kept
        the template's shape: no evidence there).
    stitch : tuple of (int, int, (M,) int64 array)
        ``(limb layer, body layer, shared vertices)`` per stitched limb.
    template_vertices : (V0, 2) float array
        T, the template as built (on the projected start pose, or see ``built_on``).
    fitted_vertices : (V0, 2) float array
        D, the template after the ARAP fit to the joints, before snapping.
    template_triangles, template_triangle_layer : (T0, 3), (T0,) int64 arrays
        The triangles of T and D (T' is triangulated again inside its snapped outline).
    silhouette : (H, W) float32 array
        The silhouette the outline was snapped to.
    silhouette_source : str
        ``"mask"``, ``"alpha"`` or ``"grabcut"``.
    joints : (16, 2) float array
        The joints used: the user's, missing ones filled from the re-projected start pose,
        and a joint beside which two bones of one layer cross moved off the other bone, by
        at most the thinnest limb's radius
        (:func:`charanim.shapes.templates.uncross_bones`).
    built_on : str
        The skeleton T was built on: ``"start_pose"`` (P X_o), or ``"joints"`` when that
        template crossed its bones or folded triangles in the fit.
    start_flipped : int
        Triangles of T_o with non-positive area (0 in a clean fit; reported, not raised).
    """

    template: str
    foremost: str
    view_angle_deg: float
    rest_vertices: F64
    start_vertices: F64
    triangles: I64
    triangle_layer: I64
    layer_names: tuple[str, ...]
    joint_vertex: I64
    bone_vertex: I64
    bone_vertex_bone: I64
    bone_vertex_t: F64
    vertex_bone_weights: F64
    inflation: F64
    outline: tuple[I64, ...]
    snapped: tuple[NDArray[np.bool_], ...]
    stitch: tuple[tuple[int, int, I64], ...]
    template_vertices: F64
    fitted_vertices: F64
    template_triangles: I64
    template_triangle_layer: I64
    silhouette: NDArray[np.float32]
    silhouette_source: str
    joints: F64
    built_on: str
    start_flipped: int

    @property
    def n_layers(self) -> int:
        """Number of layers."""
        return len(self.layer_names)

    @property
    def handle_indices(self) -> I64:
        """(16 + K,) int64 array: joint vertices, then bone vertices."""
        return np.concatenate([self.joint_vertex, self.bone_vertex]).astype(np.int64)


def signed_areas(vertices: F64, triangles: I64) -> F64:
    """(T,) float array: ``(b - a) x (c - a) / 2`` of every triangle."""
    p = vertices[triangles]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def flipped_triangles(vertices: F64, triangles: I64, rest: F64 | None = None) -> I64:
    """Indices of triangles whose signed area is not positive (folded over).

    Parameters
    ----------
    vertices : (V, 2) float array
    triangles : (T, 3) int array
    rest : (V, 2) float array, optional
        With it, a triangle also counts when it shrank below 1e-6 of its rest area.
    """
    a = signed_areas(vertices, triangles)
    bad = a <= 0.0
    if rest is not None:
        bad |= a <= 1e-6 * np.abs(signed_areas(rest, triangles))
    return np.flatnonzero(bad)


def bone_handle_positions(joints: F64, bone_vertex_bone: I64, bone_vertex_t: F64) -> F64:
    """Handle positions: the joints, then each bone vertex at its fraction along its bone.

    Parameters
    ----------
    joints : (16, D) float array
        2D joints, or 3D joints (then the points are along the 3D bones).
    bone_vertex_bone : (K,) int array
    bone_vertex_t : (K,) float array

    Returns
    -------
    (16 + K, D) float array
    """
    a = joints[_PARENT_IDX[bone_vertex_bone]]
    b = joints[_CHILD_IDX[bone_vertex_bone]]
    return np.vstack([joints, a + bone_vertex_t[:, None] * (b - a)])


def fit_template(template: Template, joints: F64) -> F64:
    """ARAP-fit a template to 2D joints: T -> I -> F -> D (paper §6, Fig. 4).

    Parameters
    ----------
    template : Template
    joints : (16, 2) float array
        Target joint positions (pixels, JOINTS order).

    Returns
    -------
    (V, 2) float array
        D; its joint vertices are exactly ``joints``, its bone vertices on the bones.
    """
    mesh = template.mesh
    deformer = Deformer(mesh.vertices, mesh.triangles, template.handle_indices)
    q = bone_handle_positions(joints, template.bone_vertex_bone, template.bone_vertex_t)
    return deformer.solve(q)


def _bones_mask(joints: F64, shape: tuple[int, int], thickness: int) -> NDArray[np.bool_]:
    img = np.zeros(shape, dtype=np.uint8)
    seg = np.stack([joints[_PARENT_IDX], joints[_CHILD_IDX]], axis=1)  # (15, 2, 2)
    cv2.polylines(img, np.round(seg * 16).astype(np.int32), False, 255, thickness, cv2.LINE_8, 4)
    return img > 0


def _other_layers(
    vertices: F64, mesh_triangles: I64, triangle_layer: I64, n_layers: int, shape: tuple[int, int]
) -> list[NDArray[np.bool_]]:
    """Per layer, where its outline has no silhouette evidence: the coverage of all the
    layers, eroded by 2 px. An outline vertex inside it lies over another layer or over
    another part of its own layer (an arm hanging over the trunk in the ``front``
    template); a vertex on the figure's outer edge is never 2 px inside it."""
    del triangle_layer
    cover = rasterize_triangles(vertices, mesh_triangles, shape)
    kernel = np.ones((5, 5), np.uint8)
    covered = cv2.erode(cover.astype(np.uint8), kernel) > 0
    return [covered] * n_layers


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
    others = _other_layers(fitted, mesh.triangles, mesh.triangle_layer, n_layers, shape)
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
        t, v = snap_loop(p, field, inward, outward, blocked=blocked, snake=snake)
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


def start_shape(
    rest_vertices: ArrayLike,
    triangles: ArrayLike,
    joint_vertex: ArrayLike,
    bone_vertex: ArrayLike,
    bone_vertex_bone: ArrayLike,
    bone_vertex_t: ArrayLike,
    P: ArrayLike,
    start_pose: ArrayLike,
) -> F64:
    """The final ARAP step T' -> I -> F -> T_o onto the projected start pose (paper §6).

    Parameters
    ----------
    rest_vertices : (V, 2) float array
        T'.
    triangles : (T, 3) int array
    joint_vertex : (16,) int array
    bone_vertex, bone_vertex_bone : (K,) int arrays
    bone_vertex_t : (K,) float array
    P : (3, 4) float array
        The fitted camera.
    start_pose : (16, 3) float array
        X_o, world units.

    Returns
    -------
    (V, 2) float array
        T_o: joint vertices at P X_i, bone vertices at the projection of the point at
        fraction t along their 3D bone. Where the ARAP solution turns triangles over
        against T' (a limb the start pose foreshortens far more than the picture, squeezed
        between its handles), the free vertices around those triangles are re-placed by
        :func:`charanim.shapes.foldfree.untangle_region`: T_o is the reference of every
        animation frame, and a fold in it would be drawn mirrored in all of them.
    """
    X = np.asarray(start_pose, dtype=np.float64)
    if X.shape != (len(JOINTS), 3):
        raise InputError(f"start_pose must have shape ({len(JOINTS)}, 3), got {X.shape}")
    Pm = np.asarray(P, dtype=np.float64)
    if Pm.shape != (3, 4):
        raise InputError(f"P must have shape (3, 4), got {Pm.shape}")
    bvb = np.asarray(bone_vertex_bone, dtype=np.int64)
    pts = bone_handle_positions(X, bvb, np.asarray(bone_vertex_t, dtype=np.float64))
    h = pts @ Pm[:, :3].T + Pm[:, 3]
    if (h[:, 2] <= 0).any():
        raise InputError("start_pose: a joint is behind the camera")
    q = h[:, :2] / h[:, 2:3]
    handles = np.concatenate([np.asarray(joint_vertex), np.asarray(bone_vertex)]).astype(np.int64)
    start = Deformer(rest_vertices, triangles, handles).solve(q)
    rest, tris = np.asarray(rest_vertices, dtype=np.float64), np.asarray(triangles, np.int64)
    n_folded = int(folded(start, rest, tris).sum())
    if n_folded:
        repaired = untangle_region(start, rest, tris, handles)
        if folded(repaired, rest, tris).sum() < n_folded:
            start = repaired
    return start


#: A triangle whose three corners are handles is shaped by the start pose alone; it counts as
#: collapsed there when its height is below this share of its longest edge (an angle < 0.06 deg).
COLLAPSED_HEIGHT = 1e-3


def held_bone_vertices(
    triangles: ArrayLike,
    joint_vertex: ArrayLike,
    bone_vertex: ArrayLike,
    bone_vertex_bone: ArrayLike,
    bone_vertex_t: ArrayLike,
    P: ArrayLike,
    start_pose: ArrayLike,
) -> NDArray[np.bool_]:
    """Which bone vertices stay handles of T_o: not those that the start pose flattens a
    triangle of handles with.

    A triangle whose three corners are joint or bone vertices has the shape that the
    projected start pose gives those handles, in T_o and in every animation frame. Where
    three of them lie on one straight 3D line, that shape has no area: a clip whose
    ``pelvis`` is the midpoint of its hips (every CMU clip, :mod:`charanim.motion.mapping`)
    puts the pelvis and the bone vertices of both pelvis-hip bones on the hips' line, so a
    triangle that a picture's V-shaped hips gave the mesh (pelvis, one vertex on each hip
    bone) is degenerate in T_o, and the deformer refuses that T_o as a rest shape. Such a
    triangle's bone vertices are released: the last ARAP step places them with the free
    vertices, and the animation does too.

    Parameters
    ----------
    triangles : (T, 3) int array
    joint_vertex : (16,) int array
    bone_vertex, bone_vertex_bone : (K,) int arrays
    bone_vertex_t : (K,) float array
    P : (3, 4) float array
        The fitted camera.
    start_pose : (16, 3) float array
        X_o, world units.

    Returns
    -------
    (K,) bool array
        False for a bone vertex on a triangle of handles whose projected height is below
        :data:`COLLAPSED_HEIGHT` of its longest edge (a triangle of three joints cannot be
        helped here: :func:`fit_shape` then raises).
    """
    tris = np.asarray(triangles, dtype=np.int64)
    jv = np.asarray(joint_vertex, dtype=np.int64)
    bv = np.asarray(bone_vertex, dtype=np.int64)
    handles = np.concatenate([jv, bv])
    n = int(max(tris.max(initial=-1), handles.max(initial=-1))) + 1
    pts = bone_handle_positions(
        np.asarray(start_pose, dtype=np.float64),
        np.asarray(bone_vertex_bone, dtype=np.int64),
        np.asarray(bone_vertex_t, dtype=np.float64),
    )
    Pm = np.asarray(P, dtype=np.float64)
    h = pts @ Pm[:, :3].T + Pm[:, 3]
    q = np.full((n, 2), np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        q[handles] = h[:, :2] / h[:, 2:3]
    is_handle = np.zeros(n, dtype=bool)
    is_handle[handles] = True
    held = np.ones(len(bv), dtype=bool)
    all_handles = tris[is_handle[tris].all(axis=1)]
    if len(all_handles) == 0:
        return held
    p = q[all_handles]  # (A, 3, 2)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    cross = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    longest2 = ((p - np.roll(p, -1, axis=1)) ** 2).sum(axis=2).max(axis=1)
    flat = ~(cross > COLLAPSED_HEIGHT * longest2)  # NaN (behind the camera) counts as flat
    held[np.isin(bv, all_handles[flat])] = False
    return held


def _check_start_shape(start: F64, triangles: I64) -> None:
    """Refuse, here in preparing, a T_o that the deformer would refuse as a rest shape."""
    try:
        check_rest_triangles(start, triangles)
    except GeometryError as exc:
        raise GeometryError(
            f"the start pose flattens the fitted mesh: {exc} (joints on one line of the "
            "projected start pose?)"
        ) from None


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


def _complete_joints(joints: Joints2D, fit: CameraFit) -> F64:
    """(16, 2) user joints, missing ones filled from the re-projected start pose."""
    arr = np.asarray(joints.to_array(JOINTS), dtype=np.float64)
    missing = ~np.isfinite(arr).all(axis=1)
    for i in np.flatnonzero(missing):
        name = JOINTS[i]
        if name not in fit.reprojected:
            raise InputError(f"joint {name!r} is missing and the camera fit has no re-projection")
        arr[i] = fit.reprojected[name]
    return arr


def _check_on_silhouette(joints: F64, sil: NDArray[np.float32], h: float) -> None:
    t = np.linspace(0.0, 1.0, 9)
    a, b = joints[_PARENT_IDX], joints[_CHILD_IDX]
    pts = (a[:, None] + t[None, :, None] * (b - a)[:, None]).reshape(-1, 2)
    hgt, wid = sil.shape
    ij = np.round(pts).astype(np.int64)
    ok = (ij[:, 0] >= 0) & (ij[:, 0] < wid) & (ij[:, 1] >= 0) & (ij[:, 1] < hgt)
    k = max(3, int(2 * round(0.03 * h) + 1))
    grown = cv2.dilate((sil > 0.5).astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    on = np.zeros(len(pts), dtype=bool)
    on[ok] = grown[ij[ok, 1], ij[ok, 0]]
    if on.mean() < MIN_ON_SILHOUETTE:
        raise InputError(
            f"the joints are far from the silhouette: only {100 * on.mean():.0f}% of the "
            f"skeleton lies on it (at least {100 * MIN_ON_SILHOUETTE:.0f}% expected); "
            "check that the joints and the mask belong to this picture"
        )


#: Which bones measure which part's width on the silhouette.
_WIDTH_BONES = {
    "upper_arm": ("l_elbow", "r_elbow"),
    "forearm": ("l_wrist", "r_wrist"),
    "thigh": ("l_knee", "r_knee"),
    "shin": ("l_ankle", "r_ankle"),
    "neck": ("head",),
    "torso": ("spine", "neck"),
}


def measure_widths(
    silhouette: NDArray[np.float32], joints: F64, apart: tuple[str, ...] = ()
) -> dict[str, float]:
    """Part radii measured on the silhouette, as fractions of the figure height.

    The half-width of a part is the median distance to the silhouette's edge along the
    middle half of its bones (the distance transform of the silhouette); the template's
    proportions then follow the character (a child's drawing's thin stick arms or round
    belly). Each is kept within 0.3 to 3 times the default of :data:`PART_RADIUS`.

    Parameters
    ----------
    silhouette : (H, W) float32 array
    joints : (16, 2) float array
    apart : tuple of str
        Arms with a layer of their own (``"l_arm"``, ``"r_arm"``,
        :func:`charanim.shapes.limbs.front_layers`): the trunk is measured on the
        silhouette less their capsules, so an arm pressed against the trunk does not widen
        it (the trunk's outline under the arm then follows the arm's inner edge).

    Returns
    -------
    dict of str to float
    """
    from scipy import ndimage

    from charanim.shapes.templates import PART_RADIUS

    fg = silhouette > 0.5
    edt = ndimage.distance_transform_edt(fg)
    h = figure_height(joints)
    hgt, wid = fg.shape
    t = np.linspace(0.25, 0.75, 11)

    def sample(pts: F64) -> F64:
        ij = np.round(pts).astype(np.int64)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < wid) & (ij[:, 1] >= 0) & (ij[:, 1] < hgt)
        out = np.zeros(len(pts))
        out[ok] = edt[ij[ok, 1], ij[ok, 0]]
        return out

    out: dict[str, float] = {}
    for part, children in _WIDTH_BONES.items():
        bones = [b for b, (_, c) in enumerate(BONES) if c in children]
        a, b = joints[_PARENT_IDX[bones]], joints[_CHILD_IDX[bones]]
        pts = (a[:, None] + t[None, :, None] * (b - a)[:, None]).reshape(-1, 2)
        r = float(np.median(sample(pts))) / h
        out[part] = float(np.clip(r, 0.3 * PART_RADIUS[part], 3.0 * PART_RADIUS[part]))
    head = float(sample(joints[[INDEX["head"]]])[0]) / h
    out["head"] = float(np.clip(head, 0.3 * PART_RADIUS["head"], 3.0 * PART_RADIUS["head"]))
    out["hand"] = out["forearm"] * PART_RADIUS["hand"] / PART_RADIUS["forearm"]
    out["foot"] = out["shin"] * PART_RADIUS["foot"] / PART_RADIUS["shin"]
    arms = [k for k in "lr" if f"{k}_arm" in apart]
    if arms:
        cover = np.zeros(fg.shape, dtype=np.uint8)
        for k in arms:
            for (p, c), part in (
                ((f"{k}_shoulder", f"{k}_elbow"), "upper_arm"),
                ((f"{k}_elbow", f"{k}_wrist"), "forearm"),
            ):
                a16 = np.round(joints[INDEX[p]] * 16).astype(np.int64)
                c16 = np.round(joints[INDEX[c]] * 16).astype(np.int64)
                thick = max(1, round(2 * out[part] * h))
                cv2.line(cover, tuple(map(int, a16)), tuple(map(int, c16)), 1, thick, cv2.LINE_8, 4)
        edt_trunk = ndimage.distance_transform_edt(fg & (cover == 0))
        bones = [b for b, (_, c) in enumerate(BONES) if c in _WIDTH_BONES["torso"]]
        a, b = joints[_PARENT_IDX[bones]], joints[_CHILD_IDX[bones]]
        pts = (a[:, None] + t[None, :, None] * (b - a)[:, None]).reshape(-1, 2)
        ij = np.round(pts).astype(np.int64)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < wid) & (ij[:, 1] >= 0) & (ij[:, 1] < hgt)
        ij = ij[ok]
        d = edt_trunk[ij[:, 1], ij[:, 0]]
        if (d > 0).any():
            r = float(np.median(d[d > 0])) / h
            lo, hi = 0.3 * PART_RADIUS["torso"], 3.0 * PART_RADIUS["torso"]
            out["torso"] = float(np.clip(r, lo, hi))
    return out


def unfold(vertices: F64, triangles: I64, handles: I64, rest: F64, rounds: int = 40) -> F64:
    """Folded triangles untangled by local Laplacian smoothing, the handles fixed.

    The free vertices of folded triangles (and, every few rounds, their neighbours too)
    move to the mean of their neighbours, a few Jacobi sweeps per round, until no triangle
    folds or the rounds are spent; the rest of the mesh does not move.

    Parameters
    ----------
    vertices : (V, 2) float array
    triangles : (T, 3) int array
    handles : (H,) int array
        Vertices that stay.
    rest : (V, 2) float array
        The rest positions (see :func:`flipped_triangles`).
    rounds : int

    Returns
    -------
    (V, 2) float array
        ``vertices`` itself when nothing folds.
    """
    from scipy.sparse import coo_matrix

    bad = flipped_triangles(vertices, triangles, rest)
    if bad.size == 0:
        return vertices
    n = len(vertices)
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    i = np.concatenate([e[:, 0], e[:, 1]])
    j = np.concatenate([e[:, 1], e[:, 0]])
    adj = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
    deg = np.maximum(np.asarray(adj.sum(axis=1)).ravel(), 1.0)
    fixed = np.zeros(n, dtype=bool)
    fixed[handles] = True
    v = vertices.copy()
    region = np.zeros(n, dtype=bool)
    for r in range(rounds):
        region[triangles[bad].ravel()] = True
        if r % 4 == 3:
            region |= (adj @ region.astype(np.float64)) > 0
        move = region & ~fixed
        for _ in range(5):
            mean = (adj @ v) / deg[:, None]
            v[move] = mean[move]
        bad = flipped_triangles(v, triangles, rest)
        if bad.size == 0:
            break
    return v


#: The toe tip's distance in front of the ankle, as a fraction of the leg (hip to ankle):
#: a foot is ~0.15 of the stature and the leg ~0.47, the ankle a quarter of the way from
#: the heel.
TOE_REACH = 0.24


def toe_offsets(fit: CameraFit, start_pose: ArrayLike) -> dict[str, F64]:
    """Where each toe tip lies from its ankle in the picture, pixels: ``{"l_ankle": (2,),
    "r_ankle": (2,)}`` (see ``toes`` of :func:`~charanim.shapes.templates.build_template`).

    The skeleton has no toes: the foot is taken to point straight forward from the ankle,
    along ``(left hip - right hip) x (neck - pelvis)`` of the 3D start pose, :data:`TOE_REACH`
    of the leg long, and both ends are projected with the fitted camera.
    """
    X = np.asarray(start_pose, dtype=np.float64)
    j = {n: X[INDEX[n]] for n in ("l_hip", "r_hip", "neck", "pelvis")}
    forward = np.cross(j["l_hip"] - j["r_hip"], j["neck"] - j["pelvis"])
    forward = forward / max(float(np.linalg.norm(forward)), 1e-12)
    out = {}
    for side in ("l", "r"):
        hip, knee, ankle = (X[INDEX[f"{side}_{n}"]] for n in ("hip", "knee", "ankle"))
        leg = float(np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee))
        ends = fit.project(np.stack([ankle, ankle + TOE_REACH * leg * forward]))
        out[f"{side}_ankle"] = ends[1] - ends[0]
    return out


#: A toe is kept where at least this share of its foot's axis lies on the silhouette.
TOE_SUPPORT = 0.7


def supported_toes(toes: dict[str, F64], joints: F64, silhouette: ArrayLike) -> dict[str, F64]:
    """The toes of :func:`toe_offsets` that the silhouette bears out.

    A foot's axis from a quarter to two thirds of the way to the toe tip (16 samples; the
    tip itself lies lower than the ankle and may miss) must lie on the silhouette (> 0.5)
    for at least :data:`TOE_SUPPORT` of its samples, else the toe is left out and that foot
    is the plain disc beyond the ankle (a raised or turned foot, a wrong start pose).
    """
    sil = np.asarray(silhouette)
    h, w = sil.shape[:2]
    out = {}
    for name, offset in toes.items():
        pts = joints[INDEX[name]] + np.linspace(0.25, 2 / 3, 16)[:, None] * offset
        xy = np.round(pts).astype(np.int64)
        ok = (xy[:, 0] >= 0) & (xy[:, 0] < w) & (xy[:, 1] >= 0) & (xy[:, 1] < h)
        on = np.zeros(len(pts), dtype=bool)
        on[ok] = sil[xy[ok, 1], xy[ok, 0]] > 0.5
        if on.mean() >= TOE_SUPPORT:
            out[name] = offset
    return out


def _build_and_fit(
    choice, candidates, joints, widths=None, toes=None, layers=None
) -> tuple[Template, F64, str]:
    """The first candidate skeleton whose template fits the joints without folding."""
    best = None
    last_error: Exception | None = None
    if choice.template == "front":
        # The generic front template has its limbs apart (paper Fig. 3a): built on the
        # candidate with the arms and legs spread, the outline runs between arm and trunk
        # and the ARAP fit moves the arms back onto the joints (no web under the arms).
        # A limb with a layer of its own stays: nothing of its layer lies by the trunk.
        keep = tuple(n for n in (layers or ()) if n != "body")
        spread = [
            (f"{label}_spread", spread_limbs(sk, widths, keep=keep)) for label, sk in candidates
        ]
        candidates = spread + list(candidates)
    for label, skeleton in candidates:
        try:
            tmpl = build_template(
                choice.template,
                skeleton,
                foremost=choice.foremost,
                widths=widths,
                toes=toes,
                layers=layers,
            )
            fitted = fit_template(tmpl, joints)
        except (GeometryError, NumericalError) as exc:
            last_error = exc
            continue
        n_bad = flipped_triangles(fitted, tmpl.mesh.triangles, tmpl.mesh.vertices).size
        if n_bad:
            # Closing the armpit of a spread arm can fold a few triangles there; smoothing
            # them out is kept where it folds fewer.
            smooth = unfold(fitted, tmpl.mesh.triangles, tmpl.handle_indices, tmpl.mesh.vertices)
            n_smooth = flipped_triangles(smooth, tmpl.mesh.triangles, tmpl.mesh.vertices).size
            if n_smooth < n_bad:
                fitted, n_bad = smooth, n_smooth
        if n_bad == 0:
            return tmpl, fitted, label
        if best is None or n_bad < best[0]:
            best = (n_bad, tmpl, fitted, label)
    if best is None:
        raise GeometryError(f"no {choice.template!r} template fits these joints: {last_error}")
    return best[1], best[2], best[3]


def fit_shape(
    picture: ArrayLike,
    joints: Joints2D,
    fit: CameraFit,
    start_pose: ArrayLike,
    *,
    mask: ArrayLike | None = None,
    template: str | None = None,
    snake: bool = True,
    passes: int = 3,
    limb_layers: str = "auto",
) -> FittedShape:
    """Fit a shape template to a picture (paper §6): T -> D -> T' -> T_o.

    Parameters
    ----------
    picture : (H, W, 3) or (H, W, 4) uint8 array
    joints : Joints2D
        The user's joints; missing ones are taken from ``fit.reprojected``.
    fit : CameraFit
        The camera fit (``R``, ``C``, ``P``, ``reprojected``).
    start_pose : (16, 3) float array
        X_o, the clip frame ``fit.start_frame``.
    mask : (H, W) array, optional
        The character's silhouette (bool, 0-1 float or 0-255 integers). Without it the
        picture's alpha is used when it is not all opaque, else GrabCut seeded by D.
    template : {"front", "half", "side"}, optional
        Override the template chosen from the camera.
    snake : bool
        Refine the snapping with an active contour.
    passes : int
        Snapping passes (each starts from the previous T').
    limb_layers : {"auto", "none", "all"}
        ``front`` only: which arms and legs get a layer of their own over the body
        (:func:`charanim.shapes.limbs.front_layers`): those that overlap the rest of the
        figure in the picture (``"auto"``), none (the paper's one layer) or all.

    Returns
    -------
    FittedShape

    Raises
    ------
    ImageError
        A mask of the wrong size, or an empty one.
    InputError
        Joints far from the silhouette (less than half the skeleton on it), a picture or
        pose of the wrong shape, a picture under :data:`MIN_PICTURE_SIDE` pixels a side.
    GeometryError
        No template can be built and fitted for these joints, or the fit folds triangles
        that snapping cannot unfold.
    """
    pic = np.asarray(picture)
    if pic.dtype != np.uint8 or pic.ndim != 3 or pic.shape[2] not in (3, 4):
        raise InputError(f"picture must be an (H, W, 3|4) uint8 array, got {pic.dtype} {pic.shape}")
    X = np.asarray(start_pose, dtype=np.float64)
    if X.shape != (len(JOINTS), 3) or not np.isfinite(X).all():
        raise InputError(f"start_pose must be a finite ({len(JOINTS)}, 3) array, got {X.shape}")
    hgt, wid = pic.shape[:2]
    if min(hgt, wid) < MIN_PICTURE_SIDE:
        raise InputError(
            f"the picture is {wid}x{hgt} pixels: too small to fit a character's shape to (at "
            f"least {MIN_PICTURE_SIDE} pixels a side)"
        )
    source, sil = silhouette_source(pic, None if mask is None else np.asarray(mask))
    j2 = _complete_joints(joints, fit)
    h = figure_height(j2)
    if sil is not None:
        _check_on_silhouette(j2, sil, h)
    if limb_layers not in LIMB_LAYER_MODES:
        raise InputError(
            f"limb_layers must be one of {', '.join(LIMB_LAYER_MODES)}, got {limb_layers!r}"
        )
    choice = select_template(fit.R, fit.C, X, template=template)
    widths = None if sil is None else measure_widths(sil, j2)
    radii = part_radii(j2, widths)
    depth = (X - np.asarray(fit.C, dtype=np.float64)) @ np.asarray(fit.R, dtype=np.float64)[2]

    def choose_layers(sil_now, radii_now) -> tuple[str, ...] | None:
        if choice.template != "front":
            return None
        return front_layers(j2, radii_now, silhouette=sil_now, depth=depth, mode=limb_layers)

    layers = choose_layers(sil, radii)
    if sil is not None and layers is not None and len(layers) > 1:
        widths = measure_widths(sil, j2, layers)
        radii = part_radii(j2, widths)
    # Two bones of one layer crossing beside a joint (a side view's near thigh over the
    # pelvis) would fold any mesh fitted to them: that joint moves off the other bone.
    r_min = min(radii["forearm"], radii["upper_arm"], radii["shin"], radii["thigh"])
    j2 = uncross_bones(j2, layer_bones(choice.template, choice.foremost, layers), r_min)
    candidates = [("start_pose", fit.project(X)), ("joints", j2)]
    # From the side or half-profile the feet point forward, away from the shins' line.
    # (Where the silhouette has them: without one yet, after the segmentation.)
    toes = toe_offsets(fit, X) if choice.template != "front" else None
    if toes is not None and sil is not None:
        toes = supported_toes(toes, j2, sil)
    tmpl, fitted, built_on = _build_and_fit(
        choice, candidates, j2, widths, None if sil is None else toes, layers
    )
    mesh = tmpl.mesh
    seeds = _bones_mask(j2, (hgt, wid), max(1, round(0.01 * h)))
    if sil is None:
        inside = rasterize_triangles(fitted, mesh.triangles, (hgt, wid))
        sure = _bones_mask(j2, (hgt, wid), max(1, round(0.02 * h)))
        band = 0.12 * h
        fg = grabcut_silhouette(pic, inside, sure, band=band)
        sil_b = clean_silhouette(fg, seeds)
        if not sil_b.any():
            sil_b = inside
        sil = sil_b.astype(np.float32)
        # Rebuild the template with the proportions of the segmented character.
        toes = None if toes is None else supported_toes(toes, j2, sil)
        widths = measure_widths(sil, j2)
        layers = choose_layers(sil, part_radii(j2, widths))
        if layers is not None and len(layers) > 1:
            widths = measure_widths(sil, j2, layers)
        tmpl, fitted, built_on = _build_and_fit(choice, candidates, j2, widths, toes, layers)
        mesh = tmpl.mesh
    else:
        cleaned = clean_silhouette(sil, seeds)
        if cleaned.any():
            sil = np.where(cleaned, np.maximum(sil, 0.51), np.minimum(sil, 0.49)).astype(np.float32)
    field = EdgeField(sil)
    aligned, first_ok = snap_shape(tmpl, fitted, j2, field, snake=snake)
    for _ in range(passes - 1):
        # Snap again from T': the search limits are measured from the new outline, so a
        # part far narrower or wider than the template gets there in steps. When T' kept
        # D's mesh (the arms of a spread front template over the trunk), each pass snaps
        # by ARAP from the previous T', a smaller step than the first one from T.
        again, ok = snap_shape(aligned, aligned.mesh.vertices, j2, field, snake=snake)
        if not ok and first_ok:
            break
        aligned = again
    am = aligned.mesh
    rest = am.vertices
    bones = (aligned.bone_vertex, aligned.bone_vertex_bone, aligned.bone_vertex_t)
    held = held_bone_vertices(am.triangles, aligned.joint_vertex, *bones, fit.P, X)
    bone_vertex, bone_vertex_bone, bone_vertex_t = (a[held] for a in bones)
    start = start_shape(
        rest,
        am.triangles,
        aligned.joint_vertex,
        bone_vertex,
        bone_vertex_bone,
        bone_vertex_t,
        fit.P,
        X,
    )
    _check_start_shape(start, am.triangles)
    lm = am.layer_mask()
    # Bone weights where the parts are apart: on T when T' kept its mesh (the arms of the
    # front template are spread there, while in T' a trunk vertex under an arm is nearest
    # the arm's bone), else on T'.
    same = am.triangles.shape == mesh.triangles.shape and np.array_equal(
        am.triangles, mesh.triangles
    )
    weights = (
        vertex_bone_weights(mesh.vertices, tmpl.skeleton, lm, aligned.layer_bone_ids, 0.04 * h)
        if same
        else vertex_bone_weights(rest, j2, lm, aligned.layer_bone_ids, 0.04 * h)
    )
    infl = inflation_weights(rest, aligned.outline, lm, aligned.handle_indices)
    return FittedShape(
        template=choice.template,
        foremost=choice.foremost,
        view_angle_deg=choice.angle_deg,
        rest_vertices=rest.copy(),
        start_vertices=start,
        triangles=am.triangles.copy(),
        triangle_layer=am.triangle_layer.copy(),
        layer_names=tuple(am.layer_names),
        joint_vertex=aligned.joint_vertex.copy(),
        bone_vertex=bone_vertex,
        bone_vertex_bone=bone_vertex_bone,
        bone_vertex_t=bone_vertex_t,
        vertex_bone_weights=weights,
        inflation=infl,
        outline=aligned.outline,
        snapped=outline_on_silhouette(rest, aligned.outline, field),
        stitch=aligned.stitch,
        template_vertices=mesh.vertices.copy(),
        fitted_vertices=fitted,
        template_triangles=mesh.triangles.copy(),
        template_triangle_layer=mesh.triangle_layer.copy(),
        silhouette=np.ascontiguousarray(sil, dtype=np.float32),
        silhouette_source=source,
        joints=j2,
        built_on=built_on,
        start_flipped=int(flipped_triangles(start, am.triangles).size),
    )
