"""Alpha mattes and foreground colours for the layer textures (paper §6).

The paper extracts "an alpha matte for each layer" with Poisson matting [Sun et al. 2004];
charanim does the same around the character's outline, where a layer borders the
background. Three steps, each a function:

* :func:`trimap_from_mask` turns a hard mask (a segmentation, or the fitted mesh's
  rasterised outline) into a trimap: definite background, definite foreground and an
  unknown band around every outline.
* :func:`poisson_matte` solves Sun et al.'s *global* Poisson matting in the band.
* :func:`estimate_foreground` recovers the foreground colour F of the compositing equation
  ``I = alpha F + (1 - alpha) B`` at soft edges, so that a layer's edge does not carry the
  old background when the layer moves over a new one.

Everything is vectorised numpy / scipy / OpenCV: no Python loop visits a pixel.

Units: pictures are uint8; inside, colours are floats in [0, 1]; alpha is float32 in [0, 1].
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, TypeVar

import cv2
import numpy as np
import scipy.ndimage as ndi
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from charanim.errors import ImageError, InputError, NumericalError

T = TypeVar("T")

__all__ = [
    "TRIMAP_BACKGROUND",
    "TRIMAP_FOREGROUND",
    "TRIMAP_UNKNOWN",
    "estimate_foreground",
    "poisson_matte",
    "trimap_from_mask",
]

#: Trimap value of definite background pixels.
TRIMAP_BACKGROUND = 0
#: Trimap value of the unknown band, where the matte is solved for.
TRIMAP_UNKNOWN = 128
#: Trimap value of definite foreground pixels.
TRIMAP_FOREGROUND = 255

# Regulariser of the denominator F - B (colour units in [0, 1]): where the foreground and
# the background colours are closer than about this, the picture says little about alpha,
# and the gradient field fades to zero so the matte interpolates harmonically instead.
_EPS_FB = 0.06
# Weight of the weak pull of each unknown alpha towards its per-pixel colour-projection
# estimate; it keeps the system definite where an unknown region touches no known pixel
# and is far too small to bend the Poisson solution elsewhere.
_PRIOR_WEIGHT = 1e-3
# Weight of the pull towards a guide matte where F = B (it falls as |F - B| grows).
_GUIDE_WEIGHT = 4.0
# Sun et al.'s refinement: an unknown pixel with alpha above this (below 1 - this) whose
# colour is within _NEAR of F (of B) joins the definite foreground (background).
_SURE = 0.95
_NEAR = 0.08


# -- validation, shared by charanim.completion and charanim.textures ------------------------


def _check_image(name: str, value: Any, channels: tuple[int, ...] = (3, 4)) -> NDArray[np.uint8]:
    """``value`` as a C-contiguous (H, W, C) uint8 array, C in ``channels``, or ImageError."""
    arr = np.asarray(value)
    want = "|".join(str(c) for c in channels)
    if arr.dtype != np.uint8:
        raise ImageError(f"{name} must be a uint8 array of shape (H, W, {want}), got {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] not in channels or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ImageError(f"{name} must have shape (H, W, {want}) with H, W > 0, got {arr.shape}")
    return np.ascontiguousarray(arr)


def _check_mask(
    name: str, value: Any, shape: tuple[int, int], *, nonempty: bool = False
) -> NDArray[np.float32]:
    """``value`` as an (H, W) float32 array in [0, 1] of the given shape, or InputError."""
    arr = np.asarray(value)
    if arr.ndim != 2:
        raise InputError(f"{name} must be an (H, W) array, got shape {arr.shape}")
    if arr.shape != shape:
        raise InputError(
            f"{name} is {arr.shape[1]}x{arr.shape[0]} pixels but the picture is "
            f"{shape[1]}x{shape[0]}"
        )
    if arr.dtype == np.bool_:
        out = arr.astype(np.float32)
    elif np.issubdtype(arr.dtype, np.number):
        out = arr.astype(np.float32)
        if not np.isfinite(out).all():
            raise InputError(f"{name} holds NaN or infinite values")
        if arr.dtype == np.uint8 and out.max() > 1.0:
            out /= 255.0
        if out.min() < 0.0 or out.max() > 1.0:
            raise InputError(f"{name} must hold values in [0, 1] (or 0..255 as uint8)")
    else:
        raise InputError(f"{name} must be a boolean or numeric array, got {arr.dtype}")
    if nonempty and not (out > 0.5).any():
        raise InputError(f"{name} is empty (no pixel above 0.5)")
    return out


def _check_band(band_px: Any) -> float:
    if isinstance(band_px, bool) or not isinstance(band_px, int | float | np.integer | np.floating):
        raise InputError(f"band_px must be a positive number of pixels, got {band_px!r}")
    band = float(band_px)
    if not np.isfinite(band) or band <= 0:
        raise InputError(f"band_px must be a positive number of pixels, got {band_px!r}")
    return band


def _check_trimap(value: Any, shape: tuple[int, int]) -> NDArray[np.uint8]:
    tri = np.asarray(value)
    if tri.ndim != 2 or tri.shape != shape:
        raise InputError(
            f"trimap must have the picture's shape {shape}, got {tri.shape}"
            if tri.ndim == 2
            else f"trimap must be an (H, W) array, got shape {tri.shape}"
        )
    if tri.dtype != np.uint8:
        raise InputError(f"trimap must be uint8 (0, 128, 255), got {tri.dtype}")
    bad = (tri != TRIMAP_BACKGROUND) & (tri != TRIMAP_UNKNOWN) & (tri != TRIMAP_FOREGROUND)
    if bad.any():
        raise InputError("trimap must hold only 0 (background), 128 (unknown) and 255 (foreground)")
    return tri


def _start(fn: Callable[..., T], *args: Any) -> Future[T]:
    """``fn(*args)`` run in a worker thread, for work whose heavy kernels release the GIL
    (OpenCV's, numpy's, scipy.ndimage's distance transform), so that two cores share it."""
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="charanim-matting")
    try:
        return pool.submit(fn, *args)
    finally:
        pool.shutdown(wait=False)


