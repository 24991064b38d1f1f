"""Template triangulation and the layered mesh of a shape template (paper §6).

Hornung, Dekkers & Kobbelt (2007, §6) define a shape template as a 2D non-manifold
triangle mesh of several *animation layers* (foremost arm, body and front leg, ...). Each
layer is "a triangulated set of vertices representing the shape boundary and skeleton
joints"; layers are "connected by shared boundary vertices", and "additional constraint
vertices along each skeleton bone" refine the triangulation.

:func:`triangulate` turns one outline (with holes, interior points and bone segments)
into a quality constrained Delaunay triangulation; :func:`triangulate_layers` does so for
every layer and stitches the layers into one :class:`LayeredMesh`, the type the deformer
and the renderer take. The work is done in Rust (spade's refinement, Ruppert/Chew).

Conventions
-----------
* **Orientation.** Every triangle ``[a, b, c]`` has positive signed area
  ``(b - a) × (c - a) > 0`` in the coordinates given. With y up that is counter-clockwise;
  in image coordinates (x right, y *down*) the same triangles appear *clockwise* on screen.
* **Input vertices first.** Output vertices start with the input points, in input order:
  outline rings, then holes, then ``points``; refinement vertices follow.
  ``input_index`` maps each input point to its output vertex; it is ``arange(N)`` unless a
  ring repeats a point (exact duplicate consecutive points, and a closing point equal to
  the first, are dropped and map to the same vertex).
* **Stitching.** Input points with exactly equal coordinates in several layers become one
  shared vertex; a shared boundary must be given with identical points in each layer.
  Points of different layers closer than 1e-9 of the template's size but not equal are an
  error. Refinement splits shared edges identically in every layer (the layers are
  re-triangulated with each other's split points until they agree).
* **Angle bound.** Input angles sharper than ``min_angle_deg`` (pointed outline tips,
  bones meeting at an acute angle) cannot be improved; triangles there may stay sharper.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim import _core
from charanim.errors import InputError

__all__ = [
    "Layer",
    "LayeredMesh",
    "LayeredTriangulation",
    "Triangulation",
    "triangulate",
    "triangulate_layers",
]

_DEFAULT_MAX_VERTICES = 200_000

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def _points(value: ArrayLike | None, name: str) -> FloatArray:
    """``value`` as a C-contiguous ``(N, 2)`` float64 array (``None``: no points)."""
    if value is None:
        return np.zeros((0, 2), dtype=np.float64)
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"{name} must be an array of shape (N, 2): {exc}") from None
    if arr.size == 0:
        return np.zeros((0, 2), dtype=np.float64)
    if arr.dtype.kind not in "iuf":
        raise InputError(f"{name} must be a real numeric array of shape (N, 2), got {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{name} must have shape (N, 2), got {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def _indices(value: ArrayLike | None, name: str, width: int) -> IntArray:
    """``value`` as a C-contiguous ``(M, width)`` int64 array of non-negative indices."""
    if value is None:
        return np.zeros((0, width), dtype=np.int64)
    arr = np.asarray(value)
    if arr.size == 0:
        return np.zeros((0, width), dtype=np.int64)
    if arr.dtype.kind not in "iu":
        raise InputError(f"{name} must be an integer array of shape (M, {width}), got {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != width:
        raise InputError(f"{name} must have shape (M, {width}), got {arr.shape}")
    if (arr < 0).any():
        raise InputError(f"{name} has a negative index")
    return np.ascontiguousarray(arr, dtype=np.int64)


def _rings(value: ArrayLike | Sequence[ArrayLike], name: str) -> list[FloatArray]:
    """One ``(N, 2)`` ring, an ``(R, N, 2)`` stack, or a sequence of rings, as a list."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (ValueError, TypeError):
        arr = None  # ragged: a sequence of rings of different lengths
    if arr is not None and arr.ndim == 2:
        return [_points(arr, name)]
    if arr is not None and arr.ndim == 3:
        return [_points(r, f"{name}[{i}]") for i, r in enumerate(arr)]
    if arr is not None and arr.size == 0:
        return []
    if isinstance(value, np.ndarray) or not isinstance(value, Sequence):
        raise InputError(f"{name} must be an (N, 2) array or a sequence of them")
    return [_points(r, f"{name}[{i}]") for i, r in enumerate(value)]


def _options(
    min_angle_deg: float, max_area: float | None, max_vertices: int | None
) -> tuple[float, float | None, int | None]:
    if not isinstance(min_angle_deg, int | float) or isinstance(min_angle_deg, bool):
        raise InputError(f"min_angle_deg must be a number, got {min_angle_deg!r}")
    if max_area is not None and (
        not isinstance(max_area, int | float) or isinstance(max_area, bool)
    ):
        raise InputError(f"max_area must be a number or None, got {max_area!r}")
    if max_vertices is not None and (
        not isinstance(max_vertices, int | np.integer)
        or isinstance(max_vertices, bool)
        or max_vertices < 1
    ):
        raise InputError(f"max_vertices must be a positive integer or None, got {max_vertices!r}")
    return (
        float(min_angle_deg),
        None if max_area is None else float(max_area),
        None if max_vertices is None else int(max_vertices),
    )


