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

import cv2
import numpy as np
from numpy.typing import NDArray

from charanim.errors import GeometryError, InputError
from charanim.mesh import Layer, LayeredMesh, triangulate_layers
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

#: The template names, in 45° steps from the front.
TEMPLATES: Final[tuple[str, ...]] = ("front", "half", "side")

#: Index of each (parent, child) bone in :data:`charanim.skeleton.BONES`.
BONE_INDEX: Final[dict[tuple[str, str], int]] = {b: i for i, b in enumerate(BONES)}

#: Radius of each body part as a fraction of the figure's height (see :func:`part_radii`).
#: ``torso`` is the half-width of the trunk, a band along pelvis-spine-neck cut flat at
#: both ends (the shoulder and hip bones are capsules of the upper-arm and thigh radii);
#: ``head`` is a disc at the head joint (at least 0.75 of the neck-head distance unless
#: measured); ``hand`` and ``foot`` are discs just beyond the wrists and ankles.
PART_RADIUS: Final[dict[str, float]] = {
    "torso": 0.075,
    "neck": 0.04,
    "head": 0.075,
    "upper_arm": 0.04,
    "forearm": 0.035,
    "hand": 0.04,
    "thigh": 0.06,
    "shin": 0.045,
    "foot": 0.045,
}

#: A foot seen from the side or half-profile (see ``toes`` of :func:`build_template`): a
#: capsule from the ankle towards the toe tip, this fraction of ``foot``'s radius thick.
FOOT_THICKNESS: Final[float] = 0.8

#: Layer names and bones per template, front to back; ``{s}`` is the side nearer the
#: camera (``l`` or ``r``), ``{b}`` the other one. The near shoulder and hip bones belong to
#: the body, the far ones to the back limbs (in a side view both hips project onto the
#: pelvis: their bones would overlap in one layer). A limb layer is stitched to the body at
#: the parent joint of its first bone: the near shoulder, the pelvis, the neck.
LAYERS: Final[dict[str, tuple[tuple[str, tuple[tuple[str, str], ...]], ...]]] = {
    "front": (("body", tuple(BONES)),),
    "half": (
        ("front_arm", (("{s}_shoulder", "{s}_elbow"), ("{s}_elbow", "{s}_wrist"))),
        (
            "body",
            (
                ("pelvis", "spine"),
                ("spine", "neck"),
                ("neck", "head"),
                ("neck", "{s}_shoulder"),
                ("pelvis", "{s}_hip"),
                ("{s}_hip", "{s}_knee"),
                ("{s}_knee", "{s}_ankle"),
            ),
        ),
        ("back_leg", (("pelvis", "{b}_hip"), ("{b}_hip", "{b}_knee"), ("{b}_knee", "{b}_ankle"))),
        (
            "back_arm",
            (("neck", "{b}_shoulder"), ("{b}_shoulder", "{b}_elbow"), ("{b}_elbow", "{b}_wrist")),
        ),
    ),
}
LAYERS["side"] = LAYERS["half"]  # type: ignore[index]

#: The limbs the ``front`` template can give a layer of their own, and their bones: each
#: is stitched to ``body`` at its root joint (the shoulder, the hip), like ``front_arm``.
FRONT_LIMBS: Final[dict[str, tuple[tuple[str, str], ...]]] = {
    f"{k}_{limb}": ((f"{k}_{a}", f"{k}_{b}"), (f"{k}_{b}", f"{k}_{c}"))
    for limb, (a, b, c) in (
        ("arm", ("shoulder", "elbow", "wrist")),
        ("leg", ("hip", "knee", "ankle")),
    )
    for k in "lr"
}

#: Points of the stitch ring around a limb layer's root joint (fewer where a bone passes).
STITCH_POINTS: Final[int] = 8

