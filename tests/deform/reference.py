"""A slow, independent scipy reference of the two-step ARAP / ASAP deformer.

Written straight from Igarashi, Moscovich & Hughes (2005) §4 and Hornung et al. (2007)
§6–§7, sharing nothing with the Rust solver but the maths:

* step 1 stacks the residual rows of every (triangle, corner) similarity term into one
  sparse least-squares matrix over *blocked* unknowns ``[x_0..x_V-1, y_0..y_V-1]`` (the
  Rust core interleaves them), using the clockwise ``R90`` of Igarashi's paper (the core
  uses the counter-clockwise one; the energy is the same);
* step 2a fits each source triangle with an SVD (Kabsch, reflections excluded) instead of
  the closed-form angle;
* step 2b stacks one residual row per triangle edge against the *positioned* fitted
  triangles;
* the normal equations are solved with SuperLU (``factorized`` once when prefactored, or
  ``spsolve`` per frame for the naive figure).

Hard handles are eliminated by splitting the columns; soft handles add ``sqrt(w)`` rows.
Unreferenced vertices stay at rest (or at their handle), as in the core.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import factorized, spsolve

CORNERS = np.array([(0, 1, 2), (1, 2, 0), (2, 0, 1)])
EDGES = np.array([(0, 1), (1, 2), (2, 0)])


def _similarity_rows(rest: np.ndarray, tris: np.ndarray) -> sp.csr_matrix:
    """The (6T, 2V) residual matrix of Igarashi 2005 §4.1 on blocked coordinates."""
    n_v = rest.shape[0]
    a, b, c = (tris[:, CORNERS[:, k]].reshape(-1) for k in range(3))  # (3T,)
    e = rest[b] - rest[a]
    d = rest[c] - rest[a]
    n2 = (e**2).sum(axis=1)
    r90e = np.stack([e[:, 1], -e[:, 0]], axis=1)  # clockwise quarter turn
    x = (d * e).sum(axis=1) / n2
    y = (d * r90e).sum(axis=1) / n2
    m = a.shape[0]
    one = np.ones(m)
    # r = v_c - v_a - x (v_b - v_a) - y R90 (v_b - v_a),  R90 (u, w) = (w, -u)
    rows_x = np.repeat(np.arange(m) * 2, 5)
    cols_x = np.stack([c, a, b, n_v + b, n_v + a], axis=1).reshape(-1)
    vals_x = np.stack([one, x - 1.0, -x, -y, y], axis=1).reshape(-1)
    rows_y = np.repeat(np.arange(m) * 2 + 1, 5)
    cols_y = np.stack([n_v + c, n_v + a, n_v + b, b, a], axis=1).reshape(-1)
    vals_y = np.stack([one, x - 1.0, -x, y, -y], axis=1).reshape(-1)
    return sp.csr_matrix(
        (
            np.concatenate([vals_x, vals_y]),
            (np.concatenate([rows_x, rows_y]), np.concatenate([cols_x, cols_y])),
        ),
        shape=(2 * m, 2 * n_v),
    )


def _edge_rows(tris: np.ndarray, n_v: int) -> sp.csr_matrix:
    """The (3T, V) residual matrix of step 2b: row (t, i->j) is v_i - v_j."""
    i = tris[:, EDGES[:, 0]].reshape(-1)
    j = tris[:, EDGES[:, 1]].reshape(-1)
    m = i.shape[0]
    rows = np.repeat(np.arange(m), 2)
    cols = np.stack([i, j], axis=1).reshape(-1)
    vals = np.tile([1.0, -1.0], m)
    return sp.csr_matrix((vals, (rows, cols)), shape=(m, n_v))


def fit_rigid(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(T, 3, 2): each source triangle moved rigidly onto its target (Kabsch by SVD)."""
    ps = source - source.mean(axis=1, keepdims=True)
    cq = target.mean(axis=1, keepdims=True)
    h = np.einsum("tki,tkj->tij", ps, target - cq)  # sum_k p_k q_k^T
    u, _, vt = np.linalg.svd(h)
    det = np.linalg.det(np.einsum("tji,tkj->tik", vt, u))  # det(V U^T)
    fix = np.ones((len(h), 2))
    fix[:, 1] = np.sign(det)
    fix[fix == 0] = 1.0
    rot = np.einsum("tji,tj,tkj->tik", vt, fix, u)  # V diag(1, d) U^T
    return np.einsum("tij,tkj->tki", rot, ps) + cq


