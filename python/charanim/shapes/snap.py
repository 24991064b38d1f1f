"""Snapping a fitted template's outline to the character's silhouette (paper §6).

"Depending on the mismatch between the contour of the template and the character in the
input image, the boundaries of D are 'snapped' to the character's silhouette using a
2D-snakes approach [Kass et al. 1987]." Each layer's outline is snapped in three steps:

1. a search along each outline vertex's normal for the nearest place where the silhouette
   goes from inside to outside, no further inwards than most of the way to the bone (so
   the outline cannot cross it) and no further outwards than a limit that grows with the
   limb's width (a far edge belongs to something else);
2. a Kass snake (:func:`active_contour`) started there on the blurred silhouette, which
   pulls the vertices onto the edge while keeping the outline smooth;
3. a projection of the snake onto the nearest silhouette edge pixel.

A vertex has *no evidence*, and keeps the template's shape, when the search finds no edge,
when it lies over another layer of the template (that edge is the other layer's), or when
its offset disagrees with its neighbours' (median test).

What the steps need from the silhouette (its blurred edge energy as a spline, its edge
pixels and their distance transform) is an :class:`EdgeField`, built once per silhouette
and shared by every layer and snapping pass.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from charanim.errors import InputError

__all__ = ["EdgeField", "active_contour", "outline_normals", "snap_loop"]

F64 = NDArray[np.float64]

#: Blur of the silhouette the snake runs on (pixels).
SNAKE_SIGMA = 1.5


class EdgeField:
    """What snapping needs from one silhouette, each part computed once, when first used.

    Parameters
    ----------
    silhouette : (H, W) float array
        Foreground coverage in [0, 1].

    Raises
    ------
    InputError
        ``silhouette`` is not a non-empty 2-D array.

    Attributes
    ----------
    silhouette : (H, W) float array
        As given (other dtypes become float32).
    """

    def __init__(self, silhouette: NDArray[np.floating]) -> None:
        sil = np.asarray(silhouette)
        if sil.dtype.kind != "f":
            sil = sil.astype(np.float32)
        if sil.ndim != 2 or 0 in sil.shape:
            raise InputError(f"silhouette must be a non-empty (H, W) array, got {sil.shape}")
        self.silhouette = sil

    @cached_property
    def energy(self) -> F64:
        """(H, W) float array: the Sobel magnitude of the blurred silhouette, the snake's
        image energy (``w_edge = 1``) as in :func:`skimage.segmentation.active_contour`."""
        smooth = ndimage.gaussian_filter(
            self.silhouette.astype(np.float64), SNAKE_SIGMA, mode="nearest", truncate=4.0
        )
        # skimage.filters.sobel: [1, 0, -1] across an axis, [1, 2, 1] / 4 along the other.
        g0 = ndimage.correlate1d(smooth, [-1.0, 0.0, 1.0], axis=0, mode="reflect")
        g0 = ndimage.correlate1d(g0, [0.25, 0.5, 0.25], axis=1, mode="reflect")
        g1 = ndimage.correlate1d(smooth, [-1.0, 0.0, 1.0], axis=1, mode="reflect")
        g1 = ndimage.correlate1d(g1, [0.25, 0.5, 0.25], axis=0, mode="reflect")
        return np.sqrt((g0 * g0 + g1 * g1) / 2.0)

    @cached_property
    def spline(self) -> F64:
        """(H + 2, W + 2) float array: coefficients of the quadratic B-splines (centred on
        the pixels, and one past each border) of the interpolating spline of
        :attr:`energy`, FITPACK's (``RectBivariateSpline(kx=2, ky=2, s=0)``)."""
        return _interpolating_spline(_interpolating_spline(self.energy, 0), 1)

    @cached_property
    def edge(self) -> NDArray[np.bool_]:
        """(H, W) bool array: foreground pixels with a background 4-neighbour (or on the
        picture's border)."""
        fg = self.silhouette > 0.5
        return fg & ~ndimage.binary_erosion(fg, border_value=0)

    @cached_property
    def nearest_edge_index(self) -> NDArray[np.int64]:
        """(2, H, W) int array: row and column of each pixel's nearest edge pixel."""
        _, idx = ndimage.distance_transform_edt(~self.edge, return_indices=True)
        return np.asarray(idx, dtype=np.int64)

    @cached_property
    def edge_distance(self) -> F64:
        """(H, W) float array: each pixel's distance to the nearest edge pixel centre."""
        rows, cols = np.indices(self.edge.shape)
        idx = self.nearest_edge_index
        dr = (idx[0] - rows).astype(np.float64)
        dc = (idx[1] - cols).astype(np.float64)
        return np.sqrt(dr * dr + dc * dc)

    def gradient(self, xy: F64) -> F64:
        """The gradient of the energy's spline at pixel positions (x, y).

        Points outside the picture are clamped onto it, as FITPACK's evaluation does.

        Parameters
        ----------
        xy : (N, 2) float array

        Returns
        -------
        (N, 2) float array
            ``(d/dx, d/dy)``.
        """
        c = self.spline
        h, w = c.shape[0] - 2, c.shape[1] - 2
        ix, wx, dwx = _quadratic_weights(np.clip(xy[:, 0], 0.0, w - 1.0))
        iy, wy, dwy = _quadratic_weights(np.clip(xy[:, 1], 0.0, h - 1.0))
        block = c[iy[:, :, None], ix[:, None, :]]  # (N, 3 rows, 3 columns)
        gx = np.einsum("nij,ni,nj->n", block, wy, dwx)
        gy = np.einsum("nij,ni,nj->n", block, dwy, wx)
        return np.stack([gx, gy], axis=1)