def _to_float_rgb(image: NDArray[np.uint8]) -> NDArray[np.float32]:
    return image[..., :3].astype(np.float32) * np.float32(1.0 / 255.0)


# -- the trimap ------------------------------------------------------------------------------


def _distance_outside(mask: NDArray[np.bool_]) -> NDArray[np.float32]:
    """Euclidean distance of every pixel outside ``mask`` to the nearest pixel inside it."""
    dist = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.asarray(dist, np.float32)


def trimap_from_mask(mask: Any, band_px: float) -> NDArray[np.uint8]:
    """A trimap with an unknown band around every outline of a mask.

    Parameters
    ----------
    mask : (H, W) bool or float array
        The foreground (a float mask is thresholded at 0.5), e.g. a segmentation or the
        rasterised outline of the fitted mesh (paper §6).
    band_px : float
        Half-width of the unknown band: pixels closer than this to the outline, on either
        side, are unknown.

    Returns
    -------
    trimap : (H, W) uint8 array
        :data:`TRIMAP_BACKGROUND` (0), :data:`TRIMAP_UNKNOWN` (128) or
        :data:`TRIMAP_FOREGROUND` (255).

    Raises
    ------
    InputError
        The mask is not 2-D, holds values outside [0, 1], or is empty; ``band_px`` is not
        a positive number.
    """
    arr = np.asarray(mask)
    if arr.ndim != 2:
        raise InputError(f"mask must be an (H, W) array, got shape {arr.shape}")
    fg = _check_mask("mask", arr, arr.shape, nonempty=True) > 0.5
    band = _check_band(band_px)
    # A pixel centre at distance d from the nearest pixel across the outline lies about
    # d - 0.5 from the outline itself.
    near_outline = (_distance_outside(fg) <= band + 0.5) & ~fg
    near_outline |= (_distance_outside(~fg) <= band + 0.5) & fg
    trimap = np.where(fg, TRIMAP_FOREGROUND, TRIMAP_BACKGROUND).astype(np.uint8)
    trimap[near_outline] = TRIMAP_UNKNOWN
    return trimap


# -- foreground / background colour estimates ------------------------------------------------


def _propagate(colours: NDArray[np.float32], known: NDArray[np.bool_], sigma: float) -> np.ndarray:
    """Every pixel gets the colour of the nearest ``known`` pixel, then a Gaussian blur.

    This is Sun et al.'s estimate of F (or B) in the unknown region: the nearest definite
    colour, smoothed to suppress noise and texture.
    """
    iy, ix = ndi.distance_transform_edt(~known, return_distances=False, return_indices=True)
    out = colours[iy, ix]
    if sigma > 0:
        out = cv2.GaussianBlur(out, (0, 0), sigmaX=sigma, sigmaY=sigma)
    return out