_TORSO = ("neck", "l_shoulder", "r_shoulder", "spine", "pelvis", "l_hip", "r_hip")
_BONE_PART = {
    "spine": "torso",
    "neck": "torso",
    "head": "neck",
    "shoulder": "upper_arm",
    "elbow": "upper_arm",
    "wrist": "forearm",
    "hip": "thigh",
    "knee": "thigh",
    "ankle": "shin",
}
_PARENT = np.array([INDEX[p] for p, _ in BONES])
_CHILD = np.array([INDEX[c] for _, c in BONES])
# Vertex cap per layer: a template has a few thousand; more means refinement ran away.
_MAX_VERTICES = 30_000
# Triangulation attempts (nudged outlines, finer refinement) before a template is refused.
_TRIANGULATION_TRIES = 5
# The outline nudge of a retried triangulation, in pixels.
_NUDGE = 1e-3
# Pixels per figure height when a layer's parts are rasterised to trace its outline.
_RASTER = 700.0
# Least distance (pixels) of a snapped outline from its layer's points and bones.
_CLEARANCE = 1.0
# Longest outline edge given to the triangulator, in units of the template's spacing: about
# the edge of an equilateral triangle of the area bound 0.8 (1.5 spacing)^2 (2.04 spacing),
# so that the triangles along the outline are the size of the others.
_OUTLINE_STEP = 2.0


def layer_bones(
    template: str, foremost: str = "l", layers: tuple[str, ...] | None = None
) -> list[tuple[str, list[int]]]:
    """The layers of a template and the bones (indices into BONES) of each.

    Parameters
    ----------
    template : {"front", "half", "side"}
    foremost : {"l", "r"}
        The character's side nearer the camera (ignored by ``front``).
    layers : tuple of str, optional
        ``front`` only: its layers front to back, ``"body"`` and any of
        :data:`FRONT_LIMBS` (e.g. ``("l_arm", "r_arm", "body")``); each limb named has a
        layer of its own and ``body`` keeps every other bone. Default ``("body",)``.

    Returns
    -------
    list of (str, list of int)
        ``(layer name, bone indices)`` front to back; every bone is in exactly one layer.
    """
    if template not in TEMPLATES:
        raise InputError(f"template must be one of {TEMPLATES}, got {template!r}")
    if foremost not in ("l", "r"):
        raise InputError(f"foremost must be 'l' or 'r', got {foremost!r}")
    if layers is not None and tuple(layers) != ("body",):
        layers = tuple(layers)
        if template != "front":
            raise InputError(
                f"layers can be chosen for the 'front' template only, not {template!r}"
            )
        unknown = [n for n in layers if n != "body" and n not in FRONT_LIMBS]
        if unknown or layers.count("body") != 1 or len(set(layers)) != len(layers):
            raise InputError(
                f"layers must name 'body' once and distinct limbs of {list(FRONT_LIMBS)}, "
                f"got {list(layers)}"
            )
        own = {BONE_INDEX[b] for n in layers if n != "body" for b in FRONT_LIMBS[n]}
        body = [b for b in range(len(BONES)) if b not in own]
        return [
            (n, body if n == "body" else [BONE_INDEX[b] for b in FRONT_LIMBS[n]]) for n in layers
        ]
    back = "r" if foremost == "l" else "l"
    out = []
    for name, bones in LAYERS[template]:
        idx = [
            BONE_INDEX[(p.format(s=foremost, b=back), c.format(s=foremost, b=back))]
            for p, c in bones
        ]
        out.append((name, idx))
    return out


def figure_height(skeleton: F64) -> float:
    """Height of the figure a 2D skeleton stands for: the head-to-ankle chain length.

    Parameters
    ----------
    skeleton : (16, 2) float array
        Joints in :data:`charanim.skeleton.JOINTS` order.
    """
    s = skeleton

    def d(a: str, b: str) -> float:
        return float(np.linalg.norm(s[INDEX[a]] - s[INDEX[b]]))

    legs = [d(f"{k}_hip", f"{k}_knee") + d(f"{k}_knee", f"{k}_ankle") for k in "lr"]
    chain = d("pelvis", "spine") + d("spine", "neck") + 1.6 * d("neck", "head") + max(legs)
    extent = float(np.hypot(*(s.max(axis=0) - s.min(axis=0))))
    return max(chain, 0.5 * extent, 1e-6)