#: The pole of the quadratic B-spline's interpolation filter, ``z^2 + 6 z + 1 = 0``.
_POLE = 2.0 * np.sqrt(2.0) - 3.0


def _interpolating_spline(values: F64, axis: int) -> F64:
    """Coefficients of the quadratic spline through ``values`` along ``axis``.

    The spline is FITPACK's interpolating one (``s = 0``, knots at the half samples but
    for the first and the last): written in the uniform B-splines centred on the samples,
    one more past each end, its coefficients satisfy the interpolation conditions and
    have no jump of the second derivative at 0.5 and m - 1.5 (zero third differences at
    both ends). They are the mirrored solution (:func:`scipy.ndimage.spline_filter1d`)
    plus the two decaying solutions of the filter that meet those two conditions.

    Parameters
    ----------
    values : (..., m, ...) float array
    axis : int

    Returns
    -------
    float array
        ``m + 2`` long along ``axis``: coefficient ``k`` belongs to the B-spline centred
        on sample ``k - 1``.
    """
    f = np.moveaxis(values, axis, 0)
    m = f.shape[0]
    if m < 3:  # too short for FITPACK; held constant past the ends
        return np.moveaxis(np.concatenate([f[:1], f, f[-1:]], axis=0), 0, axis)
    part = ndimage.spline_filter1d(f, order=2, axis=0, mode="mirror")
    part = np.concatenate([part[1:2], part, part[m - 2 : m - 1]], axis=0)
    k = np.arange(-1, m + 1, dtype=np.float64)
    h1 = _POLE ** (k + 1.0)  # 1 before the first sample, decaying inwards
    h2 = _POLE ** (m - k)  # 1 after the last sample

    def left(c: F64) -> F64:
        return -c[0] + 3.0 * c[1] - 3.0 * c[2] + c[3]

    def right(c: F64) -> F64:
        return -c[-1] + 3.0 * c[-2] - 3.0 * c[-3] + c[-4]

    a11, a12, a21, a22 = left(h1), left(h2), right(h1), right(h2)
    r1, r2 = -left(part), -right(part)
    det = a11 * a22 - a12 * a21
    ca = (r1 * a22 - a12 * r2) / det
    cb = (a11 * r2 - a21 * r1) / det
    extra = (slice(None),) + (None,) * (f.ndim - 1)
    out = part + ca[None] * h1[extra] + cb[None] * h2[extra]
    return np.moveaxis(out, 0, axis)


def _quadratic_weights(t: F64) -> tuple[NDArray[np.int64], F64, F64]:
    """Indices into :attr:`EdgeField.spline`, values and derivatives of the three
    quadratic B-splines non-zero at each of ``t`` (N,), samples ``0 <= t <= m - 1``."""
    i0 = np.floor(t + 0.5)
    u = t - i0  # in [-0.5, 0.5)
    idx = i0.astype(np.int64)[:, None] + np.arange(3)[None]  # samples i0 - 1 .. i0 + 1
    val = np.stack([0.5 * (0.5 - u) ** 2, 0.75 - u * u, 0.5 * (0.5 + u) ** 2], axis=1)
    der = np.stack([u - 0.5, -2.0 * u, u + 0.5], axis=1)
    return idx, val, der