def _local_mean(
    colours: NDArray[np.float32], known: NDArray[np.bool_], sigma: float
) -> NDArray[np.float32]:
    """Gaussian-weighted mean of the ``known`` colours around each pixel (normalised
    convolution), falling back on the nearest known colour where none is near."""
    nearest_next = _start(_propagate, colours, known, 0.0)
    w = cv2.GaussianBlur(known.astype(np.float32), (0, 0), sigmaX=sigma, sigmaY=sigma)
    num = cv2.GaussianBlur(colours * known[..., None], (0, 0), sigmaX=sigma, sigmaY=sigma)
    nearest = nearest_next.result()
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = num / w[..., None]
    far = w < 1e-3
    mean[far] = nearest[far]
    return mean.astype(np.float32)


# -- Poisson matting ------------------------------------------------------------------------


def _solve_poisson(
    colour: NDArray[np.float32],
    diff: NDArray[np.float32],
    alpha_known: NDArray[np.float32],
    unknown: NDArray[np.bool_],
    prior: NDArray[np.float32],
    prior_weight: NDArray[np.float32],
) -> NDArray[np.float64]:
    """Least-squares alpha on the unknown pixels from the guidance field grad I / (F - B).

    Minimises the sum over 4-neighbour edges (p, q) touching an unknown pixel of
    ``(alpha_q - alpha_p - g_pq)^2`` with ``g_pq = d . (I_q - I_p) / (|d|^2 + eps^2)``,
    ``d = (F - B)`` averaged over p and q (the colour projection of Sun et al.'s
    ``grad alpha = grad I / (F - B)``); its normal equations are the 5-point Poisson
    equation ``Laplace(alpha) = div(g)`` with Dirichlet values from the known pixels and
    no flux through the picture's border. Each unknown alpha is also pulled towards
    ``prior`` with ``prior_weight`` (a data term on the diagonal).
    """
    h, w = unknown.shape
    n = int(unknown.sum())
    index = np.full((h, w), -1, np.int64)
    index[unknown] = np.arange(n)
    flat_index = index.ravel()
    known_alpha = alpha_known.ravel().astype(np.float64)
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    diag = np.zeros(n)
    rhs = np.zeros(n)
    # The edges (p, p + step) with an unknown end, in raster order of p.
    for touching, step in (
        (unknown[:, :-1] | unknown[:, 1:], 1),  # horizontal edges
        (unknown[:-1, :] | unknown[1:, :], w),  # vertical edges
    ):
        r, c = np.nonzero(touching)
        p = r * w + c
        q = p + step
        ip, iq = flat_index[p], flat_index[q]
        cp = colour.reshape(-1, 3)
        dp = diff.reshape(-1, 3)
        d = 0.5 * (dp[p] + dp[q])
        g = np.einsum("ij,ij->i", d, cp[q] - cp[p]) / (np.einsum("ij,ij->i", d, d) + _EPS_FB**2)
        # Alpha cannot change by more than 1 between neighbours: a larger step of I is an
        # edge of F or B (a stroke inside the band), not of the matte.
        np.clip(g, -1.0, 1.0, out=g)
        # Row of p: alpha_p - alpha_q = -g; row of q: alpha_q - alpha_p = +g.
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
    lap = sp.csc_matrix((v, (r, c)), shape=(n, n))
    with np.errstate(all="ignore"):
        sol = spla.spsolve(lap, rhs)
    if not np.isfinite(sol).all():
        raise NumericalError("Poisson matting: the sparse solve returned non-finite values")
    return np.asarray(sol)


