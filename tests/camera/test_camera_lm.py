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


@pytest.mark.parametrize("max_iter", [1, 3, 15])
def test_the_last_iteration_skips_the_jacobian_and_changes_nothing(max_iter):
    """A real camera fit's problems (the coarse pass of ad_char1 on the zombie walk): the
    Jacobian after the last allowed iteration is not computed, and every problem ends as it
    did when it was."""
    from charanim import data
    from charanim.camera.fit import start_parameters
    from charanim.camera.model import base_focal, principal_point, residuals_and_jacobian
    from charanim.joints import read_joints
    from charanim.motion import load_motion

    joints = read_joints(data.character_joints("ad_char1"))
    motion = load_motion(data.motion_path("zombie_walk_fair"))
    obs = joints.to_array()
    X = np.asarray(motion.positions)[::8]
    delta0 = base_focal(joints.width, 22.5)
    pp = principal_point(joints.width, joints.height)
    p0, _, frame_of, diag = start_parameters(obs, X, delta0, pp, 8, 1.0, affine=True)
    asked = []

    def fun(params, idx, jacobian=True, force=False):
        asked.append(jacobian)
        return residuals_and_jacobian(params, X[frame_of[idx]], obs, delta0, pp, jacobian or force)

    def always(params, idx, jacobian=True):
        return fun(params, idx, jacobian, force=True)

    x_scale = np.ones_like(p0)
    x_scale[:, 4:] = diag[:, None]
    states = []
    for f in (fun, always):
        s = lm.start(f, p0, min_depth=1e-3 * diag)
        lm.levenberg_marquardt(f, s, free=0, x_scale=x_scale, min_depth=1e-3 * diag,
                               max_iter=max_iter)  # fmt: skip
        states.append(s)
    for name in lm.LMState.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(states[0], name), getattr(states[1], name))
    assert (states[0].iterations == max_iter).any()
    assert asked[: max_iter + 2].count(False) == 2  # the start and the last step's cost only
