"""Per-frame drawing order from the 3D pose (paper §7: "triangle depths for proper occlusion
handling can be derived directly from the corresponding 3D pose").

Depths are camera-space ``z`` of the 3D vertex positions the targets are built from
(:meth:`charanim.animate.targets.TargetBuilder.lift`): a triangle's depth is the mean of its
corners', a layer's the mean of its vertices' plus its ``layer_offset`` (the layered front
template pushes its body back by the trunk's half-thickness, so a limb beside the trunk stays
in front of it as in the picture and only one clearly behind it, an arm behind the back, is
drawn behind: :func:`charanim.shapes.limbs.limb_behind_margin`). Layers are drawn far to
near.

Within a layer the triangles are drawn part by part (:meth:`DepthOrder.draw_key`): the trunk
with the head, and each arm and leg (:func:`body_parts`). A triangle belongs to the part of
its dominant bone (the largest sum of its corners' bone weights); the parts are drawn far to
near by the mean depth of their bones in the pose (a bone's depth is the mean of its two
joints' ``z``: the flat bone, no inflation); inside a part the triangles go by the depth of the
bones carrying them (each vertex's bone depths blended with its ``vertex_bone_weights``, so
the order passes smoothly across a knee or an elbow), then by their own inflated depth.
Ordered by the inflated triangle depths alone, two thighs brought together interleaved: each
thigh's bulging middle is nearer than the other's edge, so the renderer alternated the two
thighs' triangles and tore a zig-zag of fragments between the legs; by parts one leg is drawn
whole over the other. (Blended bone depths alone do not do it: the vertices between the thighs
are carried by both.) In a front view the trunk is pushed back by its half-thickness, as the
layered template's body layer is: an arm or leg beside the trunk is drawn over it, as the
picture shows it, and only one clearly behind it goes behind.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.errors import InputError

F64 = NDArray[np.float64]

__all__ = ["DepthOrder", "body_parts", "layer_offset"]


class DepthOrder:
    """Triangle and layer depths of a layered mesh, per frame.

    Parameters
    ----------
    triangles : (T, 3) int array
    triangle_layer : (T,) int array
        Layer of every triangle, ``0 .. n_layers - 1``.
    n_layers : int
    n_vertices : int
    layer_offset : (L,) float array, optional
        Added to each layer's depth before the layers are ordered (default zeros).
    vertex_bone_weights : (V, B) float array, optional
        The bones carrying every vertex (rows sum to 1), for :meth:`draw_key`; without them
        triangles are drawn by their own depth only.
    bone_part : (B,) int array, optional
        The part (``0 .. P - 1``) of every bone (default one part; :func:`body_parts`).
    part_offset : (P,) float array, optional
        Added to each part's depth in :meth:`draw_key` (default zeros).
    """

    def __init__(
        self,
        triangles: ArrayLike,
        triangle_layer: ArrayLike,
        n_layers: int,
        n_vertices: int,
        layer_offset: ArrayLike | None = None,
        vertex_bone_weights: ArrayLike | None = None,
        bone_part: ArrayLike | None = None,
        part_offset: ArrayLike | None = None,
    ) -> None:
        tris = np.asarray(triangles, dtype=np.int64)
        layer = np.asarray(triangle_layer, dtype=np.int64)
        if layer.shape != (len(tris),):
            raise InputError(f"triangle_layer must have shape ({len(tris)},), got {layer.shape}")
        W = None
        if vertex_bone_weights is not None:
            W = np.asarray(vertex_bone_weights, dtype=np.float64)
            if W.ndim != 2 or len(W) != int(n_vertices) or not np.isfinite(W).all():
                raise InputError(f"vertex_bone_weights must be a finite ({n_vertices}, B) array")
        #: The bones carrying every vertex, (V, B) float, or None.
        self.vertex_bone_weights = W
        n_bones = 0 if W is None else W.shape[1]
        part = np.zeros(n_bones, np.int64) if bone_part is None else np.asarray(bone_part)
        if part.shape != (n_bones,) or (n_bones and part.min() < 0):
            raise InputError(f"bone_part must be ({n_bones},) non-negative part indices")
        n_parts = int(part.max()) + 1 if n_bones else 0
        off = np.zeros(n_parts) if part_offset is None else np.asarray(part_offset, np.float64)
        if off.shape != (n_parts,) or not np.isfinite(off).all():
            raise InputError(f"part_offset must be a finite ({n_parts},) array")
        self.part_offset = off
        #: The part of every triangle: its dominant bone's (the largest sum of its corners'
        #: weights), (T,) int; zeros without weights.
        self.triangle_part = np.zeros(len(tris), np.int64)
        # (P, B) averaging matrix of the parts' bones.
        self._part_bones = np.zeros((n_parts, n_bones))
        if W is not None:
            self.triangle_part = part[np.argmax(W[tris].sum(axis=1), axis=1)].astype(np.int64)
            self._part_bones[part, np.arange(n_bones)] = 1.0
            self._part_bones /= np.maximum(self._part_bones.sum(axis=1, keepdims=True), 1.0)
        self.triangles = tris
        self.triangle_layer = layer
        self.n_layers = int(n_layers)
        offset = np.zeros(self.n_layers) if layer_offset is None else np.asarray(layer_offset)
        if offset.shape != (self.n_layers,) or not np.isfinite(offset).all():
            raise InputError(f"layer_offset must be a finite ({self.n_layers},) array")
        self.layer_offset = offset.astype(np.float64)
        # Which vertices each layer uses, as a row-normalised (L, V) averaging matrix
        # (dense: a character has at most a handful of layers).
        member = np.zeros((self.n_layers, int(n_vertices)))
        member[np.repeat(layer, 3), tris.ravel()] = 1.0
        self._average = member / np.maximum(member.sum(axis=1, keepdims=True), 1.0)
        #: Triangles of each layer, (T_l,) int arrays.
        self.layer_triangles = [np.flatnonzero(layer == k) for k in range(n_layers)]

    def triangle_depth(self, vertex_depth: ArrayLike) -> F64:
        """``(F, V)`` vertex depths -> ``(F, T)`` triangle depths (mean of the corners)."""
        z = np.asarray(vertex_depth, dtype=np.float64)
        return z[:, self.triangles].mean(axis=-1)

    def draw_key(
        self, vertex_depth: ArrayLike, bone_depth: ArrayLike | None = None
    ) -> NDArray[np.float32]:
        """The renderer's per-triangle depth (larger is drawn first): the triangles' ranks far
        to near by their part's depth, then (inside a part) by the blended depth of the bones
        carrying them, then by their own (inflated) depth.

        Parameters
        ----------
        vertex_depth : (F, V) float array
            Camera depth of every vertex (the inflated lift).
        bone_depth : (F, B) float array, optional
            Camera depth of every bone (e.g. the mean of its joints'); needed when the
            order has ``vertex_bone_weights``.

        Returns
        -------
        (F, T) float32 array
            ``T - 1`` for the triangle drawn first down to 0 for the last (ranks are exact in
            float32 for any mesh under 2**24 triangles).
        """
        own = self.triangle_depth(vertex_depth)
        keys = [-own]  # the least significant first; each sorted ascending, stably
        if self.vertex_bone_weights is not None:
            d = np.asarray(bone_depth, dtype=np.float64) if bone_depth is not None else None
            W = self.vertex_bone_weights
            if d is None or d.shape != (len(own), W.shape[1]):
                got = None if d is None else d.shape
                raise InputError(
                    f"bone_depth must have shape ({len(own)}, {W.shape[1]}), got {got}"
                )
            # einsum, not matmul: BLAS would start (and spin) its threads for a small product.
            carried = np.einsum("fb,vb->fv", d, W)[:, self.triangles].mean(-1)
            part = np.einsum("fb,pb->fp", d, self._part_bones) + self.part_offset
            # Rounded (to a nanometre of a metre-sized figure) so that triangles carried alike
            # tie whatever order their corners were summed in, and their own depth decides.
            keys += [
                -np.round(carried, 9),
                np.broadcast_to(self.triangle_part, own.shape),
                -part[:, self.triangle_part],
            ]
        order = np.argsort(keys[0], axis=1, kind="stable")
        for key in keys[1:]:
            k = np.take_along_axis(key, order, axis=1)
            order = np.take_along_axis(order, np.argsort(k, axis=1, kind="stable"), axis=1)
        out = np.empty(own.shape, dtype=np.float32)
        ranks = np.arange(own.shape[1] - 1, -1, -1, dtype=np.float32)
        np.put_along_axis(out, order, np.broadcast_to(ranks, own.shape), axis=1)
        return out

    def layer_depth(self, vertex_depth: ArrayLike) -> F64:
        """``(F, V)`` vertex depths -> ``(F, L)`` layer depths (mean over each layer's vertices,
        plus ``layer_offset``)."""
        z = np.asarray(vertex_depth, dtype=np.float64)
        # einsum, not matmul: BLAS would start (and spin) its threads for a tiny product.
        return np.einsum("fv,lv->fl", z, self._average) + self.layer_offset

    def layer_order(self, vertex_depth: ArrayLike) -> NDArray[np.int64]:
        """``(F, V)`` vertex depths -> ``(F, L)`` layer indices, farthest first.

        Ties keep the picture's order reversed (the picture's foremost layer 0 is drawn last).
        """
        d = self.layer_depth(vertex_depth)
        # Sort by depth descending; the stable sort over reversed layers breaks ties.
        rev = d[:, ::-1]
        order = np.argsort(-rev, axis=1, kind="stable")
        return (self.n_layers - 1 - order).astype(np.int64)


def body_parts(character) -> tuple[NDArray[np.int64], F64]:
    """The parts a character's triangles are drawn by (:meth:`DepthOrder.draw_key`): the
    trunk (with the head) is part 0, each limb of
    :data:`~charanim.shapes.templates.FRONT_LIMBS` one more, in its order.

    Returns
    -------
    bone_part : (B,) int array
        The part of every bone of :data:`charanim.skeleton.BONES`.
    part_offset : (P,) float array
        World units: for the ``front`` template the trunk is pushed back by its
        half-thickness (:func:`charanim.shapes.limbs.limb_behind_margin` of the start pose),
        so a limb beside it is drawn over it; zeros for the half and side templates.
    """
    from charanim.shapes.limbs import limb_behind_margin
    from charanim.shapes.templates import FRONT_LIMBS
    from charanim.skeleton import BONES

    part = np.zeros(len(BONES), np.int64)
    for i, bones in enumerate(FRONT_LIMBS.values(), start=1):
        part[[BONES.index(b) for b in bones]] = i
    offset = np.zeros(len(FRONT_LIMBS) + 1)
    if character.template == "front":
        offset[0] = limb_behind_margin(np.asarray(character.start_pose))
    return part, offset


def layer_offset(character) -> F64:
    """The ``layer_offset`` of a character's layers (``(L,)``, world units): a front
    template with limbs in layers of their own (issue 18) has its ``body`` pushed back by the
    trunk's half-thickness (:func:`charanim.shapes.limbs.limb_behind_margin` of the start
    pose); every other character has zeros (the layers' plain mean depths)."""
    names = tuple(character.layer_names)
    out = np.zeros(len(names))
    if character.template == "front" and len(names) > 1 and "body" in names:
        # Imported here: the shape templates are not needed to animate any other character.
        from charanim.shapes.limbs import limb_behind_margin

        out[names.index("body")] = limb_behind_margin(np.asarray(character.start_pose))
    return out
