"""Every input charanim.Deformer rejects, with its message pinned; the Rust checks behind
the Python ones are exercised directly through charanim._core."""

from __future__ import annotations

import numpy as np
import pytest
from deform_meshes import grid

from charanim import Deformer, _core
from charanim.errors import GeometryError, InputError, NumericalError

V, T = grid(4, 4)
H = np.array([0, 15])


@pytest.mark.parametrize(
    ("rest", "tris", "handles", "kwargs", "error", "match"),
    [
        (V[:, :1], T, H, {}, InputError, r"rest_vertices must have shape \(V, 2\), got \(16, 1\)"),
        (V.astype(complex), T, H, {}, InputError, "rest_vertices must be a real numeric array"),
        (np.zeros((0, 2)), T, H, {}, InputError, "rest_vertices is empty"),
        (
            np.where(np.arange(16)[:, None] == 3, np.nan, V),
            T,
            H,
            {},
            InputError,
            "rest_vertices 3 is not finite",
        ),
        (V, T.astype(float), H, {}, InputError, "triangles must be an integer array"),
        (V, T[:, :2], H, {}, InputError, r"triangles must have shape \(T, 3\), got \(18, 2\)"),
        (V, T[:0], H, {}, InputError, "triangles is empty"),
        (
            V,
            np.where(np.arange(18)[:, None] == 2, 99, T),
            H,
            {},
            InputError,
            "triangles 2 refers to vertex .*out of range for 16 rest vertices",
        ),
        (
            V,
            np.where(np.arange(18)[:, None] == 4, -1, T),
            H,
            {},
            InputError,
            "triangles 4 refers to vertex",
        ),
        (
            V,
            np.concatenate([T, [[1, 1, 5]]]),
            H,
            {},
            InputError,
            r"triangles 18 repeats a vertex: \[1, 1, 5\]",
        ),
        (V, T, [0], {}, InputError, "at least 2 handles are needed .*got 1"),
        (V, T, [[0, 1]], {}, InputError, r"handle_indices must have shape \(H,\)"),
        (V, T, [0.0, 1.0], {}, InputError, "handle_indices must be an integer array"),
        (V, T, [0, 16], {}, InputError, "handle_indices 1 refers to vertex 16, out of range"),
        (V, T, [0, 5, 0], {}, InputError, r"handle_indices 2 repeats vertex 0 \(also handle 0\)"),
        (V, T, H, {"handle_weight": 0.0}, InputError, "handle_weight must be positive"),
        (V, T, H, {"handle_weight": float("nan")}, InputError, "handle_weight must be positive"),
    ],
)
def test_bad_construction(rest, tris, handles, kwargs, error, match):
    with pytest.raises(error, match=match):
        Deformer(rest, tris, handles, **kwargs)


@pytest.mark.parametrize(
    ("move", "match"),
    [
        ({5: [0.5, 0.0]}, r"rest triangle 0 \(vertices \[0, 1, 5\]\) is degenerate"),
        ({5: [0.5, 1e-14]}, "rest triangle 0 .* is degenerate"),
        ({1: [1e-13, 0.0], 5: [0.0, 1e-13]}, "rest triangle 0 .* is degenerate"),
    ],
)
def test_degenerate_rest_triangles_are_named(move, match):
    v = V.copy()
    for i, p in move.items():
        v[i] = p
    with pytest.raises(GeometryError, match=match):
        Deformer(v, T, H)
    # The Rust check agrees (the wrapper's is a vectorised copy of it).
    with pytest.raises(GeometryError, match=match):
        _core.Deformer(v, T, H)


def test_unconstrained_component_is_named():
    v2, t2 = grid(3, 3)
    v = np.concatenate([V, v2 + np.array([10.0, 0.0])])
    t = np.concatenate([T, t2 + 16])
    with pytest.raises(
        NumericalError,
        match=r"handles leave part of the mesh unconstrained: the 9 vertices connected to "
        r"vertex 16 .* hold 1 pinned vertex/vertices, but a similarity needs 2",
    ):
        Deformer(v, t, [0, 15, 20])
    Deformer(v, t, [0, 15, 16, 24])


