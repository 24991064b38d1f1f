"""The parametrised camera of paper §5: conventions, projection and the analytic Jacobian."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from charanim.camera import project
from charanim.camera.model import (
    R0,
    _rotation_reference,
    base_focal,
    camera_matrices,
    effective_fov_deg,
    euler_from_rotation,
    intrinsics,
    projection_matrix,
    residuals_and_jacobian,
    rotation,
)
from charanim.errors import InputError

W, H = 640, 480


def random_problem(rng, B=6, J=16):
    """Random cameras looking at random point clouds in front of them."""
    p = np.empty((B, 7))
    p[:, 0] = rng.uniform(0.5, 2.0, B)
    p[:, 1] = rng.uniform(-0.6, 0.6, B)
    p[:, 2] = rng.uniform(-np.pi, np.pi, B)
    p[:, 3] = rng.uniform(-0.5, 0.5, B)
    p[:, 4:] = rng.normal(size=(B, 3))
    R = rotation(p[:, 1], p[:, 2], p[:, 3])
    # Points at depth 3..6 in front of each camera.
    local = np.concatenate([rng.uniform(-1, 1, (B, J, 2)), rng.uniform(3, 6, (B, J, 1))], axis=-1)
    X = np.einsum("bji,bkj->bki", R, local) + p[:, None, 4:]
    obs = rng.uniform(0, W, (J, 2))
    return p, X, obs


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(1)
    for _ in range(20):
        p, X, obs = random_problem(rng)
        d0 = base_focal(W)
        pp = ((W - 1) / 2, (H - 1) / 2)
        _, jac, depth = residuals_and_jacobian(p, X, obs, d0, pp)
        assert np.all(depth > 0)
        for k in range(7):
            h = 1e-6 * max(1.0, abs(p[:, k]).max())
            hi, lo = p.copy(), p.copy()
            hi[:, k] += h
            lo[:, k] -= h
            fd = (
                residuals_and_jacobian(hi, X, obs, d0, pp, False)[0]
                - residuals_and_jacobian(lo, X, obs, d0, pp, False)[0]
            ) / (2 * h)
            scale = np.abs(jac[:, k]).max(axis=(1, 2), keepdims=True)
            np.testing.assert_array_less(np.abs(fd - jac[:, k]) / scale, 1e-6)


@settings(max_examples=50, deadline=None)
@given(st.floats(-1.5, 1.5), st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi))
def test_rotation_is_proper_and_matches_the_elementary_product(a, b, g):
    R = rotation(a, b, g)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R, _rotation_reference(a, b, g), atol=1e-12)
    np.testing.assert_allclose(rotation(*euler_from_rotation(R)), R, atol=1e-9)


def test_paper_start_camera_looks_down_minus_z_with_y_up():
    # α = β = γ = 0 is the paper's "R = Id": R = R0 = diag(1, -1, -1).
    np.testing.assert_array_equal(rotation(0.0, 0.0, 0.0), R0)
    *_, P = camera_matrices([1, 0, 0, 0, 0, 0, 5], W, H)
    centre = project(P, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(centre, [(W - 1) / 2, (H - 1) / 2])
    up = project(P, [0.0, 1.0, 0.0])
    right = project(P, [1.0, 0.0, 0.0])
    assert up[1] < centre[1] and up[0] == pytest.approx(centre[0])  # +Y is up the picture
    assert right[0] > centre[0]  # +X is to the right, seen from +Z
    # Yaw β = 90°: the camera on +X looking along -X sees -Z to its right.
    _, _, _, P90 = camera_matrices([1, 0, np.pi / 2, 0, 5, 0, 0], W, H)
    assert project(P90, [0.0, 0.0, -1.0])[0] > (W - 1) / 2
    # α > 0 looks down: a camera above the origin at α > 0 sees it closer to the centre.
    _, _, _, Pd = camera_matrices([1, 0.3, 0, 0, 0, 5 * np.tan(0.3), 5], W, H)
    np.testing.assert_allclose(project(Pd, [0.0, 0.0, 0.0]), [(W - 1) / 2, (H - 1) / 2])


def test_p_maps_homogeneous_points_exactly_like_the_residual():
    rng = np.random.default_rng(2)
    p, X, obs = random_problem(rng, B=4)
    d0 = base_focal(W)
    pp = ((W - 1) / 2, (H - 1) / 2)
    r, _, _ = residuals_and_jacobian(p, X, obs, d0, pp, False)
    for b in range(4):
        K, R, C, P = camera_matrices(p[b], W, H)
        np.testing.assert_allclose(P, K @ R @ np.hstack([np.eye(3), -C[:, None]]))
        np.testing.assert_allclose(project(P, X[b]) - obs, r[b].T, atol=1e-9)
        h = np.hstack([X[b], np.ones((len(X[b]), 1))]) @ P.T
        np.testing.assert_allclose(h[:, :2] / h[:, 2:], project(P, X[b]))


def test_intrinsics_follow_paper_eq_2():
    K = intrinsics(W, H)
    delta = W / (2 * np.tan(np.pi / 16))  # φ = π/8, f = 1
    np.testing.assert_allclose(K, [[delta, 0, 319.5], [0, delta, 239.5], [0, 0, 1]])
    np.testing.assert_allclose(intrinsics(W, H, 2.0)[0, 0], 2 * delta)
    assert effective_fov_deg(1.0) == pytest.approx(22.5)
    assert effective_fov_deg(1.0, 40.0) == pytest.approx(40.0)
    f = base_focal(W, 22.5) / base_focal(W, 60.0)
    assert effective_fov_deg(1 / f) == pytest.approx(60.0)


def test_projection_matrix_and_project_validate_shapes():
    P = projection_matrix(np.eye(3), np.eye(3), np.zeros(3))
    np.testing.assert_allclose(project(P, [[1.0, 2.0, 4.0]]), [[0.25, 0.5]])
    with pytest.raises(InputError, match=r"P must have shape \(3, 4\), got \(3, 3\)"):
        project(np.eye(3), [[1.0, 2.0, 3.0]])
    with pytest.raises(InputError, match=r"X must have shape \(\.\.\., 3\), got \(2,\)"):
        project(P, [1.0, 2.0])