def poisson_matte(
    image: Any,
    trimap: Any,
    *,
    iterations: int = 3,
    sigma: float | None = None,
    guide: Any = None,
) -> NDArray[np.float32]:
    """Global Poisson matting [Sun et al. 2004], as the paper's §6 uses for each layer.

    In the unknown region of the trimap the matte gradient is approximated by
    ``grad alpha ~ grad I / (F - B)``: the picture's gradient divided by the difference of
    the foreground and background colours, which are taken to vary slowly across the band.
    For colour pictures the division is the projection on ``F - B``:
    ``grad alpha ~ (F - B) . grad I / |F - B|^2``, with the denominator regularised where
    F and B are alike (there the picture does not determine alpha and the matte falls back
    to harmonic interpolation between the known sides). Alpha then solves the Poisson
    equation ``Laplace(alpha) = div(grad I / (F - B))`` on the unknown pixels with the
    trimap's 0 and 1 as Dirichlet boundary (a sparse 5-point Laplacian over the unknown
    pixels only, one sparse direct solve).

    F and B in the band are the nearest definite foreground and background colours,
    Gaussian-smoothed (Sun et al. §3). As in Sun et al., the estimate is iterated: unknown
    pixels whose alpha is above 0.95 (below 0.05) and whose colour is close to F (to B)
    join the definite foreground (background), F and B are re-estimated from the grown
    regions, and the matte is solved again.

    Parameters
    ----------
    image : (H, W, 3) or (H, W, 4) uint8 array
        The picture; an alpha channel is ignored.
    trimap : (H, W) uint8 array
        0 background, 128 unknown, 255 foreground (see :func:`trimap_from_mask`). It must
        have at least one definite foreground and one definite background pixel.
    iterations : int
        Number of solves (1 = no refinement of F and B).
    sigma : float, optional
        Standard deviation, in pixels, of the Gaussian that smooths F and B; by default a
        third of the unknown band's half-width, at least 1.
    guide : (H, W) float array, optional
        A matte to fall back on where F and B are alike and the picture cannot tell (a
        white-filled drawing on white paper), e.g. the hard mask the trimap came from,
        slightly blurred. Each unknown alpha is pulled towards it with a weight
        ``4 eps^2 / (|F - B|^2 + eps^2)`` (eps = 0.06): 4 where F = B (against the
        Laplacian's 4 neighbours), 0.4 where they differ by 3 eps, so where the picture
        is informative Poisson's answer stands. Without a guide the
        pull is towards the per-pixel colour projection
        ``(I - B) . (F - B) / |F - B|^2``, with a negligible weight (1e-3) that only keeps
        the system definite.

    Returns
    -------
    alpha : (H, W) float32 array
        In [0, 1]; equal to the trimap on its definite pixels.

    Raises
    ------
    ImageError
        ``image`` is not an (H, W, 3|4) uint8 array.
    InputError
        The trimap's shape or values are wrong, or it has no definite foreground or no
        definite background.
    NumericalError
        The sparse solve failed.
    """
    img = _check_image("image", image)
    tri = _check_trimap(trimap, img.shape[:2])
    if isinstance(iterations, bool) or not isinstance(iterations, int | np.integer):
        raise InputError(f"iterations must be a positive int, got {iterations!r}")
    if iterations < 1:
        raise InputError(f"iterations must be a positive int, got {iterations!r}")
    guide_f = None if guide is None else _check_mask("guide", guide, tri.shape)
    fg = tri == TRIMAP_FOREGROUND
    bg = tri == TRIMAP_BACKGROUND
    unknown = tri == TRIMAP_UNKNOWN
    if not fg.any():
        raise InputError("trimap has no definite foreground (255) pixel")
    if not bg.any():
        raise InputError("trimap has no definite background (0) pixel")
    alpha = fg.astype(np.float32)
    if not unknown.any():
        return alpha

    if sigma is None:
        # The band's half-width is the largest distance of an unknown pixel to a known one.
        half = float(_distance_outside(~unknown).max())
        sigma = max(1.0, half / 3.0)
    sigma = float(sigma)

    # Work on the unknown region's bounding box, grown enough for the nearest-colour
    # search and the smoothing; fall back on the whole picture if that box lacks a side.
    ys, xs = np.nonzero(unknown)
    pad = int(np.ceil(4 * sigma)) + 2 + int(np.ceil(_distance_outside(~unknown).max()))
    y0, y1 = max(0, ys.min() - pad), min(tri.shape[0], ys.max() + pad + 1)
    x0, x1 = max(0, xs.min() - pad), min(tri.shape[1], xs.max() + pad + 1)
    box = (slice(y0, y1), slice(x0, x1))
    if not (fg[box].any() and bg[box].any()):
        box = (slice(None), slice(None))
    colour = _to_float_rgb(img[box])
    fg_b, bg_b, unk_b = fg[box].copy(), bg[box].copy(), unknown[box].copy()
    alpha_b = fg_b.astype(np.float32)

    for it in range(iterations):
        f_next = _start(_propagate, colour, fg_b, sigma)
        b_est = _propagate(colour, bg_b, sigma)
        f_est = f_next.result()
        diff = (f_est - b_est).astype(np.float32)
        # The pull of each unknown alpha (the solve reads nothing else of these arrays).
        c_u, d_u = colour[unk_b], diff[unk_b]
        fb2 = np.einsum("nc,nc->n", d_u, d_u)
        prior = np.zeros(unk_b.shape, np.float32)
        weight = np.zeros(unk_b.shape, np.float32)
        if guide_f is None:
            with np.errstate(divide="ignore", invalid="ignore"):
                proj = np.einsum("nc,nc->n", c_u - b_est[unk_b], d_u) / (fb2 + _EPS_FB**2)
            prior[unk_b] = np.clip(proj, 0.0, 1.0)
            weight[unk_b] = _PRIOR_WEIGHT
        else:
            prior[unk_b] = guide_f[box][unk_b]
            weight[unk_b] = _GUIDE_WEIGHT * _EPS_FB**2 / (fb2 + _EPS_FB**2)
        sol = _solve_poisson(colour, diff, fg_b.astype(np.float32), unk_b, prior, weight)
        alpha_b[unk_b] = np.clip(sol, 0.0, 1.0)
        if it == iterations - 1:
            break
        a_u = alpha_b[unk_b]
        near_f = np.linalg.norm(c_u - f_est[unk_b], axis=1) < _NEAR
        near_b = np.linalg.norm(c_u - b_est[unk_b], axis=1) < _NEAR
        grow_f = np.zeros_like(unk_b)
        grow_b = np.zeros_like(unk_b)
        grow_f[unk_b] = (a_u > _SURE) & near_f
        grow_b[unk_b] = (a_u < 1.0 - _SURE) & near_b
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


