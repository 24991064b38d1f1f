"""Trimaps, Poisson matting [Sun et al. 2004] and foreground colours on pictures with a
known alpha (``matting_scenes``)."""

from __future__ import annotations

import numpy as np
import pytest
from matting_scenes import blob

from charanim.matting import (
    TRIMAP_BACKGROUND,
    TRIMAP_FOREGROUND,
    TRIMAP_UNKNOWN,
    estimate_foreground,
    poisson_matte,
    trimap_from_mask,
)


def _disc(h: int = 80, w: int = 90, r: float = 20.0) -> np.ndarray:
    yy, xx = np.mgrid[:h, :w]
    return np.hypot(yy - 40, xx - 45) < r


@pytest.mark.parametrize("band", [1, 3, 7.5])
def test_trimap_band_is_the_pixels_near_the_outline(band: float) -> None:
    yy, xx = np.mgrid[:80, :90]
    dist = np.hypot(yy - 40, xx - 45) - 20  # signed distance to the circle
    tri = trimap_from_mask(dist < 0, band)
    assert set(np.unique(tri)) <= {TRIMAP_BACKGROUND, TRIMAP_UNKNOWN, TRIMAP_FOREGROUND}
    # Far inside is foreground, far outside background, right at the outline unknown.
    assert (tri[dist < -band - 1.5] == TRIMAP_FOREGROUND).all()
    assert (tri[dist > band + 1.5] == TRIMAP_BACKGROUND).all()
    assert (tri[np.abs(dist) < min(band, 0.7)] == TRIMAP_UNKNOWN).all()
    # The band is about 2 * band wide: its area ~ perimeter x width.
    area = (tri == TRIMAP_UNKNOWN).sum()
    assert area == pytest.approx(2 * np.pi * 20 * 2 * band, rel=0.25)


def test_trimap_accepts_float_and_uint8_masks() -> None:
    disc = _disc()
    a = trimap_from_mask(disc, 3)
    assert a.dtype == np.uint8 and a.shape == disc.shape
    assert np.array_equal(a, trimap_from_mask(disc.astype(np.float32) * 0.9, 3))
    assert np.array_equal(a, trimap_from_mask(disc.astype(np.uint8) * 255, 3))


def _band_errors(ramp: float, band: float) -> tuple[float, float]:
    s = blob(ramp=ramp)
    tri = trimap_from_mask(s.alpha > 0.5, band)
    unknown = tri == TRIMAP_UNKNOWN
    est = poisson_matte(s.picture, tri)
    hard = (s.alpha > 0.5).astype(np.float32)
    return float(np.abs(est - s.alpha)[unknown].mean()), float(
        np.abs(hard - s.alpha)[unknown].mean()
    )


@pytest.mark.parametrize(("ramp", "band"), [(6.0, 8.0), (3.0, 5.0), (10.0, 12.0)])
def test_poisson_matte_mae_at_most_0_02_and_a_quarter_of_the_hard_masks(
    ramp: float, band: float
) -> None:
    """Measured: ramp 6 / band 8: MAE 0.005 vs 0.087 for the thresholded mask; ramp 3 /
    band 5: ~0.005 vs 0.07; ramp 10 / band 12: ~0.006 vs 0.10."""
    mae, hard = _band_errors(ramp, band)
    assert mae <= 0.02
    assert mae < hard / 4


def test_poisson_matte_refinement_helps() -> None:
    """Sun et al.'s iteration (re-estimating F and B from the grown definite regions):
    3 solves beat 1 (measured 0.0054 vs 0.0145)."""
    s = blob()
    tri = trimap_from_mask(s.alpha > 0.5, 8)
    unknown = tri == TRIMAP_UNKNOWN
    one = np.abs(poisson_matte(s.picture, tri, iterations=1) - s.alpha)[unknown].mean()
    three = np.abs(poisson_matte(s.picture, tri, iterations=3) - s.alpha)[unknown].mean()
    assert three < one


def test_poisson_matte_keeps_the_known_pixels_and_stays_in_range() -> None:
    s = blob()
    tri = trimap_from_mask(s.alpha > 0.5, 6)
    est = poisson_matte(s.picture, tri)
    assert est.dtype == np.float32 and est.shape == tri.shape
    assert (est[tri == TRIMAP_FOREGROUND] == 1).all()
    assert (est[tri == TRIMAP_BACKGROUND] == 0).all()
    assert est.min() >= 0 and est.max() <= 1
    # RGB and RGBA pictures give the same matte.
    assert np.array_equal(est, poisson_matte(s.picture[..., :3], tri))


def test_poisson_matte_with_foreground_like_background_is_finite() -> None:
    """F = B: the picture says nothing; the regularised denominator gives a finite,
    in-range matte (harmonic between the known sides) instead of a division by zero."""
    pic = np.full((50, 60, 3), 128, np.uint8)
    tri = trimap_from_mask(_disc(50, 60, 15), 4)
    est = poisson_matte(pic, tri)
    assert np.isfinite(est).all() and est.min() >= 0 and est.max() <= 1
    unknown = tri == TRIMAP_UNKNOWN
    assert 0.2 < est[unknown].mean() < 0.8


def test_poisson_matte_without_unknown_pixels_is_the_trimap() -> None:
    tri = np.where(_disc(), 255, 0).astype(np.uint8)
    est = poisson_matte(np.zeros((*tri.shape, 3), np.uint8), tri)
    assert np.array_equal(est, tri / 255)


def _soft(alpha: np.ndarray) -> np.ndarray:
    return (alpha > 0.05) & (alpha < 0.95)


def test_estimate_foreground_is_closer_to_the_true_colour_than_the_picture() -> None:
    """At soft pixels (0.05 < alpha < 0.95), measured mean |F_est - F| per channel:
    0.021 from the Poisson matte with B propagated, 0.009 with the true alpha and B,
    against 0.23 for the raw picture colour."""
    s = blob()
    soft = _soft(s.alpha)
    raw = np.abs(s.picture[..., :3] / 255 - s.foreground)[soft].mean()
    tri = trimap_from_mask(s.alpha > 0.5, 8)
    est_alpha = poisson_matte(s.picture, tri)
    f_est = estimate_foreground(s.picture, est_alpha) / 255
    err = np.abs(f_est - s.foreground)[soft].mean()
    assert err < raw / 5
    bg = np.rint(s.background * 255).astype(np.uint8)
    f_bg = estimate_foreground(s.picture, s.alpha, bg) / 255
    assert np.abs(f_bg - s.foreground)[soft].mean() < err


def test_estimate_foreground_keeps_opaque_pixels() -> None:
    s = blob()
    f = estimate_foreground(s.picture, s.alpha)
    assert f.dtype == np.float32 and f.shape == (*s.alpha.shape, 3)
    opaque = s.alpha >= 1
    assert np.array_equal(f[opaque], s.picture[..., :3][opaque].astype(np.float32))
    assert f.min() >= 0 and f.max() <= 255
