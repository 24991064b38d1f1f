"""The staged search of the camera fit (:mod:`charanim.camera.fit`): every frame and start of a
clip solved as batches by Levenberg-Marquardt (:mod:`charanim.camera.lm`), dropping hopeless
candidates early (:func:`_solve`), and the focal-factor prior."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from charanim.camera import lm
from charanim.camera.model import (
    N_PARAMS,
    base_focal,
    principal_point,
    residuals_and_jacobian,
)
from charanim.camera.starts import start_parameters

F64 = NDArray[np.float64]

#: Starts per frame (the best after the closed-form placement) that get a coarse pass ...
COARSE_STARTS = 2
#: ... of this many iterations.
COARSE_ITERATIONS = 3
#: After the coarse pass, this fraction of the frames (at least RANK_MIN_FRAMES), those of
#: least cost, is ranked by running its best start on ...
RANK_FRACTION = 0.25
RANK_MIN_FRAMES = 16
#: ... with this iteration limit and these tolerances.
RANK_ITERATIONS = 15
RANK_TOL = {"xtol": 1e-6, "ftol": 1e-4, "gtol": 1e-6}
#: Frames whose every start is also tried ...
REFINE_FRAMES = 4
#: ... for this many iterations (at the loose tolerance) ...
EXPLORE_ITERATIONS = 12
#: ... and candidates (frame, start) that are run to full convergence: they run together,
#: so a few more cost little, and neighbouring frames of a nearly still pose, which the loose
#: tolerance ranks by how far each got along a slow valley (of the focal factor), all get there.
POLISH = 5
#: A step that brings a joint closer to the camera plane than this fraction of the
#: skeleton's bounding-box diagonal is rejected.
MIN_DEPTH = 1e-3


@dataclass
class _Best:
    params: F64  # (7,)
    frame: int
    cost: float
    sq: float
    converged: bool
    iterations: int
    frame_sq: F64  # (F,)


def _solve(
    obs: F64,
    X: F64,
    width: float,
    height: float,
    fov0: float,
    fixed_fov: bool,
    loss: str,
    scale: float,
    yaw_starts: int,
    max_iter: int,
    exhaustive: bool = False,
    focal_prior: float = 0.0,
    coarse_starts: int = COARSE_STARTS,
) -> _Best:
    """Batched LM over (frame, start) pairs; ``obs (J, 2)``, ``X (F, J, 3)``.

    1. every (frame, start) pair -- ``yaw_starts`` yaws and the affine start -- is completed
       in closed form (:func:`start_parameters`) and ranked by its weak-perspective cost;
    2. the best ``coarse_starts`` starts of every frame get ``COARSE_ITERATIONS`` iterations;
    3. the best of those per frame runs on to a loose tolerance (``RANK_TOL``), which ranks
       the frames (``frame_rms_px``);
    4. every other start of the ``REFINE_FRAMES`` best frames is run to the loose tolerance;
    5. the ``POLISH`` best (frame, start) candidates run to full convergence, and the best
       of them is the answer.

    With ``exhaustive`` every (frame, start) pair runs to full convergence instead.
    """
    F = X.shape[0]
    S = yaw_starts + 1  # and the affine start
    delta0 = base_focal(width, fov0)
    pp = principal_point(width, height)

    # With the prior, the focal factor starts at its centre: φ across the picture's longer side
    # (see fit_camera); without it at the paper's f = 1.
    with_prior = focal_prior > 0 and not fixed_fov
    f0 = max(width, height) / width if with_prior else 1.0
    p0, wp_cost, frame_of, diag_b = start_parameters(
        obs, X, delta0, pp, yaw_starts, f0, affine=True
    )
    x_scale = np.ones((F * S, N_PARAMS))
    x_scale[:, 4:7] = diag_b[:, None]
    min_depth = MIN_DEPTH * diag_b
    free = 1 if fixed_fov else 0

    def fun(params, idx, jacobian=True):
        return residuals_and_jacobian(params, X[frame_of[idx]], obs, delta0, pp, jacobian)

    prior = _focal_prior(focal_prior, f0) if with_prior else None
    opts = {"free": free, "min_depth": min_depth, "loss": loss, "scale": scale, "prior": prior}

    def run(idx, state, max_it, **tol):
        if state is None:
            state = lm.start(
                fun, p0[idx], index=idx, min_depth=min_depth, loss=loss, scale=scale, prior=prior
            )
        lm.levenberg_marquardt(
            fun, state, index=idx, x_scale=x_scale[idx], max_iter=max_it, **opts, **tol
        )  # fmt: skip
        return state

    if exhaustive:
        every = np.arange(F * S)
        pool = run(every, None, max_iter)
        pool_idx = every
        polish = np.argsort(pool.cost, kind="stable")[:1]
        return _pick(pool, pool_idx, frame_of, F, int(polish[0]))

    # 2. Coarse pass over the most promising starts of every frame.
    k1 = min(coarse_starts, S)
    order = np.argsort(wp_cost.reshape(F, S), axis=1, kind="stable")[:, :k1]
    coarse_idx = (np.arange(F)[:, None] * S + order).ravel()
    coarse = run(coarse_idx, None, min(COARSE_ITERATIONS, max_iter), **RANK_TOL)
    # 3. The best of them per frame; the most promising frames go on to a loose tolerance.
    best_k = np.argmin(coarse.cost.reshape(F, k1), axis=1)
    pick = np.arange(F) * k1 + best_k
    rank = coarse.take(pick)
    rank_idx = coarse_idx[pick]
    n_rank = min(F, max(RANK_MIN_FRAMES, int(np.ceil(RANK_FRACTION * F))))
    sel = np.argsort(rank.cost, kind="stable")[:n_rank]
    sub = rank.take(sel)
    run(rank_idx[sel], sub, min(RANK_ITERATIONS, max_iter), **RANK_TOL)
    rank.put(sel, sub)
    frame_cost = rank.cost

    # 4. Every other start of the best few frames, also to the loose tolerance.
    top = np.argsort(frame_cost, kind="stable")[: min(REFINE_FRAMES, F)]
    others = (top[:, None] * S + np.arange(S)[None, :]).ravel()
    others = others[~np.isin(others, rank_idx)]
    states = [rank]
    idxs = [rank_idx]
    if len(others):
        states.append(run(others, None, min(EXPLORE_ITERATIONS, max_iter), **RANK_TOL))
        idxs.append(others)
    pool = lm.LMState.concat(states)
    pool_idx = np.concatenate(idxs)

    # 5. The best few candidates overall, to full convergence.
    polish = np.argsort(pool.cost, kind="stable")[: min(POLISH, len(pool.cost))]
    fin = pool.take(polish)
    run(pool_idx[polish], fin, max_iter)
    pool.put(polish, fin)

    return _pick(pool, pool_idx, frame_of, F, int(polish[int(np.argmin(fin.cost))]))


def _focal_prior(kappa: float, f0: float = 1.0) -> lm.PriorFn:
    """The plausibility prior on the focal factor (see :func:`fit_camera`): the residual
    ``κ u √D`` with ``u = log(f / f0)``, so that the cost becomes ``D (1 + κ² u²)``, with ``D``
    the data cost.

    Its Jacobian is ``κ (u ∇√D + √D / f e_f)`` with ``∇√D = (∇D / 2) / √D``.
    """

    def prior(params: F64, data: F64, data_grad: F64 | None) -> tuple[F64, F64 | None]:
        f = params[:, 0, None]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            u = np.log(f / f0)  # NaN for f <= 0: such a step is rejected
            sd = np.sqrt(data)[:, None]
            rp = kappa * u * sd
            if data_grad is None:
                return rp, None
            # An exact fit (D = 0) has ∇D = 0 too, and the first term vanishes.
            Jp = (kappa * u / np.where(sd > 0, sd, np.inf)) * data_grad
        Jp[:, 0] += kappa * sd[:, 0] / f[:, 0]
        return rp, Jp[..., None]

    return prior


def _pick(
    pool: lm.LMState, pool_idx: NDArray[np.intp], frame_of: NDArray[np.intp], F: int, win: int
) -> _Best:
    """The winning problem ``win`` of ``pool`` and the best squared error found per frame."""
    pool_frame = frame_of[pool_idx]
    order = np.lexsort((pool.cost, pool_frame))
    first = order[np.r_[True, pool_frame[order][1:] != pool_frame[order][:-1]]]
    frame_sq = np.full(F, np.inf)
    frame_sq[pool_frame[first]] = pool.sq[first]
    return _Best(
        params=pool.params[win].copy(),
        frame=int(pool_frame[win]),
        cost=float(pool.cost[win]),
        sq=float(pool.sq[win]),
        converged=bool(pool.converged[win]),
        iterations=int(pool.iterations[win]),
        frame_sq=frame_sq,
    )
