"""The faster matting and completion internals give the answers they gave before, to the bit.

Each reference below is the earlier code of the step, kept here to hold the new one to it,
run on the bundled characters' pictures and masks (real strokes, real photo noise).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import scipy.ndimage as ndi
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import charanim.completion as completion
import charanim.matting as matting
from charanim import data
from charanim.image import read_image, read_mask
from charanim.textures import _disc, character_matte, default_band_px

MASKED = ("ad_char1", "ad_char2", "ad_char4")


def _picture_and_mask(name: str) -> tuple[np.ndarray, np.ndarray]:
    pic = read_image(data.character_picture(name))
    size = (pic.shape[1], pic.shape[0])
    return pic, read_mask(data.character_dir(name) / "mask.png", size=size) > 0.5


def _solve_poisson_reference(colour, diff, alpha_known, unknown, prior, prior_weight):
    """The assembly over every edge of the box, as before (then filtered)."""
    h, w = unknown.shape
    n = int(unknown.sum())
    index = np.full((h, w), -1, np.int64)
    index[unknown] = np.arange(n)
    flat_index = index.ravel()
    known_alpha = alpha_known.ravel().astype(np.float64)
    rows, cols = [], []
    diag, rhs = np.zeros(n), np.zeros(n)
    pix = np.arange(h * w).reshape(h, w)
    for p_sl, q_sl in (
        ((slice(None), slice(0, w - 1)), (slice(None), slice(1, w))),
        ((slice(0, h - 1), slice(None)), (slice(1, h), slice(None))),
    ):
        p, q = pix[p_sl].ravel(), pix[q_sl].ravel()
        ip, iq = flat_index[p], flat_index[q]
        keep = (ip >= 0) | (iq >= 0)
        p, q, ip, iq = p[keep], q[keep], ip[keep], iq[keep]
        cp, dp = colour.reshape(-1, 3), diff.reshape(-1, 3)
        d = 0.5 * (dp[p] + dp[q])
        g = np.einsum("ij,ij->i", d, cp[q] - cp[p]) / (
            np.einsum("ij,ij->i", d, d) + matting._EPS_FB**2
        )
        np.clip(g, -1.0, 1.0, out=g)
        for i_self, i_other, other, sign in ((ip, iq, q, -1.0), (iq, ip, p, 1.0)):
            own = i_self >= 0
            diag += np.bincount(i_self[own], minlength=n)
            rhs += np.bincount(i_self[own], weights=sign * g[own], minlength=n)
            both = own & (i_other >= 0)
            rows.append(i_self[both])
            cols.append(i_other[both])
            fixed = own & (i_other < 0)
            rhs += np.bincount(i_self[fixed], weights=known_alpha[other[fixed]], minlength=n)
    wp = prior_weight[unknown].astype(np.float64)
    diag += wp
    rhs += wp * prior[unknown].astype(np.float64)
    r = np.concatenate([*rows, np.arange(n)])
    c = np.concatenate([*cols, np.arange(n)])
    v = np.concatenate([-np.ones(sum(len(x) for x in rows)), diag])
    return spla.spsolve(sp.csc_matrix((v, (r, c)), shape=(n, n)), rhs)


def _propagate_reference(colours, known, sigma):
    _, (iy, ix) = ndi.distance_transform_edt(~known, return_indices=True)
    out = colours[iy, ix]
    if sigma > 0:
        out = cv2.GaussianBlur(out, (0, 0), sigmaX=sigma, sigmaY=sigma)
    return out


def _detail_reference(rgb, hole, scale):
    """The texture copy with a mask over every hole pixel at every offset, as before."""
    h, w = hole.shape
    sigma = 0.6 / scale
    f = rgb.astype(np.float32)
    band = f - cv2.GaussianBlur(f, (0, 0), sigmaX=sigma, sigmaY=sigma)
    reach = int(np.ceil(3 * sigma)) + 2
    source = ~(cv2.dilate(hole.astype(np.uint8), np.ones((2 * reach + 1,) * 2, np.uint8)) > 0)
    amp = float(np.median(np.abs(band[source]))) * 2.0 + 1e-3
    band = np.clip(band, -amp, amp)
    ys, xs = np.nonzero(hole)
    out = np.zeros((len(ys), 3), np.float32)
    todo = np.ones(len(ys), bool)
    for dy, dx in completion._DETAIL_OFFSETS * np.array([h, w]):
        sy, sx = ys + round(dy), xs + round(dx)
        ok = todo & (sy >= 0) & (sy < h) & (sx >= 0) & (sx < w)
        ok[ok] &= source[sy[ok], sx[ok]]
        out[ok] = band[sy[ok], sx[ok]]
        todo &= ~ok
        if not todo.any():
            break
    detail = np.zeros_like(f)
    detail[ys, xs] = out
    return detail


@pytest.mark.parametrize("name", MASKED)
def test_poisson_matte_of_a_real_drawing_is_unchanged(name, monkeypatch):
    pic, mask = _picture_and_mask(name)
    alpha = character_matte(pic, mask, matte="poisson")
    assert ((alpha > 0.05) & (alpha < 0.95)).sum() > 500  # a real soft edge
    monkeypatch.setattr(matting, "_solve_poisson", _solve_poisson_reference)
    monkeypatch.setattr(matting, "_propagate", _propagate_reference)
    np.testing.assert_array_equal(alpha, character_matte(pic, mask, matte="poisson"))


@pytest.mark.parametrize("name", MASKED)
def test_background_completion_of_a_real_drawing_is_unchanged(name, monkeypatch):
    pic, mask = _picture_and_mask(name)
    rgb = np.ascontiguousarray(pic[..., :3])
    hole = cv2.dilate(mask.astype(np.uint8), _disc(default_band_px(*mask.shape))) > 0
    filled = completion.complete(rgb, hole, method="multiscale", dilate_px=0)
    monkeypatch.setattr(completion, "_detail", _detail_reference)
    np.testing.assert_array_equal(
        filled, completion.complete(rgb, hole, method="multiscale", dilate_px=0)
    )


def test_texture_copy_reaches_every_hole_pixel_it_did():
    pic, mask = _picture_and_mask("ad_char1")
    rgb = np.ascontiguousarray(pic[..., :3])
    hole = cv2.dilate(mask.astype(np.uint8), _disc(3.0)) > 0
    for scale in (0.2, 0.5):
        got = completion._detail(rgb, hole, scale)
        np.testing.assert_array_equal(got, _detail_reference(rgb, hole, scale))
        assert np.abs(got[hole]).max() > 1.0 and not got[~hole].any()


def test_alpha_of_an_rgba_completion_is_the_nearest_known():
    pic, mask = _picture_and_mask("ad_char2")
    rgba = pic.copy()
    rgba[..., 3] = np.where(mask, 255, 90).astype(np.uint8)
    hole = cv2.dilate(mask.astype(np.uint8), _disc(3.0)) > 0
    out = completion.complete(rgba, hole, method="telea", dilate_px=0)
    _, (iy, ix) = ndi.distance_transform_edt(hole, return_indices=True)
    np.testing.assert_array_equal(out[hole, 3], rgba[iy[hole], ix[hole], 3])
