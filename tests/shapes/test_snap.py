"""Snapping and silhouettes (paper §6): an outline reaches a known disc; silhouette sources."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.errors import ImageError, InputError
from charanim.shapes import draw_mesh, draw_silhouette, fit_shape
from charanim.shapes.silhouette import clean_silhouette, rasterize_triangles, silhouette_source
from charanim.shapes.snap import outline_normals, snap_loop


def disc(h: int, w: int, c: tuple[float, float], r: float) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    return ((xx - c[0]) ** 2 + (yy - c[1]) ** 2 <= r**2).astype(np.float32)


def circle(c: tuple[float, float], r: float, n: int = 80) -> np.ndarray:
    t = 2 * np.pi * np.arange(n) / n
    return np.stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)], axis=1)


@pytest.mark.parametrize("start", [20.0, 40.0])
@pytest.mark.parametrize("snake", [True, False])
def test_outline_reaches_a_disc(start, snake):
    sil = disc(120, 120, (60.0, 60.0), 30.0)
    ring = circle((60.0, 60.0), start)
    out, valid = snap_loop(ring, sil, np.full(80, 18.0), np.full(80, 15.0), snake=snake)
    assert valid.all()
    radius = np.linalg.norm(out - 60.0, axis=1)
    assert np.abs(radius - 30.0).max() < 1.0


def test_an_edge_beyond_another_layer_is_no_evidence():
    """A disc (the trunk) with a bar against its right side (an arm hanging beside it, on
    a layer of its own): the trunk's outline, started inside, finds the disc's edge all
    round but on the right, where the silhouette's edge is the bar's outer one. Told where
    the bar's layer lies, those vertices keep their place instead of snapping to it."""
    sil = disc(120, 140, (60.0, 60.0), 30.0)
    sil[40:80, 88:104] = 1.0  # the arm: the silhouette's edge at x = 104 there
    ring = circle((60.0, 60.0), 26.0)
    inward, outward = np.full(80, 18.0), np.full(80, 22.0)
    free, free_ok = snap_loop(ring, sil, inward, outward, snake=False)
    through = np.zeros(sil.shape, dtype=bool)
    through[42:78, 90:102] = True  # the arm's layer, eroded
    kept, kept_ok = snap_loop(ring, sil, inward, outward, through=through, snake=False)
    right = (ring[:, 0] > 80.0) & (np.abs(ring[:, 1] - 60.0) < 8.0)
    assert right.any()
    assert (free[right, 0] > 100.0).all() and free_ok[right].all()  # to the arm's edge
    assert not kept_ok[right].any()
    np.testing.assert_array_equal(kept[right], ring[right])
    # Elsewhere both reach the disc.
    elsewhere = ring[:, 0] < 70.0
    radius = np.linalg.norm(kept[elsewhere] - 60.0, axis=1)
    assert kept_ok[elsewhere].all() and np.abs(radius - 30.0).max() < 1.0


def test_normals_point_outwards():
    ring = circle((0.0, 0.0), 10.0)
    n = outline_normals(ring)
    np.testing.assert_allclose((n * ring).sum(axis=1) / 10.0, 1.0, atol=1e-2)


def test_no_evidence_keeps_the_vertex():
    sil = disc(120, 120, (60.0, 60.0), 30.0)
    ring = circle((60.0, 60.0), 50.0)
    # The edge lies 20 px inwards, the search reaches 5: nothing is found, nothing moves.
    out, valid = snap_loop(ring, sil, np.full(80, 5.0), np.full(80, 5.0))
    assert not valid.any()
    np.testing.assert_array_equal(out, ring)
    blocked = np.zeros(80, dtype=bool)
    blocked[:10] = True
    out, valid = snap_loop(
        circle((60.0, 60.0), 35.0), sil, np.full(80, 10.0), np.full(80, 10.0), blocked=blocked
    )
    assert not valid[:10].any() and valid[10:].all()


def test_clean_silhouette_keeps_what_touches_the_skeleton_and_fills_holes():
    m = np.zeros((50, 100), dtype=bool)
    m[10:40, 10:40] = True
    m[20:25, 20:25] = False  # a hole
    m[10:40, 60:90] = True  # another blob, away from the skeleton
    seeds = np.zeros_like(m)
    seeds[25, 15:35] = True
    out = clean_silhouette(m, seeds)
    assert out[22, 22] and not out[:, 50:].any()


def test_silhouette_sources():
    pic = np.zeros((10, 12, 4), np.uint8)
    pic[..., 3] = 255
    assert silhouette_source(pic, None)[0] == "grabcut"
    pic[0, 0, 3] = 0
    src, alpha = silhouette_source(pic, None)
    assert src == "alpha" and alpha[0, 0] == 0.0 and alpha[5, 5] == 1.0
    src, m = silhouette_source(pic, np.full((10, 12), 255, np.uint8))
    assert src == "mask" and m.max() == 1.0
    with pytest.raises(ImageError, match=r"mask is 10x12 but the picture is 12x10"):
        silhouette_source(pic, np.ones((12, 10)))
    with pytest.raises(ImageError, match="mask must be an"):
        silhouette_source(pic, np.ones((10, 12, 2, 2)))


def test_rasterize_is_the_union_of_triangles():
    v = np.array([[2, 2], [15, 2], [2, 15], [4, 4], [17, 4], [4, 17]], dtype=float)
    t = np.array([[0, 1, 2], [3, 4, 5]])
    both = rasterize_triangles(v, t, (20, 20))
    one = rasterize_triangles(v, t[:1], (20, 20)) | rasterize_triangles(v, t[1:], (20, 20))
    np.testing.assert_array_equal(both, one)


def test_debug_pictures(synthetic):
    s = synthetic(0)
    shape = fit_shape(s.picture, s.joints, s.fit, s.start_pose, mask=s.silhouette)
    for img in (
        draw_mesh(s.picture, shape),
        draw_mesh(s.picture, shape, vertices="fitted"),
        draw_silhouette(s.picture, shape),
    ):
        assert img.dtype == np.uint8 and img.shape == (*s.silhouette.shape, 3)
    small = draw_mesh(s.picture, shape, max_side=200)
    assert max(small.shape[:2]) == 200
    with pytest.raises(InputError, match="vertices must be rest, fitted, template or start"):
        draw_mesh(s.picture, shape, vertices="T")