class _Solver:
    """min |A_f u + A_h q - b|^2 (+ soft rows) for the free unknowns u."""

    def __init__(self, a: sp.csr_matrix, free: np.ndarray, fixed: np.ndarray, prefactor: bool):
        a = a.tocsc()
        self.a_f = a[:, free]
        self.a_h = a[:, fixed]
        self.normal = (self.a_f.T @ self.a_f).tocsc()
        self.prefactor = prefactor
        self._solve = factorized(self.normal) if prefactor else None

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        if self._solve is not None:
            if rhs.ndim == 1:
                return self._solve(rhs)
            return np.stack([self._solve(col) for col in rhs.T], axis=1)
        out = spsolve(self.normal, rhs)
        return out.reshape(rhs.shape)


class ScipyDeformer:
    """The reference deformer; same contract as ``charanim.Deformer``."""

    def __init__(
        self,
        rest: np.ndarray,
        triangles: np.ndarray,
        handles: np.ndarray,
        handle_weight: float | None = None,
        prefactor: bool = True,
    ) -> None:
        self.rest = np.asarray(rest, dtype=float)
        self.tris = np.asarray(triangles, dtype=np.int64)
        self.handles = np.asarray(handles, dtype=np.int64)
        self.weight = handle_weight
        n_v = self.rest.shape[0]
        referenced = np.zeros(n_v, bool)
        referenced[self.tris.reshape(-1)] = True
        is_handle = np.zeros(n_v, bool)
        is_handle[self.handles] = True
        soft = handle_weight is not None
        free = referenced & (soft | ~is_handle)
        self.free = np.flatnonzero(free)
        hard = self.handles if not soft else self.handles[:0]
        self.hard = hard
        a1 = _similarity_rows(self.rest, self.tris)
        a2 = _edge_rows(self.tris, n_v)
        if soft:
            # sqrt(w) (v_h - q_h) rows, handle h on column v_h (x) / V + v_h (y).
            s = np.sqrt(handle_weight)
            h = len(self.handles)
            sel = sp.csr_matrix((np.full(h, s), (np.arange(h), self.handles)), shape=(h, n_v))
            a1 = sp.vstack([a1, sp.block_diag([sel, sel])]).tocsr()
            a2 = sp.vstack([a2, sel]).tocsr()
        self.step1 = _Solver(
            a1,
            np.concatenate([self.free, n_v + self.free]),
            np.concatenate([hard, n_v + hard]),
            prefactor,
        )
        self.step2 = _Solver(a2, self.free, hard, prefactor)
        self.n_rows1 = a1.shape[0] - (2 * len(self.handles) if soft else 0)
        self.n_rows2 = a2.shape[0] - (len(self.handles) if soft else 0)

    def _place(self, values: np.ndarray, q: np.ndarray) -> np.ndarray:
        out = self.rest.copy()
        out[self.free] = values
        out[self.handles] = np.where(
            np.isin(self.handles, self.free)[:, None], out[self.handles], q
        )
        return out

    def intermediate(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        n_f = len(self.free)
        b = np.zeros(self.step1.a_f.shape[0])
        if self.weight is not None:
            h = len(self.handles)
            s = np.sqrt(self.weight)
            b[self.n_rows1 : self.n_rows1 + h] = s * q[:, 0]
            b[self.n_rows1 + h :] = s * q[:, 1]
            rhs = self.step1.a_f.T @ b
        else:
            hq = np.concatenate([q[:, 0], q[:, 1]])
            rhs = -(self.step1.a_f.T @ (self.step1.a_h @ hq))
        u = self.step1.solve(rhs)
        return self._place(np.stack([u[:n_f], u[n_f:]], axis=1), q)

    def solve(self, q: np.ndarray, targets: np.ndarray | None = None) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        inter = self.intermediate(q)
        source = self.rest[self.tris] if targets is None else np.asarray(targets, dtype=float)
        fitted = fit_rigid(source, inter[self.tris])  # (T, 3, 2)
        d = fitted[:, EDGES[:, 0]] - fitted[:, EDGES[:, 1]]  # (T, 3, 2)
        b = d.reshape(-1, 2)
        if self.weight is not None:
            b = np.concatenate([b, np.sqrt(self.weight) * q])
            rhs = self.step2.a_f.T @ b
        else:
            rhs = self.step2.a_f.T @ (b - self.step2.a_h @ q)
        return self._place(self.step2.solve(rhs), q)
