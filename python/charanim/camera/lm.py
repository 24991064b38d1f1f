"""A batched Levenberg-Marquardt solver: many small least-squares problems at once (paper §5).

Every problem ``b`` has its own parameters, damping ``λ_b`` and accept/reject decision; one
iteration does the work of all still-running problems with array operations and one batched
``np.linalg.solve``. Residuals come in groups of two (the x and y error of one joint), so that a
robust loss can weight each joint by its pixel distance (iteratively reweighted least squares).
An optional prior adds plain (not robustified) residuals on the parameters, which may also
depend on the data cost (the camera fit's focal-length prior is relative to it); they enter
the cost but not the plain squared error ``sq``.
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

#: ``prior(params (B, n), data (B,), data_grad (B, n) or None)
#: -> (rp (B, m), Jp (B, n, m) or None)``: extra residuals and their Jacobian, added to the cost
#: as ``Σ rp²`` (no robust loss). ``data`` is the data cost ``D = Σ_j ρ(|r_j|²)`` and
#: ``data_grad`` is ``∇D / 2 = Σ_j ρ'_j J_jᵀ r_j`` (zero in fixed columns), for priors that
#: depend on ``D``; the Jacobian is wanted only when ``data_grad`` is given.
PriorFn = Callable[[F64, F64, F64 | None], tuple[F64, F64 | None]]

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
        ``Σ_j ρ(|r_j|²) + Σ rp²`` at ``params`` (inf where a joint is behind the camera), with
        ``rp`` the prior's residuals (none without a prior).
    sq : (B,) float array
        Plain ``Σ_j |r_j|²`` at ``params`` (the prior left out).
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


def _evaluate(fun, params, index, loss, scale, min_depth, jacobian, prior=None):
    r, jac, depth = fun(params, index, jacobian)
    s2 = r[:, 0] * r[:, 0] + r[:, 1] * r[:, 1]
    valid = np.all(depth > min_depth[index, None], axis=1) & np.all(np.isfinite(s2), axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        rho, w = robust(loss, s2, scale)
        data = np.where(valid, rho.sum(axis=1), np.inf)
        cost = data
        if prior is not None:
            rp, _ = prior(params, data, None)
            cost = data + np.sum(rp * rp, axis=1)
            cost = np.where(np.isfinite(cost), cost, np.inf)
        sq = np.where(valid, s2.sum(axis=1), np.inf)
    return r, jac, w, data, cost, sq


def start(
    fun: ResidualFn,
    params: F64,
    *,
    loss: str = "linear",
    scale: float = 1.0,
    min_depth: F64,
    index: NDArray[np.intp] | None = None,
    lam0: float = 1e-3,
    prior: PriorFn | None = None,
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
    prior : callable, optional
        Extra residuals added to the cost, outside the robust loss and left out of ``sq`` (see
        :data:`PriorFn`).
    """
    B = len(params)
    idx = np.arange(B) if index is None else index
    _, _, _, _, cost, sq = _evaluate(fun, params, idx, loss, scale, min_depth, False, prior)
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
    prior: PriorFn | None = None,
) -> LMState:
    """Run at most ``max_iter`` more iterations on every unfinished problem of ``state``.

    The step solves ``(H + λ diag(H)) δ = -g`` with ``H = Σ w Jᵀ J + Jpᵀ Jp`` and
    ``g = Σ w Jᵀ r + Jpᵀ rp`` (``rp``, ``Jp``: the prior's, if any) over the ``free``
    parameters (Marquardt's scaling, so the parameters' units do not matter); ``λ`` follows
    Nielsen's gain-ratio rule. A step that puts any joint at depth ``<= min_depth`` is rejected
    like one that increases the cost.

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
    prior : callable, optional
        See :func:`start`; pass the same one.
    """
    if index is None:
        index = np.arange(len(state.params))
    n_free = state.params.shape[1] - free
    di = np.arange(n_free)
    linear = loss == "linear"
    live = np.flatnonzero(~state.done)
    if len(live) == 0:
        return state
    r, jac, w, data, *_ = _evaluate(
        fun, state.params[live], index[live], loss, scale, min_depth, True, prior
    )
    while len(live):
        over = state.iterations[live] >= max_iter
        if np.any(over):
            state.done[live[over]] = True
            keep = ~over
            live, r, jac, w, data = live[keep], r[keep], jac[keep], w[keep], data[keep]
            if len(live) == 0:
                break
        p = state.params[live]
        L = len(live)
        Jf = jac[:, free:].reshape(L, n_free, -1)  # (L, n_free, 2J)
        JwT = Jf if linear else Jf * np.concatenate([w, w], axis=1)[:, None, :]
        H = JwT @ Jf.transpose(0, 2, 1)
        g = (JwT @ r.reshape(L, -1, 1))[..., 0]
        if prior is not None:
            g_all = np.zeros_like(p)
            g_all[:, free:] = g
            rp, Jp = prior(p, data, g_all)
            Jp = Jp[:, free:]
            H += Jp @ Jp.transpose(0, 2, 1)
            g += (Jp @ rp[..., None])[..., 0]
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
        # After the last allowed iteration of every problem only the cost at the step is used.
        last = bool(np.all(state.iterations[live] + 1 >= max_iter))
        r2, jac2, w2, data2, cost2, sq2 = _evaluate(
            fun, p_new, index[live], loss, scale, min_depth, not last, prior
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
        if last:
            state.done[live] = True
            break
        # Carry the residuals of accepted steps forward; rejected problems keep theirs.
        if np.all(accept):
            r, jac, w, data = r2, jac2, w2, data2
        else:
            r[accept] = r2[accept]
            jac[accept] = jac2[accept]
            w[accept] = w2[accept]
            data[accept] = data2[accept]
        if np.any(fin):
            keep = ~fin
            live, r, jac, w, data = live[keep], r[keep], jac[keep], w[keep], data[keep]
    return state


__all__ = ["LOSSES", "LMState", "PriorFn", "levenberg_marquardt", "robust", "start"]
