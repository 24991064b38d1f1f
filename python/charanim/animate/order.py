"""Per-frame drawing order from the 3D pose (paper §7: "triangle depths for proper occlusion
handling can be derived directly from the corresponding 3D pose").

Depths are camera-space ``z`` of the 3D vertex positions the targets are built from
(:meth:`charanim.animate.targets.TargetBuilder.lift`): a triangle's depth is the mean of its
corners', a layer's the mean of its vertices' plus its ``layer_offset`` (the layered front
template pushes its body back by the trunk's half-thickness, so a limb beside the trunk stays
in front of it as in the picture and only one clearly behind it, an arm behind the back, is
drawn behind: :func:`charanim.shapes.limbs.limb_behind_margin`). Layers are drawn far to
near, and within a layer the renderer draws triangles far to near.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.errors import InputError

F64 = NDArray[np.float64]

__all__ = ["DepthOrder", "layer_offset"]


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
    """

    def __init__(
        self,
        triangles: ArrayLike,
        triangle_layer: ArrayLike,
        n_layers: int,
        n_vertices: int,
        layer_offset: ArrayLike | None = None,
    ) -> None:
        tris = np.asarray(triangles, dtype=np.int64)
        layer = np.asarray(triangle_layer, dtype=np.int64)
        if layer.shape != (len(tris),):
            raise InputError(f"triangle_layer must have shape ({len(tris)},), got {layer.shape}")
        if len(layer) and (layer.min() < 0 or layer.max() >= n_layers):
            raise InputError(f"triangle_layer must lie in 0..{n_layers - 1}")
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
