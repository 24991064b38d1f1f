"""A batched Levenberg-Marquardt solver: many small least-squares problems at once (paper §5).

Every problem ``b`` has its own parameters, damping ``λ_b`` and accept/reject decision; one
iteration does the work of all still-running problems with array operations and one batched
``np.linalg.solve``. Residuals come in groups of two (the x and y error of one joint), so that a
robust loss can weight each joint by its pixel distance (iteratively reweighted least squares).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

#: ``fun(params (B, n), index (B,) int, jacobian: bool)
#: -> (r (B, 2, J), Jac (B, n, 2, J) or None, depth (B, J))``.
ResidualFn = Callable[[F64, NDArray[np.intp], bool], tuple[F64, F64 | None, F64]]

LOSSES = ("linear", "huber", "soft_l1")


def robust(loss: str, s2: F64, scale: float) -> tuple[F64, F64]:
    """Robust cost ``ρ`` and IRLS weight ``ρ'`` of squared joint errors.

    Parameters
    ----------
    loss : {"linear", "huber", "soft_l1"}
    s2 : (...) float array
        Squared pixel distance of each joint.
    scale : float
        Pixel distance where the loss turns robust.

    Returns
    -------
    rho, weight : (...) float arrays
        ``rho(s2)`` (equal to ``s2`` for small errors) and ``d rho / d s2``.
    """
    if loss == "linear":
        return s2, np.ones_like(s2)
    z = s2 / (scale * scale)
    if loss == "huber":
        e = np.sqrt(z)
        big = z > 1.0
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = np.where(big, 2.0 * e - 1.0, z)
            w = np.where(big, 1.0 / e, 1.0)
    elif loss == "soft_l1":
        t = np.sqrt(1.0 + z)
        rho = 2.0 * (t - 1.0)
        w = 1.0 / t
    else:  # pragma: no cover - validated by the caller
        raise ValueError(loss)
    return rho * (scale * scale), w


@dataclass
class LMState:
    """The state of a batch of LM problems, updated in place by :func:`levenberg_marquardt`.

    Attributes
    ----------
    params : (B, n) float array
    cost : (B,) float array
        ``Σ_j ρ(|r_j|²)`` at ``params`` (inf where a joint is behind the camera).
    sq : (B,) float array
        Plain ``Σ_j |r_j|²`` at ``params``.
    lam : (B,) float array
        Damping.
    nu : (B,) float array
        Damping growth factor (Nielsen's rule).
    iterations : (B,) int array
    converged : (B,) bool array
    done : (B,) bool array
        Finished (converged or given up).
    """

    params: F64
    cost: F64
    sq: F64
    lam: F64
    nu: F64
    iterations: NDArray[np.int64]
    converged: NDArray[np.bool_]
    done: NDArray[np.bool_]

    @classmethod
    def concat(cls, states: list[LMState]) -> LMState:
        """The problems of several states, in order."""
        return cls(
            *(np.concatenate([getattr(s, n) for s in states]) for n in cls.__dataclass_fields__)
        )

    def put(self, index: NDArray[np.intp], other: LMState) -> None:
        """Overwrite the problems ``index`` with those of ``other``."""
        for n in self.__dataclass_fields__:
            getattr(self, n)[index] = getattr(other, n)

    def take(self, index: NDArray[np.intp]) -> LMState:
        """A copy of the problems ``index``, re-opened for further iterations."""
        return LMState(
            self.params[index].copy(),
            self.cost[index].copy(),
            self.sq[index].copy(),
            self.lam[index].copy(),
            self.nu[index].copy(),
            self.iterations[index].copy(),
            np.zeros(len(index), dtype=bool),
            np.zeros(len(index), dtype=bool),
        )


def _evaluate(fun, params, index, loss, scale, min_depth, jacobian):
    r, jac, depth = fun(params, index, jacobian)
    s2 = r[:, 0] * r[:, 0] + r[:, 1] * r[:, 1]
    valid = np.all(depth > min_depth[index, None], axis=1) & np.all(np.isfinite(s2), axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        rho, w = robust(loss, s2, scale)
        cost = np.where(valid, rho.sum(axis=1), np.inf)
        sq = np.where(valid, s2.sum(axis=1), np.inf)
    return r, jac, w, cost, sq, valid


def start(
    fun: ResidualFn,
    params: F64,
    *,
    loss: str = "linear",
    scale: float = 1.0,
    min_depth: F64,
    index: NDArray[np.intp] | None = None,
    lam0: float = 1e-3,
) -> LMState:
    """Evaluate the starting points of a batch of problems.

    Parameters
    ----------
    fun : callable
        ``fun(params (B, n), index (B,), jacobian: bool) -> (r, Jac, depth)`` with
        ``r : (B, 2, J)``, ``Jac : (B, n, 2, J)`` (or None) and ``depth : (B, J)``; ``index``
        says which problems of the full batch the rows are.
    params : (B, n) float array
    min_depth : (B_full,) float array
        A joint closer to the camera plane than this makes a step invalid.
    index : (B,) int array, optional
        Which rows of ``fun``'s full batch the problems are (default all).
    """
    B = len(params)
    idx = np.arange(B) if index is None else index
    _, _, _, cost, sq, _ = _evaluate(fun, params, idx, loss, scale, min_depth, False)
    return LMState(
        params=np.array(params, dtype=np.float64),
        cost=cost,
        sq=sq,
        lam=np.full(B, lam0),
        nu=np.full(B, 2.0),
        iterations=np.zeros(B, dtype=np.int64),
        converged=np.zeros(B, dtype=bool),
        done=~np.isfinite(cost),
    )


def levenberg_marquardt(
    fun: ResidualFn,
    state: LMState,
    *,
    index: NDArray[np.intp] | None = None,
    free: int,
    x_scale: F64,
    min_depth: F64,
    max_iter: int,
    loss: str = "linear",
    scale: float = 1.0,
    xtol: float = 1e-10,
    ftol: float = 1e-12,
    gtol: float = 1e-10,
    atol: float = 1e-20,
) -> LMState:
    """Run at most ``max_iter`` more iterations on every unfinished problem of ``state``.

    The step solves ``(H + λ diag(H)) δ = -g`` with ``H = Σ w Jᵀ J`` and ``g = Σ w Jᵀ r``
    over the ``free`` parameters (Marquardt's scaling, so the parameters' units do not
    matter); ``λ`` follows Nielsen's gain-ratio rule. A step that puts any joint at depth
    ``<= min_depth`` is rejected like one that increases the cost.

    A problem stops, converged, when the scaled gradient is below ``gtol`` (the cosine between
    the residual and every Jacobian column), when an accepted step lowers the cost by a relative
    ``< ftol`` (actual and predicted), when a proposed step is relatively shorter than ``xtol``
    (in units of ``x_scale``), or when the cost falls below ``atol`` (an exact fit). It stops
    unconverged after ``max_iter`` iterations in total or when the damping overflows.

    Parameters
    ----------
    fun : callable
        See :func:`start`.
    state : LMState
        Updated in place and returned.
    index : (B,) int array, optional
        Which rows of ``fun``'s full batch the problems of ``state`` are (default all).
    free : int
        First parameter column to optimise (0: all; 1: all but the first, which stays
        fixed).
    x_scale : (B, n) float array
        Typical size of each parameter, for the step-length test.
    min_depth : (B_full,) float array
    max_iter : int
        Limit on ``state.iterations``.
    """
    if index is None:
        index = np.arange(len(state.params))
    n_free = state.params.shape[1] - free
    di = np.arange(n_free)
    linear = loss == "linear"
    live = np.flatnonzero(~state.done)
    if len(live) == 0:
        return state
    r, jac, w, *_ = _evaluate(fun, state.params[live], index[live], loss, scale, min_depth, True)
    while len(live):
        over = state.iterations[live] >= max_iter
        if np.any(over):
            state.done[live[over]] = True
            keep = ~over
            live, r, jac, w = live[keep], r[keep], jac[keep], w[keep]
            if len(live) == 0:
                break
        p = state.params[live]
        L = len(live)
        Jf = jac[:, free:].reshape(L, n_free, -1)  # (L, n_free, 2J)
        JwT = Jf if linear else Jf * np.concatenate([w, w], axis=1)[:, None, :]
        H = JwT @ Jf.transpose(0, 2, 1)
        g = (JwT @ r.reshape(L, -1, 1))[..., 0]
        diag = H[:, di, di]
        cost = state.cost[live]
        # Scaled gradient test (MINPACK's gtol), also catches exact fits.
        with np.errstate(divide="ignore", invalid="ignore"):
            gnorm = np.max(np.abs(g) / (np.sqrt(diag * cost[:, None]) + 1e-300), axis=1)
        small_g = (gnorm <= gtol) | (cost <= atol)
        diag_f = np.maximum(diag, 1e-12 * np.max(diag, axis=1, keepdims=True) + 1e-300)
        lam = state.lam[live]
        A = H.copy()
        A[:, di, di] += lam[:, None] * diag_f
        try:
            step = -np.linalg.solve(A, g[..., None])[..., 0]
        except np.linalg.LinAlgError:
            step = np.zeros_like(g)
            for i in range(len(A)):  # rare: fall back to least squares per singular system
                step[i] = -np.linalg.lstsq(A[i], g[i], rcond=None)[0]
        p_new = p.copy()
        p_new[:, free:] += step
        r2, jac2, w2, cost2, sq2, _ = _evaluate(
            fun, p_new, index[live], loss, scale, min_depth, True
        )
        # Predicted decrease of the quadratic model, in the same units as cost.
        pred = -(2.0 * np.einsum("bi,bi->b", g, step) + np.einsum("bi,bij,bj->b", step, H, step))
        actual = cost - cost2
        with np.errstate(divide="ignore", invalid="ignore"):
            gain = np.where(pred > 0, actual / pred, -1.0)
        accept = np.isfinite(cost2) & (actual > 0)
        xs = x_scale[live, free:]
        step_norm = np.linalg.norm(step / xs, axis=1)
        p_norm = np.linalg.norm(p[:, free:] / xs, axis=1)
        small_x = step_norm <= xtol * (p_norm + xtol)
        with np.errstate(divide="ignore", invalid="ignore"):
            small_f = accept & (actual <= ftol * cost) & (pred <= ftol * cost)

        state.iterations[live] += 1
        # Nielsen's damping update.
        factor = np.maximum(1.0 / 3.0, 1.0 - (2.0 * np.clip(gain, 0.0, 1.0) - 1.0) ** 3)
        new_lam = np.where(accept, lam * factor, lam * state.nu[live])
        state.nu[live] = np.where(accept, 2.0, state.nu[live] * 2.0)
        state.lam[live] = new_lam
        acc = live[accept]
        state.params[acc] = p_new[accept]
        state.cost[acc] = cost2[accept]
        state.sq[acc] = sq2[accept]

        conv = small_g | small_x | small_f | (accept & (cost2 <= atol))
        stuck = ~conv & (new_lam > 1e16)
        fin = conv | stuck
        state.converged[live[conv]] = True
        state.done[live[fin]] = True
        # Carry the residuals of accepted steps forward; rejected problems keep theirs.
        if np.all(accept):
            r, jac, w = r2, jac2, w2
        else:
            r[accept] = r2[accept]
            jac[accept] = jac2[accept]
            w[accept] = w2[accept]
        if np.any(fin):
            keep = ~fin
            live, r, jac, w = live[keep], r[keep], jac[keep], w[keep]
    return state


__all__ = ["LOSSES", "LMState", "levenberg_marquardt", "robust", "start"]