def part_radii(skeleton: F64, widths: dict[str, float] | None = None) -> dict[str, float]:
    """The radius in pixels of each part for this skeleton.

    Parameters
    ----------
    skeleton : (16, 2) float array
    widths : dict of str to float, optional
        Radii as fractions of the figure height, overriding :data:`PART_RADIUS` (e.g.
        measured on the character's silhouette). Without an override the head is at least
        0.75 of the neck-head distance.
    """
    h = figure_height(skeleton)
    frac = dict(PART_RADIUS)
    if widths:
        unknown = set(widths) - set(PART_RADIUS)
        if unknown:
            raise InputError(f"widths: unknown parts {sorted(unknown)}; parts: {list(PART_RADIUS)}")
        frac.update(widths)
    r = {k: v * h for k, v in frac.items()}
    if not widths or "head" not in widths:
        neck_head = float(np.linalg.norm(skeleton[INDEX["head"]] - skeleton[INDEX["neck"]]))
        r["head"] = max(r["head"], 0.75 * neck_head)
    return r


def bone_radius(bone: int, radii: dict[str, float]) -> float:
    """Radius of the capsule around bone ``bone`` (an index into BONES)."""
    child = BONES[bone][1]
    return radii[_BONE_PART[child.split("_")[-1]]]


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


def regularise(skeleton: F64, min_distance: float, iterations: int = 30) -> F64:
    """Push joints closer than ``min_distance`` apart (a side view puts both hips on the
    pelvis), so the template built on the skeleton has no degenerate triangles.

    Parameters
    ----------
    skeleton : (16, 2) float array
    min_distance : float

    Returns
    -------
    (16, 2) float array
    """
    s = np.array(skeleton, dtype=np.float64)
    # A fixed, side-dependent direction breaks exact ties (l to +x, r to -x).
    side = np.array(
        [1.0 if n.startswith("l_") else -1.0 if n.startswith("r_") else 0.0 for n in JOINTS]
    )
    tie = np.stack([side, 0.3 * np.arange(len(JOINTS)) / len(JOINTS)], axis=1)
    for _ in range(iterations):
        d = s[:, None] - s[None]
        dist = np.linalg.norm(d, axis=2)
        close = (dist < min_distance) & ~np.eye(len(s), dtype=bool)
        if not close.any():
            break
        dirs = np.where(
            dist[..., None] > 1e-9,
            d / np.maximum(dist, 1e-12)[..., None],
            (tie[:, None] - tie[None]),
        )
        norm = np.linalg.norm(dirs, axis=2, keepdims=True)
        dirs = dirs / np.maximum(norm, 1e-12)
        # Turn each push by 15° (antisymmetric, so pairs still move apart): joints that lie
        # exactly on one line (a side view's spine, neck and shoulders) leave it.
        c, s_ = np.cos(np.radians(15.0)), np.sin(np.radians(15.0))
        dirs = np.stack(
            [c * dirs[..., 0] - s_ * dirs[..., 1], s_ * dirs[..., 0] + c * dirs[..., 1]], -1
        )
        push = np.where(close, 0.5 * (min_distance - dist) + 1e-3 * min_distance, 0.0)
        s = s + (push[..., None] * dirs).sum(axis=1)
    return s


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


def _capsule_mask(img: NDArray[np.uint8], a: F64, b: F64, r: float) -> None:
    """Draw a filled capsule (in raster pixels, 1/16 subpixel) into ``img``."""
    pa = np.round(a * 16).astype(np.int64)
    pb = np.round(b * 16).astype(np.int64)
    thick = max(1, round(2 * r))
    cv2.line(img, (int(pa[0]), int(pa[1])), (int(pb[0]), int(pb[1])), 255, thick, cv2.LINE_8, 4)
    for p in (pa, pb):
        cv2.circle(img, (int(p[0]), int(p[1])), max(1, round(r * 16)), 255, -1, cv2.LINE_8, 4)