# -- foreground colours ---------------------------------------------------------------------

# Weight of the prior colour (the local mean of definite foreground) against the
# compositing equation: at alpha = 0.5 the equation gets ~90 % of the say, at alpha = 0.1
# the prior ~80 %, at alpha = 1 the picture colour is kept as it is.
_FG_PRIOR = 0.05
_DEFINITE = 0.98


def estimate_foreground(
    image: Any, alpha: Any, background: Any = None, *, sigma: float = 3.0
) -> NDArray[np.float32]:
    """Foreground colours F of ``I = alpha F + (1 - alpha) B`` where alpha is soft.

    Per pixel, F minimises ``|alpha F + (1 - alpha) B - I|^2 + lam (1 - alpha) |F - F0|^2``
    in closed form: ``F = (alpha (I - (1 - alpha) B) + lam (1 - alpha) F0) /
    (alpha^2 + lam (1 - alpha))``. The prior F0 is the Gaussian-weighted mean of the nearby
    definite-foreground colours (alpha >= 0.98); it takes over where alpha -> 0 and the
    equation alone would amplify every error of B by (1 - alpha) / alpha. At alpha = 1,
    F = I exactly. (OpenCV has no foreground estimator: ``cv2.ximgproc`` offers guided and
    joint-bilateral filters, not matting; a multilevel solver such as Germer et al. 2020
    would smooth F further, at many times the cost.)

    Parameters
    ----------
    image : (H, W, 3) or (H, W, 4) uint8 array
        The picture I (an alpha channel is ignored).
    alpha : (H, W) float array
        The matte, in [0, 1] (e.g. from :func:`poisson_matte`).
    background : (H, W, 3|4) uint8 array, optional
        An estimate of B, such as the completed background (:func:`charanim.completion.
        complete`); by default the Gaussian-weighted mean of the nearby definite-background
        colours (alpha <= 0.02).
    sigma : float
        Standard deviation, in pixels, of the local means F0 (and B when not given).

    Returns
    -------
    foreground : (H, W, 3) float32 array
        F in the picture's units, 0..255; equal to the picture where alpha = 1 and to F0
        where alpha = 0.

    Raises
    ------
    ImageError
        ``image`` or ``background`` is not an (H, W, 3|4) uint8 array.
    InputError
        ``alpha`` has the wrong shape or values outside [0, 1], or has no definite
        foreground pixel.
    """
    img = _check_image("image", image)
    a = _check_mask("alpha", alpha, img.shape[:2])
    if isinstance(sigma, bool) or not np.isfinite(sigma) or sigma <= 0:
        raise InputError(f"sigma must be a positive number of pixels, got {sigma!r}")
    colour = _to_float_rgb(img)
    definite_f = a >= _DEFINITE
    if not definite_f.any():
        raise InputError("alpha has no definite foreground pixel (alpha >= 0.98)")
    f0 = _local_mean(colour, definite_f, sigma)
    if background is None:
        definite_b = a <= 1.0 - _DEFINITE
        b = _local_mean(colour, definite_b, sigma) if definite_b.any() else f0
    else:
        bgi = _check_image("background", background)
        if bgi.shape[:2] != img.shape[:2]:
            raise InputError(
                f"background is {bgi.shape[1]}x{bgi.shape[0]} pixels but the picture is "
                f"{img.shape[1]}x{img.shape[0]}"
            )
        b = _to_float_rgb(bgi)
    a3 = a[..., None]
    lam = _FG_PRIOR * (1.0 - a3)
    f = (a3 * (colour - (1.0 - a3) * b) + lam * f0) / (a3 * a3 + lam + 1e-12)
    f = np.clip(f, 0.0, 1.0) * np.float32(255.0)
    return np.where(a3 >= 1.0, img[..., :3], f).astype(np.float32)