@dataclass(frozen=True)
class Triangulation:
    """A triangulated region; unpacks as ``vertices, triangles``.

    Attributes
    ----------
    vertices : (V, 2) float64 array
        Positions; the input points come first (see the module docs).
    triangles : (T, 3) int64 array
        Vertex indices, each triangle with positive signed area.
    input_index : (N,) int64 array
        Output vertex of every input point (outline rings, holes, points, as given).
    segment_vertices : tuple of (K_s,) int64 arrays
        For every input segment, the vertices along it from its first to its second end
        point (refinement may add vertices on a segment).
    refinement_complete : bool
        ``False`` when refinement stopped at ``max_vertices`` before meeting the targets.
    """

    vertices: FloatArray
    triangles: IntArray
    input_index: IntArray
    segment_vertices: tuple[IntArray, ...]
    refinement_complete: bool

    def __iter__(self) -> Iterator[Any]:
        return iter((self.vertices, self.triangles))


def triangulate(
    outline: ArrayLike | Sequence[ArrayLike],
    *,
    holes: Sequence[ArrayLike] = (),
    points: ArrayLike | None = None,
    segments: ArrayLike | None = None,
    min_angle_deg: float = 20.0,
    max_area: float | None = None,
    max_vertices: int | None = _DEFAULT_MAX_VERTICES,
) -> Triangulation:
    """Quality constrained Delaunay triangulation of an outline (paper §6).

    Parameters
    ----------
    outline : (N, 2) float array, or a sequence of them
        One or more simple polygons (disjoint, not nested, any orientation, implicitly
        closed).
    holes : sequence of (H_i, 2) float arrays
        Simple polygons, each inside an outline polygon and touching nothing.
    points : (P, 2) float array, optional
        Interior points (joints, extra bone vertices), strictly inside the region.
    segments : (S, 2) int array, optional
        Constraint segments (bones) as pairs of indices into ``points``. They may share
        end points but must not cross, overlap or pass through another point.
    min_angle_deg : float
        Smallest triangle angle to aim for, 0 to 35 degrees (30 or less recommended).
    max_area : float, optional
        Largest triangle area.
    max_vertices : int, optional
        Cap on the vertex count (with segments refinement covers a frame around the region,
        a tenth of its diagonal beyond it, and stops at the cap; see
        ``refinement_complete``). ``None``: eleven
        times the number of input points.

    Returns
    -------
    Triangulation
        ``vertices`` (V, 2) float64 and ``triangles`` (T, 3) int64 (it unpacks as that
        pair), plus ``input_index``, ``segment_vertices`` and ``refinement_complete``.

    Raises
    ------
    GeometryError
        Self-intersecting or zero-area outline, fewer than 3 distinct points, holes
        outside, points outside or on the boundary, crossing or overlapping segments;
        the message names the input.
    InputError
        Wrong shapes or dtypes, non-finite coordinates, bad indices or options.
    """
    rings = _rings(outline, "outline")
    hole_rings = [_points(h, f"holes[{i}]") for i, h in enumerate(holes)]
    pts = _points(points, "points")
    segs = _indices(segments, "segments", 2)
    opts = _options(min_angle_deg, max_area, max_vertices)
    v, t, idx, segv, complete = _core.triangulate(rings, hole_rings, pts, segs, *opts)
    return Triangulation(v, t, idx, tuple(segv), bool(complete))


@dataclass(frozen=True)
class Layer:
    """One layer of a template: a region to triangulate (see :func:`triangulate`).

    Attributes
    ----------
    outline : (N, 2) float array, or a sequence of them
    holes : sequence of (H_i, 2) float arrays
    points : (P, 2) float array or None
    segments : (S, 2) int array or None
        Indices into ``points``.
    name : str or None
        A label kept in :attr:`LayeredMesh.layer_names`.
    """

    outline: ArrayLike | Sequence[ArrayLike]
    holes: Sequence[ArrayLike] = ()
    points: ArrayLike | None = None
    segments: ArrayLike | None = None
    name: str | None = None


