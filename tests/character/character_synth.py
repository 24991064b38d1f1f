"""A small, valid synthetic :class:`charanim.character.Character` for the tests."""

from __future__ import annotations

import numpy as np

from charanim.character import Character
from charanim.skeleton import BONES, JOINTS


def grid_mesh(nx: int, ny: int, x0: float, y0: float, step: float):
    """A (nx+1) x (ny+1) vertex grid, two counter-clockwise triangles per cell.

    Returns ``(vertices (V, 2) float, triangles (T, 3) int64)``.
    """
    xs, ys = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1))
    v = np.stack([x0 + step * xs.ravel(), y0 + step * ys.ravel()], axis=1).astype(np.float64)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    # Counter-clockwise as (x, y) is given: positive signed area (a, b, c) and (b, d, c).
    tris = np.concatenate([np.stack([a, b, c], 1), np.stack([b, d, c], 1)]).astype(np.int64)
    return v, tris


def make_character(width: int = 40, height: int = 30, seed: int = 0) -> Character:
    """Two layers (the grid's upper and lower triangles), random textures, valid fields."""
    rng = np.random.default_rng(seed)
    verts, tris = grid_mesh(5, 4, 5.0, 4.0, 5.0)
    V, T = len(verts), len(tris)
    weights = rng.random((V, len(BONES)))
    weights /= weights.sum(axis=1, keepdims=True)
    K = 8
    textures = tuple(rng.integers(0, 256, (height, width, 4), dtype=np.uint8) for _ in range(2))
    background = rng.integers(0, 256, (height, width, 4), dtype=np.uint8)
    background[..., 3] = 255
    theta = 0.3
    R = np.array(
        [[np.cos(theta), 0.0, np.sin(theta)], [0.0, 1.0, 0.0], [-np.sin(theta), 0.0, np.cos(theta)]]
    )
    return Character(
        width=width,
        height=height,
        K=np.array([[60.0, 0.0, width / 2], [0.0, 60.0, height / 2], [0.0, 0.0, 1.0]]),
        R=R,
        C=np.array([0.1, 1.0, -4.0]),
        start_pose=rng.normal(size=(len(JOINTS), 3)),
        motion_name="walk_cmu131_01",
        start_frame=17,
        template="half",
        rest_vertices=verts,
        start_vertices=verts + rng.normal(scale=0.5, size=verts.shape),
        triangles=tris,
        triangle_layer=(np.arange(T) % 2).astype(np.int64),
        layer_names=("front_arm", "body"),
        joint_vertex=rng.integers(0, V, len(JOINTS)).astype(np.int64),
        bone_vertex=rng.integers(0, V, K).astype(np.int64),
        bone_vertex_bone=rng.integers(0, len(BONES), K).astype(np.int64),
        bone_vertex_t=rng.random(K),
        vertex_bone_weights=weights,
        inflation=rng.random(V) * 3.0,
        textures=textures,
        background=background,
        focal_factor=1.25,
        fit_rms_px=2.5,
        timings={"camera": 0.5, "shape": 1.5},
    )