def _layer_outline(
    skeleton: F64,
    bones: list[int],
    radii: dict[str, float],
    spacing: float,
    toes: dict[str, F64] | None = None,
) -> F64:
    """The traced, resampled outline ``(N, 2)`` of the union of a layer's parts; ``toes``
    (see :func:`build_template`) adds a foot from each ankle it names."""
    h = figure_height(skeleton)
    scale = _RASTER / h
    pad = 0.3 * h
    lo = skeleton.min(axis=0) - pad
    size = np.ceil((skeleton.max(axis=0) + pad - lo) * scale).astype(int) + 1
    img = np.zeros((int(size[1]), int(size[0])), dtype=np.uint8)

    def px(p: F64) -> F64:
        return (p - lo) * scale

    joints = {BONES[b][0] for b in bones} | {BONES[b][1] for b in bones}
    torso = [INDEX[n] for n in _TORSO if n in joints]
    trunk = len(torso) >= 3 and ("spine", "neck") in [BONES[b] for b in bones]
    if trunk:
        # The torso: capsules along the spine chain with the torso radius (the belly's
        # width), and along the shoulder and hip bones with the radius of the limbs they
        # carry (no convex hull: it would fill the armpits).
        for p, c, part in (
            ("neck", "l_shoulder", "upper_arm"),
            ("neck", "r_shoulder", "upper_arm"),
            ("pelvis", "l_hip", "thigh"),
            ("pelvis", "r_hip", "thigh"),
        ):
            _capsule_mask(img, px(skeleton[INDEX[p]]), px(skeleton[INDEX[c]]), radii[part] * scale)
        # The trunk: a band of the torso radius either side of pelvis-spine-neck, cut flat
        # at the neck and the pelvis (round caps there would swallow the neck and crotch).
        chain = px(skeleton[[INDEX[n] for n in ("pelvis", "spine", "neck")]])
        axis = chain[2] - chain[0]
        axis = axis / max(float(np.linalg.norm(axis)), 1e-9)
        side = np.array([-axis[1], axis[0]]) * radii["torso"] * scale
        band = np.vstack([chain + side, (chain - side)[::-1]])
        cv2.fillPoly(img, [np.round(band * 16).astype(np.int32)], 255, cv2.LINE_8, 4)
    for b in bones:
        p, c = BONES[b]
        if trunk and c in _TORSO:
            continue  # drawn with the trunk above
        a, e = px(skeleton[INDEX[p]]), px(skeleton[INDEX[c]])
        r = bone_radius(b, radii) * scale
        if c == "head":
            _capsule_mask(img, a, e, radii["neck"] * scale)
            _capsule_mask(img, e, e, radii["head"] * scale)
        else:
            _capsule_mask(img, a, e, r)
        if c.endswith("wrist") or c.endswith("ankle"):
            part = "hand" if c.endswith("wrist") else "foot"
            d = e - a
            d = d / max(float(np.linalg.norm(d)), 1e-9)
            _capsule_mask(img, e, e + d * radii[part] * scale, radii[part] * scale)
            toe = None if toes is None else toes.get(c)
            if toe is not None and part == "foot":
                r = FOOT_THICKNESS * radii["foot"] * scale
                _capsule_mask(img, e, e + np.asarray(toe, np.float64) * scale, r)
    contours, _ = cv2.findContours(img, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise GeometryError("template layer is empty (the skeleton is degenerate)")
    c = max(contours, key=cv2.contourArea)[:, 0, :].astype(np.float64)
    # Simplify the pixel staircase to a polygon (the caller puts points back along its
    # long edges at the template's spacing, see densify_ring).
    eps = max(0.75, 0.15 * spacing * scale)
    ring = cv2.approxPolyDP(c.astype(np.float32).reshape(-1, 1, 2), eps, True)[:, 0]
    ring = ring.astype(np.float64)
    return ring / scale + lo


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


def _layer_crossings(sk: F64, layers: list[tuple[str, list[int]]]) -> list[tuple[int, int]]:
    """Pairs of bones (indices into BONES) of one layer that cross at interior points."""
    out = []
    for _, bones in layers:
        b = np.asarray(bones, dtype=np.int64)
        a, c = sk[_PARENT[b]], sk[_CHILD[b]]
        hit = np.triu(_cross_pairs(a, c, a, c), 1)
        out += [(int(b[i]), int(b[j])) for i, j in zip(*np.nonzero(hit), strict=True)]
    return out


def uncross_bones(
    skeleton: F64, layers: list[tuple[str, list[int]]], r_min: float, rounds: int = 8
) -> F64:
    """Joints nudged so that no two bones of one layer cross beside a joint.

    In a side view the near thigh passes over the pelvis, a back forearm over the back
    shoulder, a hand over the crotch: two bones of one layer cross within a limb's width
    of one of their joints. A layer cannot be triangulated with its bones crossing, and no
    mesh maps two uncrossed bones that close together onto crossed ones without folding, so
    the joint nearest the other bone's line is moved across it, ``r_min / 4`` beyond, when
    that is at most ``r_min`` (less than the limb's own half-width: the joint stays on the
    limb in the picture) and the layers cross less after it. Bones crossing far from their
    joints (an arm over the trunk) are left crossed.

    Parameters
    ----------
    skeleton : (16, 2) float array
    layers : list of (str, list of int)
        Layers and their bones (:func:`layer_bones`).
    r_min : float
        The thinnest limb radius in pixels.
    rounds : int

    Returns
    -------
    (16, 2) float array
        ``skeleton`` itself when no bones cross.
    """
    sk = np.asarray(skeleton, dtype=np.float64)
    crossings = _layer_crossings(sk, layers)
    margin = 0.25 * r_min
    for _ in range(rounds):
        if not crossings:
            break
        best = None
        for i, j in crossings:
            for moved, line in ((i, j), (j, i)):
                c = sk[_PARENT[line]]
                u = sk[_CHILD[line]] - c
                n = np.array([-u[1], u[0]]) / max(float(np.linalg.norm(u)), 1e-12)
                for e, f in ((_PARENT[moved], _CHILD[moved]), (_CHILD[moved], _PARENT[moved])):
                    se, sf = float((sk[e] - c) @ n), float((sk[f] - c) @ n)
                    step = abs(se) + margin
                    if step > r_min or (best is not None and step >= best[0]):
                        continue
                    trial = sk.copy()
                    trial[e] = sk[e] + (np.sign(sf) * margin - se) * n
                    after = _layer_crossings(trial, layers)
                    if len(after) < len(crossings):
                        best = (step, trial, after)
        if best is None:
            break
        _, sk, crossings = best
    return sk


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


def spread_limbs(
    skeleton: F64,
    widths: dict[str, float] | None = None,
    margin: float = 1.0,
    keep: tuple[str, ...] = (),
) -> F64:
    """The skeleton with its limbs apart from the body: the rest pose of the ``front`` template.

    The paper's generic templates have the limbs apart (Fig. 3a: arms abducted, legs
    apart), so a layer's outline runs *between* an arm and the trunk and the
    triangulation never joins them; the ARAP fit T -> D then moves the limbs onto the
    user's joints, where they may overlap the trunk within the one layer. Each arm is
    turned about its shoulder away from the body, its elbow straightened as it goes,
    until its capsules clear the trunk band, the head and the legs by ``margin`` of the
    arm's radius; each leg is turned about its hip until the two legs clear each other. A limb
    already clear is left as it is.

    Parameters
    ----------
    skeleton : (16, 2) float array
        Joints in :data:`charanim.skeleton.JOINTS` order, picture pixels.
    widths : dict of str to float, optional
        Part radii as fractions of the figure height (see :func:`part_radii`).
    margin : float
        Clearance as a fraction of the limb radius.
    keep : tuple of str
        Limbs of :data:`FRONT_LIMBS` left where they are (those with a layer of their own:
        nothing of the body's layer lies between them and the trunk). The legs are turned
        together, so naming either leg keeps both.

    Returns
    -------
    (16, 2) float array
    """
    sk = np.array(skeleton, dtype=np.float64)
    radii = part_radii(sk, widths)
    trunk_a = sk[[INDEX["pelvis"], INDEX["spine"]]]
    trunk_b = sk[[INDEX["spine"], INDEX["neck"]]]
    head = sk[INDEX["head"]]
    # A hand in front of the crotch or a knee raised to the side: the arm clears the
    # legs too (the one layer cannot hold a forearm crossing a thigh).
    legs_a = sk[[INDEX[f"{k}_{n}"] for k in "lr" for n in ("hip", "knee")]]
    legs_b = sk[[INDEX[f"{k}_{n}"] for k in "lr" for n in ("knee", "ankle")]]
    axis = sk[INDEX["neck"]] - sk[INDEX["pelvis"]]
    axis = axis / max(float(np.linalg.norm(axis)), 1e-9)
    steps = np.linspace(0.0, 1.0, 25)

    def rot(v: F64, ang: F64) -> F64:
        c, s = np.cos(ang), np.sin(ang)
        return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]], axis=-1)

    def angle(v: F64) -> float:
        return float(np.arctan2(v[1], v[0]))

    def wrap(a: float) -> float:
        return float((a + np.pi) % (2 * np.pi) - np.pi)

    for k in "lr":
        if f"{k}_arm" in keep:
            continue
        sh, el, wr = (INDEX[f"{k}_{n}"] for n in ("shoulder", "elbow", "wrist"))
        up, fore = sk[el] - sk[sh], sk[wr] - sk[el]
        l_up, l_fore = float(np.linalg.norm(up)), float(np.linalg.norm(fore))
        out = sk[sh] - sk[INDEX["neck"]]
        out = out - (out @ axis) * axis  # away from the body, across the trunk's axis
        if np.linalg.norm(out) < 1e-9:
            continue
        # Aim 30 degrees below the shoulder line: far enough out, not above the head.
        down = -axis
        aim = out / np.linalg.norm(out) * np.cos(np.radians(30)) + down * np.sin(np.radians(30))
        a0, a1 = angle(up), angle(aim)
        bend0 = wrap(angle(fore) - a0)
        ang = a0 + steps * wrap(a1 - a0)
        bend = bend0 * (1 - steps)
        elbow = sk[sh] + l_up * rot(np.array([1.0, 0.0]), ang)
        wrist = elbow + l_fore * rot(np.array([1.0, 0.0]), ang + bend)
        r = radii["upper_arm"]
        # The arm away from the shoulder: its outer half of the upper arm and the forearm.
        probe = np.concatenate(
            [sk[sh] + 0.5 * (elbow - sk[sh]), elbow, 0.5 * (elbow + wrist), wrist], axis=0
        ).reshape(4, len(steps), 2)
        d_trunk = segment_distance(probe.reshape(-1, 2), trunk_a, trunk_b).min(axis=1)
        d_head = np.linalg.norm(probe.reshape(-1, 2) - head, axis=1)
        d_legs = segment_distance(probe.reshape(-1, 2), legs_a, legs_b).min(axis=1)
        clear = (
            (d_trunk > radii["torso"] + (1 + margin) * r)
            & (d_head > radii["head"] + (1 + margin) * r)
            & (d_legs > radii["thigh"] + (1 + margin) * r)
        )
        shoulder = np.broadcast_to(sk[sh], elbow.shape)
        crosses = _cross_pairs(shoulder, elbow, legs_a, legs_b).any(axis=1)
        crosses |= _cross_pairs(elbow, wrist, legs_a, legs_b).any(axis=1)
        ok = clear.reshape(4, len(steps)).all(axis=0) & ~crosses
        i = int(np.argmax(ok)) if ok.any() else len(steps) - 1
        sk[el], sk[wr] = elbow[i], wrist[i]
    if "l_leg" in keep or "r_leg" in keep:
        return sk
    # Legs: turn each about its hip, away from the other, until the two clear each other.
    hips = [INDEX["l_hip"], INDEX["r_hip"]]
    r_leg = radii["thigh"]
    legs = {}
    for k in "lr":
        hp, kn, an = (INDEX[f"{k}_{n}"] for n in ("hip", "knee", "ankle"))
        out = sk[hp] - sk[INDEX["pelvis"]]
        sign = 1.0 if (out[0] * axis[1] - out[1] * axis[0]) > 0 else -1.0
        legs[k] = (hp, kn, an, sign)
    for deg in np.arange(0.0, 31.0, 2.0):
        pts = {}
        for k, (hp, kn, an, sign) in legs.items():
            ang = sign * np.radians(deg)
            pts[k] = (
                sk[hp] + rot(sk[kn] - sk[hp], np.array(ang)),
                sk[hp] + rot(sk[an] - sk[hp], np.array(ang)),
            )
        lk, la = pts["l"]
        rk, ra = pts["r"]
        d = segment_distance(np.stack([lk, la, 0.5 * (lk + la)]), np.stack([rk]), np.stack([ra]))
        mid_l = sk[hips[0]] + 0.6 * (lk - sk[hips[0]])
        mid_r = sk[hips[1]] + 0.6 * (rk - sk[hips[1]])
        d2 = np.linalg.norm(mid_l - mid_r)
        if d.min() > (2 + margin) * radii["shin"] and d2 > (2 + margin) * 0.8 * r_leg:
            break
    for k, (_, kn, an, _) in legs.items():
        sk[kn], sk[an] = pts[k]
    return sk