def test_bow_tie_needs_a_second_pin_in_each_wing():
    v = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1.0], [0.0, 2.0], [1.0, 2.0]])
    t = np.array([[0, 1, 2], [2, 4, 3]])
    Deformer(v, t, [0, 1, 3])
    with pytest.raises(NumericalError, match="the 3 vertices connected to vertex 2"):
        Deformer(v, t, [0, 1])


@pytest.fixture(scope="module")
def deformer():
    return Deformer(V, T, H)


@pytest.mark.parametrize(
    ("q", "targets", "match"),
    [
        (V[:1], None, r"handle_positions must have shape \(2, 2\), got \(1, 2\)"),
        (V[H][None], None, r"handle_positions must have shape \(2, 2\), got \(1, 2, 2\)"),
        (np.array([[0.0, 0.0], [np.inf, 1.0]]), None, "handle_positions 1 is not finite"),
        (V[H].astype(str), None, "handle_positions must be a real numeric array"),
        (V[H], V[T][1:], r"target_triangles must have shape \(18, 3, 2\), got \(17, 3, 2\)"),
        (
            V[H],
            np.where(np.arange(18)[:, None, None] == 4, np.nan, V[T]),
            "target_triangles 4 is not finite",
        ),
    ],
)
def test_bad_frames(deformer, q, targets, match):
    with pytest.raises(InputError, match=match):
        deformer.solve(q, targets)


@pytest.mark.parametrize(
    ("q", "targets", "match"),
    [
        (V[H], None, r"handle_positions must have shape \(F, 2, 2\), got \(2, 2\)"),
        (np.stack([V[H], V[H] * np.nan]), None, "handle_positions frame 1, point 0 is not finite"),
        (np.stack([V[H]] * 2), V[T][None], r"targets must have shape \(2, 18, 3, 2\)"),
    ],
)
def test_bad_batches(deformer, q, targets, match):
    with pytest.raises(InputError, match=match):
        deformer.solve_many(q, targets)


@pytest.mark.parametrize(
    ("tris", "handles", "match"),
    [
        (np.where(np.arange(18)[:, None] == 2, 2**40, T), H, "triangles 2 refers to vertex"),
        (
            np.where(np.arange(18)[:, None] == 1, -7, T),
            H,
            r"triangles 1 holds a negative index \(-7\)",
        ),
        (T, np.array([0, 2**62]), "handle_indices 1 is vertex 4611686018427387904"),
        (T, np.array([3, 3]), "handle_indices 1 repeats vertex 3"),
        (T, np.array([3]), "at least 2 handles"),
    ],
)
def test_rust_checks_without_the_wrapper(tris, handles, match):
    # What would index out of bounds (a panic) in an unchecked kernel is an InputError.
    with pytest.raises(InputError, match=match):
        _core.Deformer(V, tris, handles)


def test_rust_frame_checks_without_the_wrapper():
    d = _core.Deformer(V, T, H)
    with pytest.raises(InputError, match="handle_positions holds 3 points, expected 2"):
        d.solve(np.zeros((3, 2)))
    with pytest.raises(InputError, match=r"handle_positions must have shape \(H, 2\)"):
        d.solve(np.zeros((2, 3)))
    with pytest.raises(InputError, match="handle_positions 0 is not finite"):
        d.solve(np.full((2, 2), np.nan))
    with pytest.raises(InputError, match="target_triangles holds 1 triangles, expected 18"):
        d.solve(V[H], np.zeros((1, 3, 2)))
    with pytest.raises(InputError, match="handle_positions of frame 1: point 0 is not finite"):
        d.solve_many(np.stack([V[H], np.full((2, 2), np.nan)]))
    with pytest.raises(InputError, match="targets hold 18 triangles, expected 2 frames"):
        d.solve_many(np.stack([V[H]] * 2), V[T][None])
    with pytest.raises(InputError, match="handle_weight must be positive"):
        _core.Deformer(V, T, H, -1.0)
