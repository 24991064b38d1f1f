"""Snapping a fitted template's outline to the character's silhouette (paper §6).

"Depending on the mismatch between the contour of the template and the character in the
input image, the boundaries of D are 'snapped' to the character's silhouette using a
2D-snakes approach [Kass et al. 1987]." Each layer's outline is snapped in three steps:

1. a search along each outline vertex's normal for the nearest place where the silhouette
   goes from inside to outside, no further inwards than most of the way to the bone (so
   the outline cannot cross it) and no further outwards than a limit that grows with the
   limb's width (a far edge belongs to something else);
2. a Kass snake (:func:`skimage.segmentation.active_contour`) started there on the blurred
   silhouette, which pulls the vertices onto the edge while keeping the outline smooth;
3. a projection of the snake onto the nearest silhouette edge pixel.

A vertex has *no evidence*, and keeps the template's shape, when the search finds no edge,
when it lies over another layer of the template (that edge is the other layer's), or when
its offset disagrees with its neighbours' (median test).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from skimage.filters import gaussian
from skimage.segmentation import active_contour

__all__ = ["outline_normals", "snap_loop"]

F64 = NDArray[np.float64]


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
    silhouette: NDArray[np.float32],
    inward: F64,
    outward: F64,
    *,
    blocked: NDArray[np.bool_] | None = None,
    snake: bool = True,
    step: float = 0.5,
) -> tuple[F64, NDArray[np.bool_]]:
    """Snap one closed outline to the silhouette's edge (paper §6, Kass et al. 1987).

    Parameters
    ----------
    points : (N, 2) float array
        The outline of a layer of D, ordered (region on the left).
    silhouette : (H, W) float32 array
        Foreground coverage in [0, 1].
    inward, outward : (N,) float arrays
        How far (pixels) each vertex may move inwards and outwards along its normal.
    blocked : (N,) bool array, optional
        Vertices without evidence from the start (over another layer).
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
    n = len(points)
    normals = outline_normals(points)
    reach = float(max(inward.max(initial=0.0), outward.max(initial=0.0), step))
    s = np.arange(-reach, reach + step, step)
    s = s[np.abs(s) <= reach + 1e-9]
    xy = points[:, None, :] + s[None, :, None] * normals[:, None, :]
    vals = _sample(silhouette, xy) - 0.5  # (N, S): > 0 inside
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
    # Outliers against their neighbours carry no evidence (a gap, another limb's edge).
    if valid.sum() >= 5:
        med = _median_periodic(offset, valid, 3)
        tol = np.maximum(0.35 * (inward + outward), 2.0)
        valid &= np.abs(offset - np.nan_to_num(med)) <= tol
    target = points + offset[:, None] * normals
    out = points.copy()
    if not valid.any():
        return out, valid
    edge = _edge(silhouette)
    if snake and valid.sum() >= 8:
        smooth = gaussian(silhouette.astype(np.float64), sigma=1.5, preserve_range=True)
        init = np.where(valid[:, None], target, points)[:, ::-1]  # (row, col)
        moved = active_contour(
            smooth,
            init,
            alpha=0.002,
            beta=0.05,
            w_line=0.0,
            w_edge=1.0,
            gamma=0.05,
            max_px_move=0.5,
            max_num_iter=60,
            boundary_condition="periodic",
        )[:, ::-1]
        # A snake that slid along the edge or away from the search result is not trusted.
        keep = np.linalg.norm(moved - target, axis=1) <= max(1.5, 2 * step)
        target = np.where(keep[:, None], moved, target)
    # Project onto the nearest edge pixel (the edge lies half a pixel outside it).
    near = _nearest_edge(edge, target)
    ok = np.linalg.norm(near - target, axis=1) <= 1.5
    target = np.where(ok[:, None], near, target)
    out[valid] = target[valid]
    return out, valid


def _edge(silhouette: NDArray[np.float32]) -> NDArray[np.bool_]:
    fg = silhouette > 0.5
    return fg & ~ndimage.binary_erosion(fg, border_value=0)


def _nearest_edge(edge: NDArray[np.bool_], xy: F64) -> F64:
    """Nearest edge pixel centre of each point, shifted half a pixel outwards of it."""
    if not edge.any():
        return xy
    h, w = edge.shape
    ij = np.round(xy[:, ::-1]).astype(np.int64)
    ij[:, 0] = np.clip(ij[:, 0], 0, h - 1)
    ij[:, 1] = np.clip(ij[:, 1], 0, w - 1)
    _, (ri, ci) = ndimage.distance_transform_edt(~edge, return_indices=True)
    p = np.stack([ci[ij[:, 0], ij[:, 1]], ri[ij[:, 0], ij[:, 1]]], axis=1).astype(np.float64)
    # Keep the sub-pixel position along the edge: move only along the offset's direction.
    d = xy - p
    dn = np.linalg.norm(d, axis=1, keepdims=True)
    return np.where(dn > 0.5, p + 0.5 * d / np.maximum(dn, 1e-12), xy)
