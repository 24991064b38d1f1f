"""Within a layer the triangles are drawn part by part (issue 18, item 2): two thighs brought
together in one layer no longer tear into a zig-zag of fragments."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

import charanim
from charanim import data
from charanim.animate import animate
from charanim.animate.order import DepthOrder
from charanim.errors import InputError
from charanim.motion import load_motion
from charanim.render import Renderer
from charanim.skeleton import BONES


def test_draw_key_orders_parts_then_bones_then_own_depth_against_a_sort_oracle():
    rng = np.random.default_rng(7)
    n_tri, n_vert, n_bones, frames = 80, 90, 5, 4
    tris = rng.integers(0, n_vert, size=(n_tri, 3))
    # Most vertices on one bone, some blended between two (a joint).
    W = np.zeros((n_vert, n_bones))
    W[np.arange(n_vert), rng.integers(0, n_bones, n_vert)] = 1.0
    blend = rng.random(n_vert) < 0.3
    W[blend] = 0.5 * W[blend] + 0.5 * np.roll(W[blend], 1, axis=1)
    bone_part = np.array([0, 1, 1, 2, 2])
    offset = np.array([0.3, 0.0, 0.0])
    order = DepthOrder(tris, np.zeros(n_tri, np.int64), 1, n_vert, None, W, bone_part, offset)
    z = rng.normal(size=(frames, n_vert))
    bone = rng.normal(size=(frames, n_bones))
    bone[:, 3] = bone[:, 1] - bone[:, 4] + bone[:, 2]  # parts 1 and 2 tie: they stay whole
    key = order.draw_key(z, bone)
    own = z[:, tris].mean(axis=-1)
    for f in range(frames):
        carried = [sum(W[v] @ bone[f] for v in tris[t]) / 3 for t in range(n_tri)]
        dominant = [int(np.argmax(W[tris[t]].sum(axis=0))) for t in range(n_tri)]
        part = [int(bone_part[b]) for b in dominant]
        depth = [
            np.mean([bone[f, b] for b in range(n_bones) if bone_part[b] == q]) + offset[q]
            for q in range(3)
        ]
        # Oracle: Python's sort on (part depth, part, bones' depth, own depth), far first.
        want = sorted(
            range(n_tri),
            key=lambda t: (-round(depth[part[t]], 9), part[t], -round(carried[t], 9), -own[f, t]),
        )
        got = np.argsort(-key[f], kind="stable")  # the renderer draws larger keys first
        assert got.tolist() == want
        assert sorted(key[f].tolist()) == list(range(n_tri))
        assert order.triangle_part.tolist() == part
    # Without weights: the triangles' own depth alone.
    plain = DepthOrder(tris, np.zeros(n_tri, np.int64), 1, n_vert).draw_key(z)
    assert (
        np.argsort(-plain, axis=1, kind="stable") == np.argsort(-own, axis=1, kind="stable")
    ).all()
    with pytest.raises(InputError, match="bone_depth"):
        order.draw_key(z, bone[:, :3])
    with pytest.raises(InputError, match="part_offset"):
        DepthOrder(tris, np.zeros(n_tri, np.int64), 1, n_vert, None, W, bone_part, offset[:2])


def _dominant_bones(c) -> np.ndarray:
    """Every triangle's bone with the largest sum of its corners' weights, (T,)."""
    W = np.asarray(c.vertex_bone_weights)
    return np.argmax(W[np.asarray(c.triangles)].sum(axis=1), axis=1)


def _part_labels(anim, keys, vertices, c) -> np.ndarray:
    """Every pixel's part (the dominant bone of the triangle drawn there; -1 none) for one
    frame: each triangle drawn flat in its bone's palette colour with the given keys, the
    layers in the animation's order."""
    bone = _dominant_bones(c)
    n = len(BONES)
    palette = np.zeros((1, n, 4), np.uint8)
    palette[0, :, 0] = np.arange(n) * 10 + 5
    palette[..., 3] = 255
    tris = np.asarray(c.triangles)
    pos = np.ascontiguousarray(vertices[tris].reshape(-1, 2), np.float32)
    uv = np.ascontiguousarray(np.repeat(np.c_[bone, np.zeros(len(bone))], 3, axis=0), np.float32)
    own = np.arange(3 * len(tris), dtype=np.uint32).reshape(-1, 3)
    r = Renderer(c.width, c.height, [palette], transparent=True, backend="cpu")
    layers = anim.meshes().layer_order[0]
    frame = r.render(
        [
            (
                0,
                pos,
                uv,
                own[c.triangle_layer == k],
                np.ascontiguousarray(keys[c.triangle_layer == k]),
            )
            for k in layers
        ]
    )
    return np.where(frame[..., 3] > 127, frame[..., 0].astype(np.int64) // 10, -1)


def _stray(labels: np.ndarray, part: int) -> tuple[int, int]:
    """Pixels of a part outside its largest 4-connected piece, and the number of pieces."""
    pieces, n = ndimage.label(labels == part)
    if n == 0:
        return 0, 0
    sizes = np.bincount(pieces.ravel())[1:]
    return int(sizes.sum() - sizes.max()), int(n)


def test_legs_brought_together_are_drawn_whole():
    """``charanim animate ad_char1 --motion zombie_walk_fair --frames 0:779:130``, frame 0:
    the legs come together in the body layer. Every triangle is drawn flat in its dominant
    bone's colour with the animation's draw order. By the inflated triangle depths alone (the
    former order) each thigh's bulging middle was nearer than the other's edge and the
    renderer alternated them: the right thigh in 4 pieces and the left shin in 2, 317 pixels
    off the thighs' and shins' largest pieces. Part by part: 1 pixel."""
    zombie = load_motion(data.motion_path("zombie_walk_fair"))
    c = charanim.prepare("ad_char1", motion=zombie)
    assert c.layer_names == ("body",)  # the arms held out need no layer (item 1)
    anim = animate(c, zombie, frames="0:779:130", backend="cpu", framing="picture")
    m = anim.meshes()
    z = (m.vertices_3d[0] - np.asarray(c.C)) @ np.asarray(c.R)[2]
    legs = [
        BONES.index(b)
        for k in "lr"
        for b in ((f"{k}_hip", f"{k}_knee"), (f"{k}_knee", f"{k}_ankle"))
    ]
    by_parts = _part_labels(anim, anim.draw_keys(z[None])[0], m.vertices[0], c)
    former = _part_labels(anim, m.triangle_depth[0].astype(np.float32), m.vertices[0], c)
    stray = [_stray(by_parts, t) for t in legs]
    stray_former = [_stray(former, t) for t in legs]
    # The oracle can fail: the former order tears the thighs.
    assert sum(s for s, _ in stray_former) > 100, stray_former
    assert max(n for _, n in stray_former) >= 4, stray_former
    assert sum(s for s, _ in stray) <= 5, stray
    assert max(n for _, n in stray) <= 2, stray
    # The label frame is the animation's frame 0: its figure lies on the labelled mesh.
    kw = dict(frames="0:779:130", backend="cpu", transparent=True, framing="picture")
    drawn = animate(c, zombie, **kw).frame(0)
    figure = drawn[..., 3] > 127
    assert (figure & (by_parts < 0)).sum() <= 0.002 * figure.sum()