def active_contour(
    field: EdgeField,
    snake: F64,
    *,
    alpha: float = 0.002,
    beta: float = 0.05,
    gamma: float = 0.05,
    max_px_move: float = 0.5,
    max_num_iter: int = 60,
    convergence: float = 0.1,
) -> F64:
    """A closed Kass snake on the edge energy of a silhouette (Kass et al. 1987).

    The semi-implicit scheme of :func:`skimage.segmentation.active_contour` (periodic
    boundary, ``w_line = 0``, ``w_edge = 1``), with its image force the gradient of the
    same quadratic interpolating spline of the energy, and its internal energy's system
    solved in the Fourier domain: a closed snake's matrix is circulant.

    Parameters
    ----------
    field : EdgeField
    snake : (N, 2) float array
        The closed contour, (x, y) pixels.
    alpha, beta : float
        Weights of the contour's length and curvature.
    gamma : float
        Time step.
    max_px_move : float
        Largest move of a point per iteration (pixels).
    max_num_iter : int
    convergence : float
        Stop when the contour is within this (pixels, L1 over a point, max over points) of
        one of its last ten positions.

    Returns
    -------
    (N, 2) float array
    """
    xy = np.array(snake, dtype=np.float64)
    n = len(xy)
    # First column of A + gamma I, A = -alpha D2 + beta D4 with periodic differences.
    col = np.zeros(n)
    np.add.at(
        col,
        np.array([0, 1, -1, 2, -2]) % n,
        [2 * alpha + 6 * beta + gamma, -alpha - 4 * beta, -alpha - 4 * beta, beta, beta],
    )
    eig = np.fft.rfft(col)
    order = 10
    saved = np.empty((order, n, 2))
    for i in range(max_num_iter):
        rhs = gamma * xy + field.gradient(xy)
        moved = np.fft.irfft(np.fft.rfft(rhs, axis=0) / eig[:, None], n=n, axis=0)
        xy += max_px_move * np.tanh(moved - xy)
        # Compare with several earlier positions: the snake may oscillate.
        j = i % (order + 1)
        if j < order:
            saved[j] = xy
        elif np.min(np.max(np.abs(saved - xy[None]).sum(axis=2), axis=1)) < convergence:
            break
    return xy


def outline_normals(points: F64) -> F64:
    """Outward unit normals of a closed outline.

    Parameters
    ----------
    points : (N, 2) float array
        The loop, with the region on its left in (x, y) (the order of
        :func:`charanim.shapes.templates.boundary_loop`).

    Returns
    -------
    (N, 2) float array
    """
    d_next = np.roll(points, -1, axis=0) - points
    d_prev = points - np.roll(points, 1, axis=0)
    d = d_next / np.maximum(np.linalg.norm(d_next, axis=1, keepdims=True), 1e-12)
    d += d_prev / np.maximum(np.linalg.norm(d_prev, axis=1, keepdims=True), 1e-12)
    n = np.stack([d[:, 1], -d[:, 0]], axis=1)  # right of the direction of travel: outwards
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _sample(image: NDArray[np.float32], xy: F64) -> F64:
    """Bilinear samples of ``image`` at (..., 2) pixel positions (x, y), 0 outside."""
    flat = xy.reshape(-1, 2)
    v = ndimage.map_coordinates(image, [flat[:, 1], flat[:, 0]], order=1, mode="constant")
    return v.reshape(xy.shape[:-1])


def _median_periodic(x: F64, valid: NDArray[np.bool_], k: int) -> F64:
    """Median of the valid values in a periodic window of ``2k + 1`` around each entry."""
    n = len(x)
    idx = (np.arange(n)[:, None] + np.arange(-k, k + 1)[None]) % n
    win = np.where(valid[idx], x[idx], np.nan)
    out = np.full(n, np.nan)
    ok = valid[idx].any(axis=1)
    out[ok] = np.nanmedian(win[ok], axis=1)
    return out


