"""The batched Levenberg-Marquardt solver and its robust losses."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.camera import lm


@pytest.mark.parametrize("loss", lm.LOSSES)
def test_robust_weight_is_the_derivative_of_the_cost(loss):
    s2 = np.linspace(0.2, 30.0, 200) ** 2
    scale = 4.0
    rho, w = lm.robust(loss, s2, scale)
    h = 1e-6 * s2
    fd = (lm.robust(loss, s2 + h, scale)[0] - lm.robust(loss, s2 - h, scale)[0]) / (2 * h)
    np.testing.assert_allclose(w, fd, rtol=1e-5)
    small = s2 < 0.05 * scale**2
    np.testing.assert_allclose(rho[small], s2[small], rtol=1e-2)  # quadratic near zero


def _line_fun(x_obs, y_obs):
    """Residuals of fitting y = a x + b to many small data sets at once, as (B, 2, J) with
    the second row zero (the solver's two-per-joint layout)."""

    def fun(params, idx, jacobian=True):
        a, b = params[:, 0, None], params[:, 1, None]
        r = np.zeros((len(params), 2, x_obs.shape[1]))
        r[:, 0] = a * x_obs[idx] + b - y_obs[idx]
        depth = np.ones(r.shape[::2])
        if not jacobian:
            return r, None, depth
        jac = np.zeros((len(params), 2, 2, x_obs.shape[1]))
        jac[:, 0, 0] = x_obs[idx]
        jac[:, 1, 0] = 1.0
        return r, jac, depth

    return fun


def test_batched_lm_solves_every_problem_and_reports_iterations():
    rng = np.random.default_rng(0)
    B, J = 50, 12
    truth = rng.normal(size=(B, 2))
    x = rng.uniform(-2, 2, (B, J))
    y = truth[:, 0, None] * x + truth[:, 1, None]
    fun = _line_fun(x, y)
    min_depth = np.zeros(B)
    state = lm.start(fun, np.zeros((B, 2)), min_depth=min_depth)
    lm.levenberg_marquardt(fun, state, free=0, x_scale=np.ones((B, 2)), min_depth=min_depth,
                           max_iter=50)  # fmt: skip
    assert state.converged.all() and state.done.all()
    np.testing.assert_allclose(state.params, truth, atol=1e-8)
    assert state.iterations.max() < 50
    # One iteration only: reported, not converged.
    again = lm.start(fun, np.zeros((B, 2)), min_depth=min_depth)
    lm.levenberg_marquardt(fun, again, free=0, x_scale=np.ones((B, 2)), min_depth=min_depth,
                           max_iter=1)  # fmt: skip
    assert (again.iterations == 1).all() and not again.converged.any()


def test_fixed_columns_stay_fixed():
    rng = np.random.default_rng(1)
    B, J = 5, 10
    x = rng.uniform(-2, 2, (B, J))
    y = 3.0 * x + 1.0
    fun = _line_fun(x, y)
    p0 = np.column_stack([np.full(B, 2.0), np.zeros(B)])
    md = np.zeros(B)
    state = lm.start(fun, p0, min_depth=md)
    lm.levenberg_marquardt(fun, state, free=1, x_scale=np.ones((B, 2)), min_depth=md, max_iter=50)
    np.testing.assert_array_equal(state.params[:, 0], 2.0)
    # Best intercept for slope 2: mean(y - 2 x).
    np.testing.assert_allclose(state.params[:, 1], np.mean(y - 2 * x, axis=1), atol=1e-8)
