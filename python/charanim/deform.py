"""The prefactored ARAP / ASAP deformer (paper §6–§7, after Igarashi et al. 2005).

A frame deforms the rest mesh in three steps (Hornung, Dekkers & Kobbelt 2007, Fig. 4):

1. the intermediate shape ``I``: the similarity-invariant triangle energy of Igarashi,
   Moscovich & Hughes (2005, §4.1) minimised under the handle positions;
2. the fitted triangles ``F``: each source triangle rotated and translated onto its
   triangle in ``I`` with Horn's closed-form 2D rotation (paper §7, eq. 4); ARAP fits
   the rest triangles, ASAP (§7) fits per-frame *target* triangles ``f'`` and so keeps
   their size and shape;
3. the deformed shape ``D``: the fitted triangles glued back together by least squares
   over every triangle edge (Igarashi 2005 §4.2).

Both linear systems depend only on the rest mesh and the handles, so :class:`Deformer`
factors them once (sparse Cholesky, AMD ordering, in Rust) and each frame costs two
back-substitutions and a pass over the triangles.

Unreferenced vertices (in no triangle) carry no energy: they are returned at their rest
position, or at their handle position when they are handles.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim import _core
from charanim.errors import GeometryError, InputError

__all__ = ["Deformer", "Untangler", "check_rest_triangles"]

# Kept equal to the Rust core's thresholds (rust/charanim-core/src/deform/precompute.rs).
_SLIVER = 1e-12
_TINY = 1e-9


def _floats(
    value: ArrayLike, name: str, shape: str, tail: tuple[int, ...], lead: int = 1, item: str = ""
) -> NDArray[np.float64]:
    """``value`` as C-contiguous float64 with trailing axes ``tail`` after ``lead`` axes,
    all finite; a non-finite entry is named by its index (``frame f, item i`` in batches)."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"{name} must be an array of shape {shape}: {exc}") from None
    if arr.dtype.kind not in "iuf":
        raise InputError(f"{name} must be a real numeric array of shape {shape}, got {arr.dtype}")
    if arr.ndim != lead + len(tail) or arr.shape[lead:] != tail:
        raise InputError(f"{name} must have shape {shape}, got {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if arr.size and not np.isfinite(arr).all():
        bad = ~np.isfinite(arr.reshape(*arr.shape[:lead], -1)).all(axis=-1)
        idx = [int(i) for i in np.unravel_index(int(np.argmax(bad)), bad.shape)]
        where = str(idx[0]) if lead == 1 else f"frame {idx[0]}, {item} {idx[1]}"
        raise InputError(f"{name} {where} is not finite (NaN or infinity)")
    return arr


def _indices(value: ArrayLike, name: str, shape: str, ndim: int, n_vertices: int) -> NDArray[Any]:
    arr = np.asarray(value)
    if arr.dtype.kind not in "iu":
        raise InputError(f"{name} must be an integer array of shape {shape}, got {arr.dtype}")
    if arr.ndim != ndim or (ndim == 2 and arr.shape[1] != 3):
        raise InputError(f"{name} must have shape {shape}, got {arr.shape}")
    bad = (arr < 0) | (arr >= n_vertices)
    if bad.any():
        row = int(np.argmax(bad.reshape(arr.shape[0], -1).any(axis=1)))
        raise InputError(
            f"{name} {row} refers to vertex {arr[row].tolist()}, "
            f"out of range for {n_vertices} rest vertices"
        )
    return np.ascontiguousarray(arr, dtype=np.int64)


class Deformer:
    """Prefactored two-step ARAP / ASAP deformation of a 2D triangle mesh.

    Built once per rest mesh and handle set (Hornung et al. 2007 §6–§7; Igarashi et al.
    2005 §4), then :meth:`solve` or :meth:`solve_many` per frame.

    Parameters
    ----------
    rest_vertices : (V, 2) float array
        Rest positions, finite.
    triangles : (T, 3) int array
        Vertex indices, in either orientation; no degenerate (zero or negligible area)
        rest triangle.
    handle_indices : (H,) int array
        Distinct vertices whose positions each frame prescribes, ``H >= 2`` (a similarity
        is fixed by two points). Every part of the mesh must be pinned by two of them,
        directly or through the parts it shares a vertex with.
    handle_weight : float, optional
        ``None`` (default): handles are hard constraints. A positive ``w``: handles are
        soft, each adding ``w * |v - h|^2`` to both energies.

    Raises
    ------
    InputError
        Malformed arrays, out-of-range or duplicate indices, non-finite values.
    GeometryError
        A degenerate rest triangle (the message names it).
    NumericalError
        The handles leave part of the mesh free to rotate or scale (the message names
        its size and a vertex in it).
    """

    def __init__(
        self,
        rest_vertices: ArrayLike,
        triangles: ArrayLike,
        handle_indices: ArrayLike,
        *,
        handle_weight: float | None = None,
    ) -> None:
        rest = _floats(rest_vertices, "rest_vertices", "(V, 2)", (2,))
        if rest.shape[0] == 0:
            raise InputError("rest_vertices is empty")
        n_v = rest.shape[0]
        tris = _indices(triangles, "triangles", "(T, 3)", 2, n_v)
        if tris.shape[0] == 0:
            raise InputError("triangles is empty")
        rep = (tris[:, 0] == tris[:, 1]) | (tris[:, 1] == tris[:, 2]) | (tris[:, 0] == tris[:, 2])
        if rep.any():
            t = int(np.argmax(rep))
            raise InputError(f"triangles {t} repeats a vertex: {tris[t].tolist()}")
        handles = _indices(handle_indices, "handle_indices", "(H,)", 1, n_v)
        if handles.shape[0] < 2:
            raise InputError(
                "at least 2 handles are needed (a similarity is fixed by two points), "
                f"got {handles.shape[0]}"
            )
        uniq, counts = np.unique(handles, return_counts=True)
        if (counts > 1).any():
            v = int(uniq[np.argmax(counts > 1)])
            again = np.flatnonzero(handles == v)
            raise InputError(
                f"handle_indices {int(again[1])} repeats vertex {v} (also handle {int(again[0])})"
            )
        if handle_weight is not None:
            w = float(handle_weight)
            if not (np.isfinite(w) and w > 0.0):
                raise InputError(f"handle_weight must be positive and finite, got {w}")
            handle_weight = w
        check_rest_triangles(rest, tris)
        self._core = _core.Deformer(rest, tris, handles, handle_weight)

    @property
    def n_vertices(self) -> int:
        """The number of vertices ``V``."""
        return self._core.n_vertices

    @property
    def n_triangles(self) -> int:
        """The number of triangles ``T``."""
        return self._core.n_triangles

    @property
    def handle_indices(self) -> NDArray[np.int64]:
        """(H,) int array: the handle vertices, in the order positions are given."""
        return self._core.handle_indices

    @property
    def handle_weight(self) -> float | None:
        """``None`` for hard handles, else the soft-handle weight."""
        return self._core.handle_weight

    def _handles(self, value: ArrayLike, batch: bool) -> NDArray[np.float64]:
        h = self._core.handle_indices.shape[0]
        shape = f"(F, {h}, 2)" if batch else f"({h}, 2)"
        lead = 2 if batch else 1
        arr = np.asarray(value)
        if arr.ndim != lead + 1 or arr.shape[-2:] != (h, 2):
            raise InputError(f"handle_positions must have shape {shape}, got {arr.shape}")
        return _floats(arr, "handle_positions", shape, (2,), lead, "point")

    def _targets(self, value: ArrayLike, name: str, frames: int | None) -> NDArray[np.float64]:
        t = self.n_triangles
        want = (t, 3, 2) if frames is None else (frames, t, 3, 2)
        shape = str(want).replace(",)", ")")
        arr = np.asarray(value)
        if arr.shape != want:
            raise InputError(f"{name} must have shape {shape}, got {arr.shape}")
        lead = 1 if frames is None else 2
        return _floats(arr, name, shape, (3, 2), lead, "triangle")

    def solve(
        self, handle_positions: ArrayLike, target_triangles: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Deform for one frame.

        Parameters
        ----------
        handle_positions : (H, 2) float array
            Where the handles go, in the order of :attr:`handle_indices`.
        target_triangles : (T, 3, 2) float array, optional
            ``None``: ARAP, fitting the rest triangles (§6). Given: ASAP (§7), fitting
            these per-frame targets ``f'`` (vertex order as in ``triangles``) by rotation
            and translation, so their size and shape are honoured.

        Returns
        -------
        (V, 2) float array
            The deformed vertices ``D``.
        """
        q = self._handles(handle_positions, batch=False)
        if target_triangles is None:
            return self._core.solve(q)
        return self._core.solve(q, self._targets(target_triangles, "target_triangles", None))

    def solve_many(
        self, handle_positions: ArrayLike, targets: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Deform many frames in one call (the GIL is released meanwhile).

        Parameters
        ----------
        handle_positions : (F, H, 2) float array
        targets : (F, T, 3, 2) float array, optional
            Per-frame ASAP targets; ``None`` for ARAP.

        Returns
        -------
        (F, V, 2) float array
            Frame ``f`` equals ``solve(handle_positions[f], targets[f])``.
        """
        q = self._handles(handle_positions, batch=True)
        if targets is None:
            return self._core.solve_many(q)
        return self._core.solve_many(q, self._targets(targets, "targets", q.shape[0]))

    def intermediate(self, handle_positions: ArrayLike) -> NDArray[np.float64]:
        """(V, 2) float array: step 1's intermediate shape ``I`` (paper Fig. 4 (b))."""
        q = self._handles(handle_positions, batch=False)
        return self._core.intermediate(q)

    def __repr__(self) -> str:
        kind = "hard" if self.handle_weight is None else f"soft, weight {self.handle_weight:g}"
        return (
            f"Deformer({self.n_vertices} vertices, {self.n_triangles} triangles, "
            f"{self.handle_indices.shape[0]} handles, {kind})"
        )


class Untangler:
    """Fold repair of deformed frames by local vertex moves (Freitag & Plassmann 2000).

    ARAP and ASAP minimise a least-squares energy; where hard handles crowd (a crease at
    the armpit, shoulders seen edge-on, a knee bent double) the minimiser turns some
    triangles over and the renderer draws their texture twice. A triangle is *folded*
    when its signed area, with the orientation it has in the rest mesh, is at most
    ``trigger`` times its rest area. :meth:`apply` moves the free corners of folded
    triangles, one vertex at a time, to the nearest position where all of that vertex's
    triangles keep ``margin`` of their rest area; where no such position exists the
    crowded neighbourhood is first spread out (each vertex towards the centre of its
    star's kernel). Folds these moves leave (a star collapsed onto its handles, whose
    neighbours are folded too) are re-placed jointly with two rings around them, by the
    foldover-free energy of Garanzha et al. 2021 within 0.85 of each vertex's
    longest rest edge of where the deformer put it (regions of up to 56 free vertices, a
    bounded amount of work per frame: folds of whole limbs, as where a front drawing turns
    sideways, are left and counted). Fixed vertices (the handles) never
    move and vertices away from folds are returned bit for bit. Runs in Rust with the GIL
    released.

    Parameters
    ----------
    rest_vertices : (V, 2) float array
        The rest mesh; it fixes each triangle's orientation.
    triangles : (T, 3) int array
    fixed : (H,) int array
        Vertices that never move (a :class:`Deformer`'s ``handle_indices``).
    trigger, margin : float, optional
        Folded below ``trigger`` (default ``1e-3``) of the rest area; repaired to
        ``margin`` (default ``0.05``).
    max_sweeps : int, optional
        Sweeps per frame at most (default 60).
    """

    def __init__(
        self,
        rest_vertices: ArrayLike,
        triangles: ArrayLike,
        fixed: ArrayLike,
        *,
        trigger: float = 1e-3,
        margin: float = 0.05,
        max_sweeps: int = 60,
    ) -> None:
        rest = _floats(rest_vertices, "rest_vertices", "(V, 2)", (2,), 1, "vertex")
        n_v = rest.shape[0]
        tris = _indices(triangles, "triangles", "(T, 3)", 2, n_v)
        fixed_idx = _indices(fixed, "fixed", "(H,)", 1, n_v)
        if int(max_sweeps) < 1:
            raise InputError(f"max_sweeps must be at least 1, got {max_sweeps}")
        self._core = _core.Untangler(
            rest, tris, fixed_idx, float(trigger), float(margin), int(max_sweeps)
        )

    @property
    def n_vertices(self) -> int:
        """Number of vertices ``V``."""
        return self._core.n_vertices

    def apply(self, vertices: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Repair the folds of one frame ``(V, 2)`` or of frames ``(F, V, 2)``.

        Returns
        -------
        vertices : float array, the input's shape
            The repaired frame(s); the input is not modified.
        stats : (4,) or (F, 4) int array
            Per frame: folded triangles before, folded triangles left (0 unless a folded
            triangle has three fixed corners or the sweeps ran out), vertex moves, sweeps.
        """
        arr = np.asarray(vertices)
        single = arr.ndim == 2
        n = self.n_vertices
        if arr.ndim not in (2, 3) or arr.shape[-2:] != (n, 2):
            raise InputError(
                f"vertices must have shape (V, 2) or (F, V, 2) with V = {n}, got {arr.shape}"
            )
        v = _floats(arr[None] if single else arr, "vertices", "(F, V, 2)", (2,), 2, "vertex")
        out, stats = self._core.apply_many(np.ascontiguousarray(v))
        return (out[0], stats[0]) if single else (out, stats)

    def __repr__(self) -> str:
        return f"Untangler({self.n_vertices} vertices)"


def check_rest_triangles(rest: NDArray[np.float64], tris: NDArray[np.int64]) -> None:
    """Raise :class:`GeometryError` naming the first rest triangle the deformer refuses.

    Parameters
    ----------
    rest : (V, 2) float array
    tris : (T, 3) int array

    Notes
    -----
    The thresholds are the Rust core's: a triangle is degenerate when twice its area is at
    most 1e-12 of its longest edge squared, or that edge at most 1e-9 of the mesh's diagonal.
    """
    p = rest[tris]  # (T, 3, 2)
    used = rest[np.unique(tris)]
    diagonal = float(np.hypot(*(used.max(axis=0) - used.min(axis=0))))
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    cross = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    edges = p - np.roll(p, -1, axis=1)
    longest2 = (edges**2).sum(axis=2).max(axis=1)
    bad = (cross <= _SLIVER * longest2) | (np.sqrt(longest2) <= _TINY * diagonal)
    if bad.any():
        t = int(np.argmax(bad))
        raise GeometryError(
            f"rest triangle {t} (vertices {tris[t].tolist()}) is degenerate: its area is zero "
            "or negligible relative to its edges or to the mesh"
        )