def snap_loop(
    points: F64,
    silhouette: NDArray[np.float32] | EdgeField,
    inward: F64,
    outward: F64,
    *,
    blocked: NDArray[np.bool_] | None = None,
    through: NDArray[np.bool_] | None = None,
    snake: bool = True,
    step: float = 0.5,
) -> tuple[F64, NDArray[np.bool_]]:
    """Snap one closed outline to the silhouette's edge (paper §6, Kass et al. 1987).

    Parameters
    ----------
    points : (N, 2) float array
        The outline of a layer of D, ordered (region on the left).
    silhouette : (H, W) float32 array or EdgeField
        Foreground coverage in [0, 1]; an :class:`EdgeField` of it is reused across calls.
    inward, outward : (N,) float arrays
        How far (pixels) each vertex may move inwards and outwards along its normal.
    blocked : (N,) bool array, optional
        Vertices without evidence from the start (over another layer).
    through : (H, W) bool array, optional
        Where other layers lie: an edge found outwards beyond them is theirs (the outer
        edge of an arm hanging beside the trunk), not this outline's, and gives no evidence.
    snake : bool
        Refine with an active contour (step 2); ``False`` projects the search result.
    step : float
        Search step along the normals, pixels.

    Returns
    -------
    snapped : (N, 2) float array
        New positions; vertices without evidence keep theirs.
    valid : (N,) bool array
        The vertices that found the silhouette's edge.
    """
    field = silhouette if isinstance(silhouette, EdgeField) else EdgeField(silhouette)
    n = len(points)
    normals = outline_normals(points)
    reach = float(max(inward.max(initial=0.0), outward.max(initial=0.0), step))
    s = np.arange(-reach, reach + step, step)
    s = s[np.abs(s) <= reach + 1e-9]
    xy = points[:, None, :] + s[None, :, None] * normals[:, None, :]
    vals = _sample(field.silhouette, xy) - 0.5  # (N, S): > 0 inside
    allowed = (s[None] >= -inward[:, None]) & (s[None] <= outward[:, None])
    cross = (vals[:, :-1] > 0) & (vals[:, 1:] <= 0) & allowed[:, :-1] & allowed[:, 1:]
    # Sub-sample position of each inside -> outside crossing, the nearest one wins.
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = vals[:, :-1] / (vals[:, :-1] - vals[:, 1:])
    pos = s[None, :-1] + step * np.nan_to_num(frac)
    dist = np.where(cross, np.abs(pos), np.inf)
    best = np.argmin(dist, axis=1)
    valid = np.isfinite(dist[np.arange(n), best])
    if blocked is not None:
        valid &= ~blocked
    offset = np.where(valid, pos[np.arange(n), best], 0.0)
    if through is not None and valid.any():
        h, w = through.shape
        ij = np.round(xy).astype(np.int64)
        ok = (ij[..., 0] >= 0) & (ij[..., 0] < w) & (ij[..., 1] >= 0) & (ij[..., 1] < h)
        theirs = np.zeros(ok.shape, dtype=bool)
        theirs[ok] = through[ij[ok][:, 1], ij[ok][:, 0]]
        # On the way out to the edge, past the outline's first pixel.
        way = (s[None] > 1.0) & (s[None] < offset[:, None] - 1.0)
        valid &= ~(theirs & way).any(axis=1)
    # Outliers against their neighbours carry no evidence (a gap, another limb's edge).
    if valid.sum() >= 5:
        med = _median_periodic(offset, valid, 3)
        tol = np.maximum(0.35 * (inward + outward), 2.0)
        valid &= np.abs(offset - np.nan_to_num(med)) <= tol
    target = points + offset[:, None] * normals
    out = points.copy()
    if not valid.any():
        return out, valid
    if snake and valid.sum() >= 8:
        init = np.where(valid[:, None], target, points)
        moved = active_contour(field, init)
        # A snake that slid along the edge or away from the search result is not trusted.
        keep = np.linalg.norm(moved - target, axis=1) <= max(1.5, 2 * step)
        target = np.where(keep[:, None], moved, target)
    # Project onto the nearest edge pixel (the edge lies half a pixel outside it).
    near = _nearest_edge(field, target)
    ok = np.linalg.norm(near - target, axis=1) <= 1.5
    target = np.where(ok[:, None], near, target)
    out[valid] = target[valid]
    return out, valid


def _nearest_edge(field: EdgeField, xy: F64) -> F64:
    """Nearest edge pixel centre of each point, shifted half a pixel outwards of it."""
    if not field.edge.any():
        return xy
    h, w = field.edge.shape
    ij = np.round(xy[:, ::-1]).astype(np.int64)
    ij[:, 0] = np.clip(ij[:, 0], 0, h - 1)
    ij[:, 1] = np.clip(ij[:, 1], 0, w - 1)
    ri, ci = field.nearest_edge_index
    p = np.stack([ci[ij[:, 0], ij[:, 1]], ri[ij[:, 0], ij[:, 1]]], axis=1).astype(np.float64)
    # Keep the sub-pixel position along the edge: move only along the offset's direction.
    d = xy - p
    dn = np.linalg.norm(d, axis=1, keepdims=True)
    return np.where(dn > 0.5, p + 0.5 * d / np.maximum(dn, 1e-12), xy)
