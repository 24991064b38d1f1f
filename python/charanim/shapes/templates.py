"""The shape templates of paper §6 (Fig. 3), built around a 2D skeleton.

A template is a layered, non-manifold triangle mesh (:class:`charanim.mesh.LayeredMesh`)
whose vertices include every skeleton joint, extra constraint vertices along every bone
(so limbs stay rigid under ARAP, §6), and interior vertices (which carry the inflation of
§7). There is one template per view, cycling around the person in 45° steps:

``front``
    One layer, ``body``: the whole figure (used for front and back views).
``half`` and ``side``
    Four layers, front to back: ``front_arm`` (the arm nearer the camera), ``body``
    (head, torso and the nearer leg), ``back_leg`` and ``back_arm``. The two share the
    layer structure; they differ in the skeleton they are built on (the start pose seen
    from 45° or 90°), hence in proportions and overlaps.

Every body part is a capsule around its bone (a disc for the head, a band along the spine
for the trunk) whose radius is a fraction of the figure's height
(:data:`PART_RADIUS`), so the template adapts to the skeleton it is built on. A layer's
outline is the union of its parts, rasterised and traced (``cv2.findContours``) and
resampled to a simple polygon; its bones go in as constraint segments, so each joint is
exactly a vertex.

Stitching: a limb layer shares with the body layer its root joint (the near shoulder for
the front arm, the pelvis and the neck for the back leg and arm) and a
small ring of :data:`STITCH_POINTS` points around it, input with identical coordinates in
both layers, so :func:`charanim.mesh.triangulate_layers` makes them one vertex each. Every
deformation moves one vertex once, so the layers cannot tear apart there; the limb's
rounded end overlaps the body and hides the seam (see ``docs/templates.md``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import Final

import numpy as np
from numpy.typing import NDArray

from charanim.errors import GeometryError, InputError
from charanim.mesh import Layer, LayeredMesh, triangulate_layers

# The figure and the outline geometry lived here; what callers import from here (the
# ``X as X`` names included) still comes from here.
from charanim.shapes.figure import (
    BONE_INDEX,
    FRONT_LIMBS,
    LAYERS,
    PART_RADIUS,
    TEMPLATES,
    _layer_outline,
    bone_radius,
    layer_bones,
    part_radii,
    regularise,
    spread_limbs,
    uncross_bones,
)
from charanim.shapes.figure import FOOT_THICKNESS as FOOT_THICKNESS
from charanim.shapes.figure import _layer_crossings as _layer_crossings
from charanim.shapes.figure import figure_height as figure_height
from charanim.shapes.outline import (
    _bones_cross,
    _closest_on_segments,
    _inside,
    _segments_cross,
    boundary_loop,
    clear_ring,
    densify_ring,
    polygon_self_intersects,
    segment_distance,
)
from charanim.shapes.outline import _cross_pairs as _cross_pairs
from charanim.skeleton import BONES, INDEX, JOINTS

__all__ = [
    "BONE_INDEX",
    "FRONT_LIMBS",
    "LAYERS",
    "PART_RADIUS",
    "TEMPLATES",
    "Template",
    "build_template",
    "clear_ring",
    "densify_ring",
    "layer_bones",
    "part_radii",
    "polygon_self_intersects",
    "retriangulate",
    "segment_distance",
    "spread_limbs",
    "uncross_bones",
]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

#: Points of the stitch ring around a limb layer's root joint (fewer where a bone passes).
STITCH_POINTS: Final[int] = 8

# Vertex cap per layer: a template has a few thousand; more means refinement ran away.
_MAX_VERTICES = 30_000
# Triangulation attempts (nudged outlines, finer refinement) before a template is refused.
_TRIANGULATION_TRIES = 5
# The outline nudge of a retried triangulation, in pixels.
_NUDGE = 1e-3
# Least distance (pixels) of a snapped outline from its layer's points and bones.
_CLEARANCE = 1.0
# Longest outline edge given to the triangulator, in units of the template's spacing: about
# the edge of an equilateral triangle of the area bound 0.8 (1.5 spacing)^2 (2.04 spacing),
# so that the triangles along the outline are the size of the others.
_OUTLINE_STEP = 2.0


@dataclass(frozen=True, eq=False)
class Template:
    """A shape template T built on a 2D skeleton (paper §6, Fig. 3).

    Attributes
    ----------
    name : str
        ``"front"``, ``"half"`` or ``"side"``.
    foremost : str
        The character's side nearer the camera, ``"l"`` or ``"r"``.
    mesh : LayeredMesh
        Vertices (V, 2) in picture pixels, triangles (T, 3) with positive signed area,
        ``triangle_layer`` (T,), layer names front to back.
    skeleton : (16, 2) float array
        The joints it was built on (after :func:`regularise`).
    joint_vertex : (16,) int64 array
        The vertex on each joint (``mesh.vertices[joint_vertex] == skeleton``).
    bone_vertex, bone_vertex_bone : (K,) int64 arrays
        Extra constraint vertices along bones, and the bone (index into BONES) of each.
    bone_vertex_t : (K,) float array
        Position along the bone, 0 at the parent joint, 1 at the child.
    outline : tuple of (N_l,) int64 arrays
        Per layer, every vertex of the layer's outline in order around it (the traced
        polygon's corners and the vertices refinement added on its edges), counter-clockwise
        in (x, y) like the triangles.
    layer_bone_ids : tuple of tuples of int
        Per layer, its bones.
    bone_radius : (15,) float array
        The capsule radius of each bone in pixels.
    stitch : tuple of (int, int, (M,) int64 array)
        ``(limb layer, body layer, shared vertices)`` for each stitched limb.
    layer_inputs, layer_meta, point_vertex, max_area, spacing
        What the layers were triangulated from (for :func:`retriangulate`):
        ``point_vertex[l]`` is the vertex of each of layer ``l``'s input points; every
        outline was split into edges of at most 2 ``spacing`` pixels.
    """

    name: str
    foremost: str
    mesh: LayeredMesh
    skeleton: F64
    joint_vertex: I64
    bone_vertex: I64
    bone_vertex_bone: I64
    bone_vertex_t: F64
    outline: tuple[I64, ...]
    layer_bone_ids: tuple[tuple[int, ...], ...]
    bone_radius: F64
    stitch: tuple[tuple[int, int, I64], ...]
    layer_inputs: tuple[Layer, ...] = ()
    layer_meta: tuple = ()
    point_vertex: tuple[I64, ...] = ()
    max_area: float = 0.0
    spacing: float = 0.0

    @property
    def handle_indices(self) -> I64:
        """(16 + K,) int64 array: joint vertices, then bone vertices."""
        return np.concatenate([self.joint_vertex, self.bone_vertex]).astype(np.int64)


def build_template(
    name: str,
    skeleton: F64,
    *,
    foremost: str = "l",
    spacing: float | None = None,
    bone_spacing: float | None = None,
    widths: dict[str, float] | None = None,
    toes: dict[str, F64] | None = None,
    layers: tuple[str, ...] | None = None,
) -> Template:
    """Build the shape template ``name`` around a 2D skeleton (paper §6, Fig. 3).

    Parameters
    ----------
    name : {"front", "half", "side"}
    skeleton : (16, 2) float array
        Joints in :data:`charanim.skeleton.JOINTS` order, picture pixels; usually the
        start pose projected by the fitted camera. Joints closer than a fifth of the
        thinnest part are first pushed apart (:func:`regularise`), and a joint where two
        bones of one layer cross right beside it is nudged off the other bone
        (:func:`uncross_bones`).
    foremost : {"l", "r"}
        The character's side nearer the camera (its arm is layer 0 of ``half``/``side``).
    spacing : float, optional
        The mesh's length scale in pixels (default half the forearm radius): the traced
        outline is split into edges of at most 2 ``spacing`` and the triangles' area bound
        is 0.8 (1.5 ``spacing``)^2.
    bone_spacing : float, optional
        Spacing of the extra constraint vertices along bones (default 1.2 forearm radii).
    widths : dict of str to float, optional
        Part radii as fractions of the figure height (see :func:`part_radii`).
    toes : dict of str to (2,) float array, optional
        ``{"l_ankle": offset, "r_ankle": offset}``: where each toe tip lies from its ankle,
        in pixels (see :func:`charanim.shapes.fit.toe_offsets`). The 16-joint skeleton has
        no toe, so without it a foot is a disc just beyond the ankle, which covers a foot
        seen from the front; from the side a foot points forward, and the outline takes a
        capsule from the ankle to the toe as well.
    layers : tuple of str, optional
        ``front`` only: the layers front to back, ``"body"`` and the limbs of
        :data:`FRONT_LIMBS` that get a layer of their own (see :func:`layer_bones`;
        :func:`charanim.shapes.limbs.front_layers` chooses them for a picture). Default
        one layer, ``body``.

    Returns
    -------
    Template

    Raises
    ------
    InputError
        Unknown template or side, a skeleton not of shape (16, 2) or not finite, toes that
        are not finite offsets of the ankles.
    GeometryError
        Bones of one layer cross, or the parts cannot be triangulated.
    """
    layers = layer_bones(name, foremost, layers)
    sk = np.asarray(skeleton, dtype=np.float64)
    if sk.shape != (len(JOINTS), 2) or not np.isfinite(sk).all():
        raise InputError(f"skeleton must be a finite ({len(JOINTS)}, 2) array, got {sk.shape}")
    if toes is not None:
        toes = {k: np.asarray(v, dtype=np.float64) for k, v in toes.items()}
        bad = [k for k, v in toes.items() if k not in ("l_ankle", "r_ankle") or v.shape != (2,)]
        if bad or not all(np.isfinite(v).all() for v in toes.values()):
            raise InputError(
                f"toes must map 'l_ankle' and 'r_ankle' to finite (2,) offsets, got {toes!r}"
            )
    radii = part_radii(sk, widths)
    r_min = min(radii["forearm"], radii["upper_arm"], radii["shin"], radii["thigh"])
    sk = uncross_bones(regularise(sk, 0.4 * r_min), layers, r_min)
    radii = part_radii(sk, widths)
    spacing = 0.5 * r_min if spacing is None else float(spacing)
    bone_spacing = 1.2 * r_min if bone_spacing is None else float(bone_spacing)
    brad = np.array([bone_radius(b, radii) for b in range(len(BONES))])

    # Extra constraint vertices along every bone (shared by nobody: each bone is in one layer).
    bv_bone, bv_t = [], []
    for b, (p, c) in enumerate(BONES):
        length = float(np.linalg.norm(sk[INDEX[c]] - sk[INDEX[p]]))
        n = int(np.clip(np.floor(length / bone_spacing), 0, 6)) if length > r_min else 0
        bv_bone += [b] * n
        bv_t += list(np.arange(1, n + 1) / (n + 1))
    bv_bone_a = np.array(bv_bone, dtype=np.int64)
    bv_t_a = np.array(bv_t, dtype=np.float64)
    pa = sk[[INDEX[BONES[b][0]] for b in bv_bone_a]].reshape(-1, 2)
    pc = sk[[INDEX[BONES[b][1]] for b in bv_bone_a]].reshape(-1, 2)
    bv_pos = pa + bv_t_a[:, None] * (pc - pa)

    # Stitch rings: around each limb layer's root joint, shared with the body layer.
    body = next(i for i, (n, _) in enumerate(layers) if n == "body")
    rings: dict[int, F64] = {}
    for li, (lname, bones) in enumerate(layers):
        if li == body:
            continue
        root = BONES[bones[0]][0]
        j = sk[INDEX[root]]
        rho = 0.35 * min(brad[bones[0]], radii["torso"])
        ang = 2 * np.pi * (np.arange(STITCH_POINTS) + 0.5) / STITCH_POINTS
        pts = j + rho * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        both = bones + layers[body][1]
        a = sk[[INDEX[BONES[b][0]] for b in both]]
        c = sk[[INDEX[BONES[b][1]] for b in both]]
        near = segment_distance(pts, a, c).min(axis=1) > 0.45 * rho
        others = np.vstack([np.delete(sk, INDEX[root], axis=0), bv_pos])
        far = np.linalg.norm(pts[:, None] - others[None], axis=2).min(axis=1) > 0.5 * rho
        rings[li] = pts[near & far]
        del lname

    mesh_layers, metas = [], []
    for li, (lname, bones) in enumerate(layers):
        # A layer-specific sub-pixel shift: outlines traced on one raster would otherwise
        # share corners by accident (only the stitch points are meant to be shared).
        outline = _layer_outline(sk, bones, radii, spacing, toes) + 1e-3 * (li + 1)
        outline = densify_ring(outline, _OUTLINE_STEP * spacing)
        joints = sorted({INDEX[BONES[b][0]] for b in bones} | {INDEX[BONES[b][1]] for b in bones})
        mine = np.flatnonzero(np.isin(bv_bone_a, bones))
        pts = [sk[joints], bv_pos[mine]]
        extra = [rings[li]] if li in rings else [rings[k] for k in rings]
        pts += extra
        points = np.vstack(pts)
        n_j = len(joints)
        local = {j: k for k, j in enumerate(joints)}
        segs = []
        for b in bones:
            chain = [local[INDEX[BONES[b][0]]]]
            chain += list(n_j + np.flatnonzero(bv_bone_a[mine] == b))
            chain.append(local[INDEX[BONES[b][1]]])
            segs += list(itertools.pairwise(chain))
        segs_a = np.array(segs, dtype=np.int64).reshape(-1, 2)
        if _segments_cross(points[segs_a[:, 0]], points[segs_a[:, 1]]):
            raise GeometryError(f"template {name!r}: bones of layer {lname!r} cross")
        ok = _inside(outline, points)
        if not ok.all():
            raise GeometryError(
                f"template {name!r}: layer {lname!r} has a joint or bone vertex outside its parts"
            )
        mesh_layers.append(Layer(outline, points=points, segments=segs_a, name=lname))
        metas.append((len(outline), joints, mine, [len(e) for e in extra]))

    max_area = 0.8 * (spacing * 1.5) ** 2
    return _assemble(
        name,
        foremost,
        sk,
        layers,
        mesh_layers,
        metas,
        (bv_bone_a, bv_t_a),
        brad,
        max_area,
        spacing,
    )


def _assemble(
    name: str,
    foremost: str,
    sk: F64,
    layers: list[tuple[str, list[int]]],
    mesh_layers: list[Layer],
    metas: list[tuple[int, list[int], I64, list[int]]],
    bv: tuple[I64, F64],
    brad: F64,
    max_area: float,
    spacing: float,
) -> Template:
    """Triangulate and stitch the layers and index the joints, bone vertices, outlines."""
    bv_bone_a, bv_t_a = bv
    body = next(i for i, (n, _) in enumerate(layers) if n == "body")
    tries, nudges = list(mesh_layers), 0
    failure = "has degenerate triangles"
    for _ in range(_TRIANGULATION_TRIES):
        try:
            tri = triangulate_layers(
                tries, min_angle_deg=25.0, max_area=max_area, max_vertices=_MAX_VERTICES
            )
        except GeometryError as exc:
            tri, failure = None, f"failed ({exc})"
        if tri is None or not tri.refinement_complete:
            # Refinement can run away (or leave a zero-area triangle) on one exact input
            # although the outline is well shaped (the dab's raised back arm seen from the
            # side); outlines moved by a thousandth of a pixel triangulate normally.
            failure = failure if tri is None else "did not complete"
            nudges += 1
            shift = _NUDGE * nudges * np.array([1.0, 0.618])
            tries = [replace(lay, outline=np.asarray(lay.outline) + shift) for lay in mesh_layers]
            continue
        # A sliver the deformer would refuse (points nearly on a bone): refine differently.
        p = tri.mesh.vertices[tri.mesh.triangles]
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        cross = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        longest2 = ((p - np.roll(p, -1, axis=1)) ** 2).sum(axis=2).max(axis=1)
        if (cross > 1e-9 * longest2).all():
            break
        failure = "has degenerate triangles"
        max_area *= 0.83
    else:
        raise GeometryError(f"template {name!r}: the triangulation {failure}")
    mesh = tri.mesh
    joint_vertex = np.full(len(JOINTS), -1, dtype=np.int64)
    bone_vertex = np.full(len(bv_bone_a), -1, dtype=np.int64)
    outlines, point_vertex = [], []
    ring_vertex: dict[int, I64] = {}
    for li, (n_out, joints, mine, extra_n) in enumerate(metas):
        idx = tri.input_index[li]
        outlines.append(boundary_loop(mesh.layer_triangles(li), mesh.num_vertices))
        point_vertex.append(idx[n_out:].copy())
        joint_vertex[joints] = idx[n_out : n_out + len(joints)]
        start = n_out + len(joints)
        bone_vertex[mine] = idx[start : start + len(mine)]
        start += len(mine)
        if li != body:
            ring_vertex[li] = idx[start : start + extra_n[0]]
    stitch = []
    for li, verts in ring_vertex.items():
        root = INDEX[BONES[layers[li][1][0]][0]]
        stitch.append((li, body, np.concatenate([[joint_vertex[root]], verts]).astype(np.int64)))
    return Template(
        name=name,
        foremost=foremost,
        mesh=mesh,
        skeleton=sk,
        joint_vertex=joint_vertex,
        bone_vertex=bone_vertex,
        bone_vertex_bone=bv_bone_a,
        bone_vertex_t=bv_t_a,
        outline=tuple(outlines),
        layer_bone_ids=tuple(tuple(b) for _, b in layers),
        bone_radius=brad,
        stitch=tuple(stitch),
        layer_inputs=tuple(mesh_layers),
        layer_meta=tuple(metas),
        point_vertex=tuple(point_vertex),
        max_area=max_area,
        spacing=spacing,
    )


def retriangulate(template: Template, vertices: F64, outlines: list[F64]) -> Template:
    """The template re-triangulated with new layer outlines (the snapped T' of §6).

    Every layer keeps its points (joints, bone vertices, stitch rings, in the same order)
    at their positions in ``vertices``, so shared points stay shared, and takes the new
    outline polygon.

    Parameters
    ----------
    template : Template
    vertices : (V, 2) float array
        Positions of the template's vertices (D).
    outlines : list of (N_l, 2) float arrays
        A simple polygon per layer containing that layer's points.

    Returns
    -------
    Template
        With a new mesh; ``skeleton`` is ``vertices[joint_vertex]``.

    Raises
    ------
    GeometryError
        A polygon that is not simple or leaves a point outside.
    """
    layers = [
        (lay.name or f"layer{i}", list(b))
        for i, (lay, b) in enumerate(
            zip(template.layer_inputs, template.layer_bone_ids, strict=True)
        )
    ]
    clearance = min(_CLEARANCE, 0.25 * template.spacing)
    if template.spacing > 0:
        moved = _clear_stitch_points(template, vertices, clearance)
        if all(
            _inside(np.asarray(ring, dtype=np.float64), moved[pv]).all()
            for ring, pv in zip(outlines, template.point_vertex, strict=True)
        ):
            vertices = moved
    new_layers, metas = [], []
    for li, (lay, meta) in enumerate(zip(template.layer_inputs, template.layer_meta, strict=True)):
        ring = np.asarray(outlines[li], dtype=np.float64)
        pts = vertices[template.point_vertex[li]]
        if len(ring) < 3 or polygon_self_intersects(ring):
            raise GeometryError(f"layer {lay.name!r}: the outline is not a simple polygon")
        if not _inside(ring, pts).all():
            raise GeometryError(
                f"layer {lay.name!r}: a joint or bone vertex is outside the outline"
            )
        segs = np.asarray(lay.segments, dtype=np.int64).reshape(-1, 2)
        if _bones_cross(ring, pts, segs):
            raise GeometryError(f"layer {lay.name!r}: a bone crosses the outline")
        if template.spacing > 0:
            ring = densify_ring(ring, _OUTLINE_STEP * template.spacing)
            clear = clear_ring(ring, pts, segs, clearance)
            simple = not polygon_self_intersects(clear)
            if simple and _inside(clear, pts).all() and not _bones_cross(clear, pts, segs):
                ring = clear
        new_layers.append(Layer(ring, points=pts, segments=segs, name=lay.name))
        metas.append((len(ring), meta[1], meta[2], meta[3]))
    return _assemble(
        template.name,
        template.foremost,
        vertices[template.joint_vertex],
        layers,
        new_layers,
        metas,
        (template.bone_vertex_bone, template.bone_vertex_t),
        template.bone_radius,
        template.max_area,
        template.spacing,
    )


def _clear_stitch_points(template: Template, vertices: F64, clearance: float) -> F64:
    """``vertices`` with the stitch points moved ``clearance`` away from every bone and other
    point where the fit brought them closer (a ring point 0.1 px from the shoulder bone).

    The stitch points are the only input points that are no handles, so they may move; each
    is one vertex shared by two layers, moved once for both.
    """
    if not template.stitch:
        return vertices
    free = np.unique(np.concatenate([verts[1:] for _, _, verts in template.stitch]))
    bones = np.vstack(
        [
            pv[np.asarray(lay.segments, dtype=np.int64).reshape(-1, 2)]
            for lay, pv in zip(template.layer_inputs, template.point_vertex, strict=True)
        ]
    )
    others = np.unique(np.concatenate(template.point_vertex))
    ia = np.concatenate([bones[:, 0], others])  # obstacles: the bones, then every point
    ib = np.concatenate([bones[:, 1], others])
    out = np.array(vertices, dtype=np.float64)
    for _ in range(2):
        p = out[free]
        dist = segment_distance(p, out[ia], out[ib])
        dist[(ia[None] == free[:, None]) | (ib[None] == free[:, None])] = np.inf
        j = np.argmin(dist, axis=1)
        near = dist[np.arange(len(free)), j]
        move = near < clearance
        if not move.any():
            break
        q = _closest_on_segments(p, out[ia[j]], out[ib[j]])
        away = (p - q) / np.maximum(near, 1e-12)[:, None]
        out[free[move]] = q[move] + clearance * away[move]
    return out