class LayeredMesh:
    """A layered, non-manifold triangle mesh: a shape template (paper §6).

    Layers are joined by shared vertices; each triangle has a layer id and each vertex
    the list of layers whose triangles use it (CSR: the layers of vertex ``v`` are
    ``vertex_layer_ids[vertex_layer_offsets[v]:vertex_layer_offsets[v + 1]]``).

    Parameters
    ----------
    vertices : (V, 2) float array
    triangles : (T, 3) int array
        Each with positive signed area ``(b - a) × (c - a) > 0``; every vertex in some
        triangle.
    triangle_layer : (T,) int array, optional
        Layer of each triangle (default: all 0).
    n_layers : int, optional
        Number of layers (default: ``max(triangle_layer) + 1``, or the length of
        ``layer_names``).
    layer_names : sequence of str, optional
    attributes : mapping of str to (V,) float arrays, optional
        Per-vertex scalars (depth, inflation height, ...).

    Raises
    ------
    InputError, GeometryError
        Shapes, indices, non-finite values; clockwise or degenerate triangles, unused
        vertices.
    """

    vertices: FloatArray
    triangles: IntArray
    triangle_layer: IntArray
    vertex_layer_offsets: IntArray
    vertex_layer_ids: IntArray
    n_layers: int
    layer_names: tuple[str, ...]
    attributes: dict[str, FloatArray]

    def __init__(
        self,
        vertices: ArrayLike,
        triangles: ArrayLike,
        triangle_layer: ArrayLike | None = None,
        *,
        n_layers: int | None = None,
        layer_names: Sequence[str] | None = None,
        attributes: Mapping[str, ArrayLike] | None = None,
    ) -> None:
        v = _points(vertices, "vertices")
        t = _indices(triangles, "triangles", 3)
        if triangle_layer is None:
            tl = np.zeros(len(t), dtype=np.int64)
        else:
            tl = np.asarray(triangle_layer)
            if tl.dtype.kind not in "iu" and tl.size:
                raise InputError(f"triangle_layer must be an integer array, got {tl.dtype}")
            if tl.shape != (len(t),):
                raise InputError(f"triangle_layer must have shape ({len(t)},), got {tl.shape}")
            tl = np.ascontiguousarray(tl, dtype=np.int64)
            if (tl < 0).any():
                raise InputError("triangle_layer has a negative layer id")
        names = tuple(str(n) for n in layer_names) if layer_names is not None else None
        if n_layers is None:
            n_layers = len(names) if names is not None else (int(tl.max()) + 1 if tl.size else 1)
        n_layers = int(n_layers)
        if names is None:
            names = tuple(f"layer{i}" for i in range(n_layers))
        if len(names) != n_layers:
            raise InputError(f"layer_names has {len(names)} names for {n_layers} layers")
        offsets, ids = _core.mesh_vertex_layers(v, t, tl, n_layers)
        self.vertices = v
        self.triangles = t
        self.triangle_layer = tl
        self.vertex_layer_offsets = offsets
        self.vertex_layer_ids = ids
        self.n_layers = n_layers
        self.layer_names = names
        self.attributes = {}
        for name, values in (attributes or {}).items():
            self.set_attribute(name, values)

    @classmethod
    def from_layers(
        cls,
        layers: Sequence[Layer],
        *,
        min_angle_deg: float = 20.0,
        max_area: float | None = None,
        max_vertices: int | None = _DEFAULT_MAX_VERTICES,
    ) -> LayeredMesh:
        """Triangulate and stitch ``layers``; shorthand for ``triangulate_layers(...).mesh``."""
        return triangulate_layers(
            layers, min_angle_deg=min_angle_deg, max_area=max_area, max_vertices=max_vertices
        ).mesh

    @property
    def num_vertices(self) -> int:
        """Number of vertices ``V``."""
        return len(self.vertices)

    @property
    def num_triangles(self) -> int:
        """Number of triangles ``T``."""
        return len(self.triangles)

    def vertex_layers(self, v: int) -> IntArray:
        """The layers using vertex ``v``, ascending (several for a shared vertex)."""
        lo, hi = self.vertex_layer_offsets[v], self.vertex_layer_offsets[v + 1]
        return self.vertex_layer_ids[lo:hi]

    def layer_mask(self) -> NDArray[np.bool_]:
        """(V, L) bool array: ``mask[v, l]`` when vertex ``v`` belongs to layer ``l``."""
        mask = np.zeros((self.num_vertices, self.n_layers), dtype=bool)
        rows = np.repeat(np.arange(self.num_vertices), np.diff(self.vertex_layer_offsets))
        mask[rows, self.vertex_layer_ids] = True
        return mask

    def layer_triangles(self, layer: int) -> IntArray:
        """(T_l, 3) int64 array: the triangles of one layer."""
        return self.triangles[self.triangle_layer == layer]

    def set_attribute(self, name: str, values: ArrayLike) -> None:
        """Attach (or replace) a per-vertex scalar attribute, a (V,) float array."""
        arr = np.asarray(values)
        if arr.dtype.kind not in "iuf" or arr.shape != (self.num_vertices,):
            raise InputError(
                f"attribute {name!r} must be a float array of shape ({self.num_vertices},), "
                f"got {arr.dtype} {arr.shape}"
            )
        self.attributes[str(name)] = np.ascontiguousarray(arr, dtype=np.float64)

    def save(self, path: str | PathLike[str]) -> None:
        """Write the mesh to an ``.npz`` file (no pickles)."""
        arrays: dict[str, Any] = {
            "vertices": self.vertices,
            "triangles": self.triangles,
            "triangle_layer": self.triangle_layer,
            "n_layers": np.int64(self.n_layers),
            "layer_names": np.array(self.layer_names, dtype=str),
        }
        for name, values in self.attributes.items():
            arrays[f"attribute:{name}"] = values
        np.savez(path, **arrays)

    @classmethod
    def load(cls, path: str | PathLike[str]) -> LayeredMesh:
        """Read a mesh written by :meth:`save`; it is checked again."""
        try:
            with np.load(path, allow_pickle=False) as f:
                data = {k: f[k] for k in f.files}
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read a layered mesh from {path}: {exc}") from None
        missing = {"vertices", "triangles", "triangle_layer", "n_layers"} - data.keys()
        if missing:
            raise InputError(f"{path} is not a layered mesh: missing {sorted(missing)}")
        attrs = {k.split(":", 1)[1]: v for k, v in data.items() if k.startswith("attribute:")}
        names = data.get("layer_names")
        return cls(
            data["vertices"],
            data["triangles"],
            data["triangle_layer"],
            n_layers=int(data["n_layers"]),
            layer_names=None if names is None else [str(n) for n in names],
            attributes=attrs,
        )

    def __repr__(self) -> str:
        return (
            f"LayeredMesh({self.num_vertices} vertices, {self.num_triangles} triangles, "
            f"layers {list(self.layer_names)})"
        )


