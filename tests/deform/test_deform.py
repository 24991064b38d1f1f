"""charanim.Deformer through the binding: invariants over a corpus of meshes and agreement
with the independent scipy reference (Igarashi et al. 2005; Hornung et al. 2007 §6–§7)."""

from __future__ import annotations

import numpy as np
import pytest
from deform_meshes import corpus, grid, handles_for
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import ScipyDeformer

import charanim
from charanim import Deformer

MESHES = corpus(large=True)
IDS = [m[0] for m in MESHES]
WEIGHTS = [None, 50.0]


def _size(v: np.ndarray) -> float:
    return float(np.hypot(*(v.max(axis=0) - v.min(axis=0))))


def _similar(p: np.ndarray, angle: float, scale: float, shift) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return scale * p @ np.array([[c, s], [-s, c]]) + np.asarray(shift)


def _random_motion(v, handles, rng, amount=0.15):
    """Handle positions: a random similarity of the rest plus per-handle noise."""
    q = _similar(v[handles], rng.uniform(-1, 1), rng.uniform(0.7, 1.3), rng.normal(size=2))
    return q + amount * _size(v) * rng.normal(size=q.shape) / np.sqrt(len(handles))


def _random_targets(v, t, rng):
    """Per-triangle targets: each rest triangle stretched, sheared and moved at random."""
    p = v[t]
    a = np.eye(2) + 0.3 * rng.normal(size=(len(t), 2, 2))
    return np.einsum("tij,tkj->tki", a, p) + rng.normal(size=(len(t), 1, 2))


@pytest.fixture(scope="module", params=MESHES, ids=IDS)
def mesh(request):
    return request.param


def test_exported():
    assert charanim.Deformer is Deformer


@pytest.mark.parametrize("weight", WEIGHTS)
def test_handles_at_rest_give_the_rest_mesh(mesh, weight):
    _, v, t, joints = mesh
    h = handles_for(v, joints, 6)
    d = Deformer(v, t, h, handle_weight=weight)
    assert np.abs(d.solve(v[h]) - v).max() < 1e-10 * _size(v)
    assert np.abs(d.solve(v[h], v[t]) - v).max() < 1e-10 * _size(v)


@pytest.mark.parametrize("weight", WEIGHTS)
def test_rigid_handle_motion_is_rigid_everywhere(mesh, weight):
    _, v, t, joints = mesh
    h = handles_for(v, joints, 5, seed=3)
    d = Deformer(v, t, h, handle_weight=weight)
    moved = _similar(v, 2.0, 1.0, [5.0, -3.0])
    assert np.abs(d.solve(moved[h]) - moved).max() < 1e-9 * _size(v)


def test_uniform_scaling_arap_keeps_size_asap_scales(mesh):
    name, v, t, _ = mesh
    # Two handles near the centre, a few edges apart: scaling them hardly stretches ARAP.
    centre = v.mean(axis=0)
    order = np.argsort(np.linalg.norm(v - centre, axis=1))
    h = np.array([order[0], order[min(12, len(order) - 1)]])
    scaled = centre + 1.4 * (v - centre)
    d = Deformer(v, t, h)
    # Two handles pin a 17k-vertex mesh loosely (condition number ~1e8): round-off of the
    # direct solve reaches ~1e-9 of the mesh's size, so allow 1e-8.
    assert np.abs(d.intermediate(scaled[h]) - scaled).max() < 1e-8 * _size(v)
    out = d.solve(scaled[h])
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    ratio = np.linalg.norm(out[e[:, 0]] - out[e[:, 1]], axis=1) / np.linalg.norm(
        v[e[:, 0]] - v[e[:, 1]], axis=1
    )
    assert abs(np.median(ratio) - 1.0) < 0.02, name
    asap = d.solve(scaled[h], scaled[t])
    assert np.abs(asap - scaled).max() < 1e-9 * _size(v)


@pytest.mark.parametrize("weight", WEIGHTS)
def test_translating_and_scaling_the_input_commutes(mesh, weight):
    _, v, t, joints = mesh
    rng = np.random.default_rng(7)
    h = handles_for(v, joints, 6, seed=5)
    q, tg = _random_motion(v, h, rng), _random_targets(v, t, rng)
    s, shift = 123.0, np.array([-4e3, 2e3])
    a = Deformer(v, t, h, handle_weight=weight)
    b = Deformer(s * v + shift, t, h, handle_weight=weight)
    tol = 1e-9 * s * _size(v)
    assert np.abs(b.solve(s * q + shift) - (s * a.solve(q) + shift)).max() < tol
    assert np.abs(b.solve(s * q + shift, s * tg + shift) - (s * a.solve(q, tg) + shift)).max() < tol


