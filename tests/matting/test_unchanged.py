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


def _poisson_matte_reference(img, tri, guide=None, iterations=3):
    """Poisson matting as before: every estimate over the whole working box."""
    fg, bg, unknown = tri == 255, tri == 0, tri == 128
    alpha = fg.astype(np.float32)
    half = float(matting._distance_outside(~unknown).max())
    sigma = max(1.0, half / 3.0)
    ys, xs = np.nonzero(unknown)
    pad = int(np.ceil(4 * sigma)) + 2 + int(np.ceil(half))
    y0, y1 = max(0, ys.min() - pad), min(tri.shape[0], ys.max() + pad + 1)
    x0, x1 = max(0, xs.min() - pad), min(tri.shape[1], xs.max() + pad + 1)
    box = (slice(y0, y1), slice(x0, x1))
    if not (fg[box].any() and bg[box].any()):
        box = (slice(None), slice(None))
    colour = img[box][..., :3].astype(np.float32) * np.float32(1.0 / 255.0)
    fg_b, bg_b, unk_b = fg[box].copy(), bg[box].copy(), unknown[box].copy()
    alpha_b = fg_b.astype(np.float32)
    eps2 = matting._EPS_FB**2
    for it in range(iterations):
        f_est = _propagate_reference(colour, fg_b, sigma)
        b_est = _propagate_reference(colour, bg_b, sigma)
        diff = (f_est - b_est).astype(np.float32)
        with np.errstate(divide="ignore", invalid="ignore"):
            prior = np.einsum("hwc,hwc->hw", colour - b_est, diff) / (
                np.einsum("hwc,hwc->hw", diff, diff) + eps2
            )
        prior = np.clip(prior, 0.0, 1.0).astype(np.float32)
        weight = np.full(prior.shape, matting._PRIOR_WEIGHT, np.float32)
        if guide is not None:
            prior = guide[box]
            fb2 = np.einsum("hwc,hwc->hw", diff, diff)
            weight = (matting._GUIDE_WEIGHT * eps2 / (fb2 + eps2)).astype(np.float32)
        sol = _solve_poisson_reference(colour, diff, fg_b.astype(np.float32), unk_b, prior, weight)
        alpha_b[unk_b] = np.clip(sol, 0.0, 1.0)
        if it == iterations - 1:
            break
        near_f = np.linalg.norm(colour - f_est, axis=2) < matting._NEAR
        near_b = np.linalg.norm(colour - b_est, axis=2) < matting._NEAR
        grow_f = unk_b & (alpha_b > matting._SURE) & near_f
        grow_b = unk_b & (alpha_b < 1.0 - matting._SURE) & near_b
        if not (grow_f.any() or grow_b.any()):
            break
        fg_b |= grow_f
        bg_b |= grow_b
        unk_b &= ~(grow_f | grow_b)
        alpha_b[grow_f] = 1.0
        alpha_b[grow_b] = 0.0
        if not unk_b.any():
            break
    alpha[box] = alpha_b
    return alpha


@pytest.mark.parametrize("name", MASKED)
@pytest.mark.parametrize("guided", [True, False])
def test_poisson_matte_is_the_earlier_one(name, guided):
    pic, mask = _picture_and_mask(name)
    tri = matting.trimap_from_mask(mask, default_band_px(*mask.shape))
    guide = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), sigmaX=0.7) if guided else None
    alpha = matting.poisson_matte(pic, tri, guide=guide)
    assert ((alpha > 0.05) & (alpha < 0.95)).sum() > 500  # a real soft edge
    np.testing.assert_array_equal(alpha, _poisson_matte_reference(pic, tri, guide))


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


class _Done:
    """A finished "future": what :func:`charanim.completion._start` gives, made in place."""

    def __init__(self, value):
        self.value = value

    def result(self):
        return self.value


@pytest.mark.parametrize("name", ["ad_char1", "ad_char4"])
def test_telea_made_in_a_worker_thread_changes_nothing(name, monkeypatch):
    pic, mask = _picture_and_mask(name)
    rgb = np.ascontiguousarray(pic[..., :3])
    small = cv2.dilate(mask.astype(np.uint8), _disc(3.0)) > 0
    tiny = np.zeros_like(small)
    tiny[100:140, 100:150] = True  # a hole small enough for FSR at full resolution
    tiny[-30:, -20:] = True  # touching the corner, where Telea's fill is blended in
    holes = (small, tiny)
    threaded = [completion.complete(rgb, h, method="multiscale", dilate_px=0) for h in holes]
    monkeypatch.setattr(completion, "_start", lambda fn, *args: _Done(fn(*args)))
    for h, got in zip(holes, threaded, strict=True):
        want = completion.complete(rgb, h, method="multiscale", dilate_px=0)
        np.testing.assert_array_equal(got, want)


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