@dataclass(frozen=True)
class LayeredTriangulation:
    """The result of :func:`triangulate_layers`.

    Attributes
    ----------
    mesh : LayeredMesh
        The stitched mesh; layer ``i`` is ``layers[i]``.
    input_index : tuple of (N_l,) int64 arrays
        Per layer, the mesh vertex of every input point (outline rings, holes, points).
    segment_vertices : tuple of tuples of (K,) int64 arrays
        Per layer, per segment, the mesh vertices along it.
    refinement_complete : bool
        ``False`` when some layer stopped at ``max_vertices``.
    rounds : int
        Triangulation rounds needed to make shared edges agree.
    constraints_kept : bool
        ``True`` when the last-resort round (no constraint splitting) was used.
    """

    mesh: LayeredMesh
    input_index: tuple[IntArray, ...]
    segment_vertices: tuple[tuple[IntArray, ...], ...]
    refinement_complete: bool
    rounds: int
    constraints_kept: bool = field(default=False)


def triangulate_layers(
    layers: Sequence[Layer],
    *,
    min_angle_deg: float = 20.0,
    max_area: float | None = None,
    max_vertices: int | None = _DEFAULT_MAX_VERTICES,
) -> LayeredTriangulation:
    """Triangulate every layer of a template and stitch them (paper §6).

    Parameters
    ----------
    layers : sequence of Layer
        The layers, front to back or in any fixed order; triangle layer ids follow it.
    min_angle_deg, max_area : see :func:`triangulate`
    max_vertices : int, optional
        Cap per layer.

    Returns
    -------
    LayeredTriangulation

    Raises
    ------
    GeometryError, InputError
        As :func:`triangulate`, the message prefixed with ``layers[i]: ``; also for points
        of different layers that nearly but not exactly coincide.
    """
    if isinstance(layers, Layer) or not isinstance(layers, Sequence):
        raise InputError("layers must be a sequence of Layer")
    packed = []
    for i, layer in enumerate(layers):
        if not isinstance(layer, Layer):
            raise InputError(f"layers[{i}] must be a Layer, got {type(layer).__name__}")
        packed.append(
            (
                _rings(layer.outline, f"layers[{i}].outline"),
                [_points(h, f"layers[{i}].holes[{k}]") for k, h in enumerate(layer.holes)],
                _points(layer.points, f"layers[{i}].points"),
                _indices(layer.segments, f"layers[{i}].segments", 2),
            )
        )
    opts = _options(min_angle_deg, max_area, max_vertices)
    arrays, idx, segv, complete, rounds, kept = _core.triangulate_layers(packed, *opts)
    v, t, tl, _offsets, _ids = arrays
    names = [f"layer{i}" if layer.name is None else layer.name for i, layer in enumerate(layers)]
    mesh = LayeredMesh(v, t, tl, n_layers=len(layers), layer_names=names)
    return LayeredTriangulation(
        mesh=mesh,
        input_index=tuple(idx),
        segment_vertices=tuple(tuple(s) for s in segv),
        refinement_complete=bool(complete),
        rounds=int(rounds),
        constraints_kept=bool(kept),
    )