@pytest.mark.parametrize("weight", WEIGHTS)
def test_agrees_with_the_scipy_reference(mesh, weight):
    _, v, t, joints = mesh
    rng = np.random.default_rng(11)
    h = handles_for(v, joints, 8, seed=9)
    d = Deformer(v, t, h, handle_weight=weight)
    ref = ScipyDeformer(v, t, h, handle_weight=weight)
    tol = 1e-9 * _size(v)
    for _ in range(2):
        q = _random_motion(v, h, rng)
        np.testing.assert_allclose(d.intermediate(q), ref.intermediate(q), rtol=0, atol=tol)
        np.testing.assert_allclose(d.solve(q), ref.solve(q), rtol=0, atol=tol)
        tg = _random_targets(v, t, rng)
        np.testing.assert_allclose(d.solve(q, tg), ref.solve(q, tg), rtol=0, atol=tol)


def test_solve_many_equals_stacked_solves(mesh):
    _, v, t, joints = mesh
    rng = np.random.default_rng(13)
    h = handles_for(v, joints, 4, seed=2)
    d = Deformer(v, t, h)
    q = np.stack([_random_motion(v, h, rng) for _ in range(3)])
    tg = np.stack([_random_targets(v, t, rng) for _ in range(3)])
    many = d.solve_many(q)
    assert many.shape == (3, len(v), 2) and many.dtype == np.float64
    np.testing.assert_array_equal(many, np.stack([d.solve(x) for x in q]))
    np.testing.assert_array_equal(
        d.solve_many(q, tg), np.stack([d.solve(x, y) for x, y in zip(q, tg, strict=True)])
    )


def test_properties_and_inputs_left_alone():
    v, t = grid(6, 5)
    h = np.array([0, 29, 14], dtype=np.int32)
    d = Deformer(v.tolist(), t.astype(np.uint32), h)
    assert (d.n_vertices, d.n_triangles) == (30, 40)
    np.testing.assert_array_equal(d.handle_indices, [0, 29, 14])
    assert d.handle_indices.dtype == np.int64 and d.handle_weight is None
    assert "30 vertices" in repr(d) and "hard" in repr(d)
    assert Deformer(v, t, h, handle_weight=2).handle_weight == 2.0
    # Fortran-ordered and strided inputs are accepted, float32 converted.
    q = np.asfortranarray(v[h].astype(np.float32))
    np.testing.assert_allclose(d.solve(q), v, atol=1e-5)
    tg = np.repeat(v[t], 2, axis=2)[:, :, ::2]
    np.testing.assert_allclose(d.solve(v[h], tg), v, atol=1e-12)


def test_unreferenced_vertices_stay_at_rest():
    v, t = grid(5, 5)
    v = np.concatenate([v, [[100.0, 100.0], [-50.0, 0.0]]])
    d = Deformer(v, t, [0, 24, 26])
    out = d.solve([[1.0, 1.0], [5.0, 5.0], [7.0, 8.0]])
    np.testing.assert_array_equal(out[25:], [[100.0, 100.0], [7.0, 8.0]])


@settings(max_examples=25, deadline=None)
@given(
    nx=st.integers(2, 7),
    ny=st.integers(2, 7),
    n_handles=st.integers(2, 6),
    seed=st.integers(0, 2**32 - 1),
    soft=st.booleans(),
    asap=st.booleans(),
)
def test_small_meshes_agree_with_the_reference(nx, ny, n_handles, seed, soft, asap):
    rng = np.random.default_rng(seed)
    v, t = grid(nx, ny, jitter=0.3, seed=seed)
    h = rng.choice(len(v), size=min(n_handles, len(v)), replace=False)
    weight = float(rng.uniform(0.5, 100.0)) if soft else None
    q = v[h] + rng.normal(size=(len(h), 2))
    tg = _random_targets(v, t, rng) if asap else None
    got = Deformer(v, t, h, handle_weight=weight).solve(q, tg)
    want = ScipyDeformer(v, t, h, handle_weight=weight).solve(q, tg)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * (1 + np.abs(want).max()))
