"""The snake of :mod:`charanim.shapes.snap` against scikit-image's, on real silhouettes.

charanim's :func:`~charanim.shapes.snap.active_contour` replaces
:func:`skimage.segmentation.active_contour` (same scheme, its spline evaluated by
:class:`~charanim.shapes.snap.EdgeField`, its circulant system solved by FFT); these tests
hold it to the original: the spline's gradient to FITPACK's, the snake's points, and the
whole shape fit with either snake.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import scipy.ndimage as ndi
from scipy.interpolate import RectBivariateSpline
from skimage.filters import gaussian, sobel
from skimage.segmentation import active_contour as skimage_active_contour

import charanim.shapes.snap as snap
from charanim import data
from charanim.errors import InputError
from charanim.image import read_image, read_mask
from charanim.shapes import fit_shape
from charanim.shapes.silhouette import rasterize_triangles
from charanim.shapes.snap import EdgeField, active_contour

#: The bundled characters that come with a mask (their silhouettes touch the border).
MASKED = ("ad_char1", "ad_char2", "ad_char4")


def _silhouette(name: str) -> np.ndarray:
    pic = read_image(data.character_picture(name))
    size = (pic.shape[1], pic.shape[0])
    return read_mask(data.character_dir(name) / "mask.png", size=size).astype(np.float32)


def _reference(sil: np.ndarray, init_xy: np.ndarray) -> np.ndarray:
    """What charanim's snapping ran before: scikit-image's snake, same parameters."""
    smooth = gaussian(sil.astype(np.float64), sigma=snap.SNAKE_SIGMA, preserve_range=True)
    return skimage_active_contour(
        smooth,
        init_xy[:, ::-1],
        alpha=0.002,
        beta=0.05,
        w_line=0.0,
        w_edge=1.0,
        gamma=0.05,
        max_px_move=0.5,
        max_num_iter=60,
        boundary_condition="periodic",
    )[:, ::-1]


def _outline(sil: np.ndarray, step: int, noise: float, seed: int) -> np.ndarray:
    contours, _ = cv2.findContours(
        (sil > 0.5).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
    )
    ring = max(contours, key=len)[:, 0].astype(np.float64)[::step]
    return ring + np.random.default_rng(seed).normal(0.0, noise, ring.shape)


@pytest.mark.parametrize("name", MASKED)
def test_energy_and_its_spline_gradient_are_fitpacks(name):
    sil = _silhouette(name)
    field = EdgeField(sil)
    smooth = gaussian(sil.astype(np.float64), sigma=snap.SNAKE_SIGMA, preserve_range=True)
    energy = sobel(smooth)
    np.testing.assert_allclose(field.energy, energy, rtol=0, atol=1e-12)
    h, w = energy.shape
    spline = RectBivariateSpline(np.arange(w), np.arange(h), energy.T, kx=2, ky=2, s=0)
    rng = np.random.default_rng(3)
    # Everywhere, the border rows and columns and points off the picture included.
    xy = np.stack([rng.uniform(-3, w + 2, 20_000), rng.uniform(-3, h + 2, 20_000)], axis=1)
    xy[:400, 0] = rng.choice([0.0, 0.3, w - 1.0, w - 1.4], 400)
    xy[400:800, 1] = rng.choice([0.0, 0.7, h - 1.0, h - 1.2], 400)
    want = np.stack(
        [
            spline(xy[:, 0], xy[:, 1], dx=1, grid=False),
            spline(xy[:, 0], xy[:, 1], dy=1, grid=False),
        ],
        axis=1,
    )
    assert np.abs(want).max() > 0.1  # the points do see edges
    np.testing.assert_allclose(field.gradient(xy), want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", MASKED)
@pytest.mark.parametrize("noise", [0.7, 2.5])
def test_snake_follows_skimage_on_real_silhouettes(name, noise):
    sil = _silhouette(name)
    init = _outline(sil, 3, noise, seed=len(name))
    want = _reference(sil, init)
    got = active_contour(EdgeField(sil), init)
    assert np.linalg.norm(want - init, axis=1).mean() > 0.3 * noise  # the snake did move
    # Same scheme, rounding apart: the FFT solve instead of the dense inverse.
    assert np.abs(got - want).max() < 1e-6


def test_snake_of_a_few_points_and_flat_pictures():
    sil = np.zeros((40, 50), np.float32)
    sil[10:30, 12:40] = 1.0
    for n in (8, 9, 13):
        t = 2 * np.pi * np.arange(n) / n
        init = np.stack([26 + 16 * np.cos(t), 20 + 12 * np.sin(t)], axis=1)
        np.testing.assert_allclose(
            active_contour(EdgeField(sil), init), _reference(sil, init), rtol=0, atol=1e-8
        )
    # No edge anywhere: no image force, the snake only smooths itself.
    flat = np.ones((30, 30), np.float32)
    init = _outline(sil, 3, 0.5, seed=1)
    np.testing.assert_allclose(
        active_contour(EdgeField(flat), init), _reference(flat, init), rtol=0, atol=1e-8
    )


@pytest.mark.parametrize("name", MASKED)
def test_edge_pixels_and_their_distances_are_scipys(name):
    sil = _silhouette(name)
    field = EdgeField(sil)
    fg = sil > 0.5
    edge = fg & ~ndi.binary_erosion(fg, border_value=0)
    np.testing.assert_array_equal(field.edge, edge)
    dist, idx = ndi.distance_transform_edt(~edge, return_indices=True)
    np.testing.assert_array_equal(field.nearest_edge_index, idx)
    np.testing.assert_array_equal(field.edge_distance, dist)
    empty = EdgeField(np.zeros((5, 6), np.float32))
    np.testing.assert_array_equal(
        empty.edge_distance, ndi.distance_transform_edt(np.ones((5, 6), bool))
    )


def test_edge_field_refuses_what_is_not_a_picture():
    with pytest.raises(InputError, match=r"silhouette must be a non-empty \(H, W\) array"):
        EdgeField(np.zeros((0, 5)))
    with pytest.raises(InputError, match=r"silhouette must be a non-empty \(H, W\) array"):
        EdgeField(np.zeros((4, 5, 2)))


@pytest.mark.parametrize("name", ["ad_char1", "ad_char4"])
def test_fit_shape_is_unchanged_with_skimages_snake(name, bundled, monkeypatch):
    pic, joints, fit, start_pose, mask = bundled(name)
    ours = fit_shape(pic, joints, fit, start_pose, mask=mask)

    def skimage_snake(field, init, **_):
        return _reference(field.silhouette, init)

    monkeypatch.setattr(snap, "active_contour", skimage_snake)
    theirs = fit_shape(pic, joints, fit, start_pose, mask=mask)
    assert ours.template == theirs.template
    # The snake's points agree to rounding and are projected onto edge pixels after it, so
    # T' comes out the same; a retriangulation may still differ by a point where a snapped
    # vertex sits on a rounding boundary, so compare the layers' pixels too.
    if ours.rest_vertices.shape == theirs.rest_vertices.shape:
        np.testing.assert_allclose(ours.rest_vertices, theirs.rest_vertices, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(ours.triangles, theirs.triangles)
    shape = pic.shape[:2]
    for k in range(len(ours.layer_names)):
        a = rasterize_triangles(ours.rest_vertices, ours.triangles[ours.triangle_layer == k], shape)
        b = rasterize_triangles(
            theirs.rest_vertices, theirs.triangles[theirs.triangle_layer == k], shape
        )
        assert (a != b).sum() <= 1e-3 * a.sum()
