"""Cut a picture into per-layer textures and a background (paper §6).

"To generate textures for each animation layer, we decompose T' by a front-to-back
depth-peeling algorithm. For each of these layers, including the background, we complete
disoccluded texture regions using [...] image completion. Poisson-matting [Sun et al.
2004] is used to extract an alpha matte for each layer." :func:`cut_layers` does exactly
this, given each layer's coverage (the fitted mesh's layers rasterised) and the
character's silhouette:

1. The character's matte A (:func:`character_matte`): the picture's own alpha, the
   silhouette itself if it is soft, or Poisson matting in a band around the silhouette's
   outline if the silhouette is a hard mask.
2. Depth peeling: every character pixel (A > 0) belongs to the foremost layer covering it,
   or, where no layer covers it (the mesh is a little smaller than the silhouette), to the
   layer covering the nearest pixel. A layer's *visible* part is what it owns.
3. The background: the picture with the character (A > 0 or the silhouette, grown by the
   band) removed and completed (:func:`charanim.completion.complete`), opaque.
4. Foreground colours at soft edges (:func:`charanim.matting.estimate_foreground`, with the
   completed background as B), so that edges do not carry the old background.
5. Per layer: alpha = A on its visible part (soft only where the layer meets the
   background: the silhouette's band), the layer's coverage where it is hidden behind a
   front layer, 0 elsewhere. Colours: the visible part's foreground colours; the hidden
   part (disoccluded when the layer moves) is completed from the layer's own visible
   pixels only, never from the front layer's (a strip of ``band_px`` along the front
   layers is left out too, as the mesh's outline is only as exact as the fit), and so is
   a margin around the layer so that bilinear sampling at its edge does not fetch black.
   A drawn layer (paper and thin ink strokes, :func:`charanim.paper.paper_and_ink`) is
   completed from its paper alone and its outline drawn on along the hidden part's edge
   (:func:`charanim.paper.continue_outline`): Telea from every visible pixel smeared the
   strokes' ink into the paper.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
import scipy.ndimage as ndi
from numpy.typing import NDArray

from charanim.completion import complete
from charanim.errors import InputError
from charanim.matting import (
    _check_band,
    _check_image,
    _check_mask,
    _start,
    estimate_foreground,
    poisson_matte,
    trimap_from_mask,
)
from charanim.ownership import give_back_by_colour
from charanim.paper import continue_outline, paper_and_ink

__all__ = ["MATTE_MODES", "character_matte", "cut_layers", "default_band_px"]

# A silhouette counts as soft (a matte already) when at least this share of its outline
# pixels hold fractional values.
_SOFT_SHARE = 0.5
# Colours below this alpha are not used as a layer's own colours when its hidden part is
# completed (their foreground estimate leans on the prior).
_SOURCE_ALPHA = 0.5


def default_band_px(height: int, width: int) -> float:
    """Half-width of the matting band when none is given: 0.5 % of the picture's longer
    side, at least 2 pixels (3 for a 600-pixel picture, 10 for a 2000-pixel one)."""
    return max(2.0, round(0.005 * max(height, width)))


def _disc(radius: float) -> NDArray[np.uint8]:
    k = 2 * int(np.ceil(radius)) + 1
    return np.asarray(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)), np.uint8)


#: The values ``matte`` accepts in :func:`character_matte` and :func:`cut_layers`.
MATTE_MODES = ("auto", "poisson", "mask")


def character_matte(
    picture: Any, silhouette: Any, *, band_px: float | None = None, matte: str = "auto"
) -> np.ndarray:
    """The character's alpha matte, from what the inputs already say where they can.

    With ``matte="mask"`` the silhouette is the matte, whatever it is; with
    ``matte="poisson"`` it is Poisson-matted (rule 3) even if it is soft. With ``"auto"``
    the rule is, first match wins:

    1. The picture has an informative alpha channel (some pixel below 255, e.g. an RGBA
       drawing on a transparent background): that alpha.
    2. The silhouette is soft (at least half of its outline pixels are strictly between
       0 and 1: a matte or an antialiased mask): the silhouette.
    3. Otherwise the silhouette is a hard mask (a segmentation such as GrabCut's, the
       Animated Drawings masks, or the mesh's rasterised outline): Poisson matting
       [Sun et al. 2004] in a band of ``band_px`` around its outline
       (:func:`charanim.matting.poisson_matte` on :func:`charanim.matting.trimap_from_mask`),
       guided by the mask where foreground and background colours are alike.

    Parameters
    ----------
    picture : (H, W, 3) or (H, W, 4) uint8 array
    silhouette : (H, W) bool or float array
        The character's mask or alpha, in [0, 1].
    band_px : float, optional
        Half-width of the matting band (default :func:`default_band_px`).
    matte : str
        One of :data:`MATTE_MODES`.

    Returns
    -------
    alpha : (H, W) float32 array in [0, 1]
    """
    img = _check_image("picture", picture)
    sil = _check_mask("silhouette", silhouette, img.shape[:2], nonempty=True)
    band = default_band_px(*img.shape[:2]) if band_px is None else _check_band(band_px)
    if matte not in MATTE_MODES:
        raise InputError(f"matte must be one of {', '.join(MATTE_MODES)}, got {matte!r}")
    if matte == "mask":
        return sil
    hard = sil > 0.5
    if matte == "poisson":
        return _poisson(img, hard, band)
    if img.shape[2] == 4 and (img[..., 3] < 255).any():
        return img[..., 3].astype(np.float32) / np.float32(255.0)
    outline = hard ^ (cv2.erode(hard.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    outline |= (cv2.dilate(hard.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0) & ~hard
    fractional = (sil > 0.02) & (sil < 0.98)
    if fractional[outline].mean() >= _SOFT_SHARE:
        return sil
    return _poisson(img, hard, band)


def _poisson(img: NDArray[np.uint8], hard: NDArray[np.bool_], band: float) -> np.ndarray:
    trimap = trimap_from_mask(hard, band)
    if not (trimap == 0).any():
        # The character fills the picture: there is no background to matte against.
        return hard.astype(np.float32)
    # Where the inside and the outside look alike (a white-filled drawing on white paper)
    # the picture cannot place the edge: fall back on the mask there, antialiased.
    guide = cv2.GaussianBlur(hard.astype(np.float32), (0, 0), sigmaX=0.7)
    return poisson_matte(img, trimap, guide=guide)


def _nearest_layer(coverage: list[NDArray[np.bool_]]) -> NDArray[np.int64]:
    """Depth peeling: the foremost layer covering each pixel, or, where none does (the mesh
    is a little smaller than the silhouette), that of the nearest covered pixel."""
    n = len(coverage)
    owner = np.full(coverage[0].shape, n, np.int64)
    for k in range(n - 1, -1, -1):  # back to front, so the front layer wins
        owner[coverage[k]] = k
    iy, ix = ndi.distance_transform_edt(owner == n, return_distances=False, return_indices=True)
    return np.asarray(owner[iy, ix])


def _owner(alpha: NDArray[np.float32], nearest: NDArray[np.int64]) -> NDArray[np.int64]:
    """The layer each character pixel shows (:func:`_nearest_layer`), -1 for the
    background (alpha 0)."""
    owner = nearest.copy()
    owner[alpha <= 0.0] = -1
    return owner


def _nearer_visible(
    visible: NDArray[np.bool_], gap: NDArray[np.bool_], hidden: NDArray[np.bool_]
) -> NDArray[np.bool_]:
    """(H, W) bool: pixels nearer ``visible`` than ``gap`` (everywhere where ``gap`` is
    empty), computed in the box around ``hidden`` grown by the distance to ``visible``."""
    out = np.ones(visible.shape, dtype=bool)
    if not gap.any():
        return out
    d_vis = ndi.distance_transform_edt(~visible)
    d_gap = ndi.distance_transform_edt(~gap)
    out[hidden] = d_vis[hidden] <= d_gap[hidden]
    return out


def _complete_by_part(
    colours: NDArray[np.uint8],
    source: NDArray[np.bool_],
    hidden: NDArray[np.bool_],
    parts: NDArray[np.integer],
    method: str,
) -> NDArray[np.uint8]:
    """``colours`` with the ``hidden`` pixels of every part completed from the ``source``
    pixels of that part alone (a part without any keeps its colours)."""
    out = colours.copy()
    for p in np.unique(parts[hidden]):
        own = source & (parts == p)
        if not own.any():
            continue
        filled = complete(colours, ~own, method=method, dilate_px=0)
        where = hidden & (parts == p)
        out[where] = filled[where]
    return out


def cut_layers(
    picture: Any,
    layer_coverage: Sequence[Any],
    silhouette: Any,
    *,
    band_px: float | None = None,
    matte: str = "auto",
    method: str = "auto",
    layer_method: str = "telea",
    trim_hidden: bool = False,
    uncertainty_px: float = 0.0,
    parts: Any = None,
    by_colour: bool = False,
) -> tuple[list[NDArray[np.uint8]], NDArray[np.uint8]]:
    """Per-layer RGBA textures and the completed background of a picture (paper §6).

    Parameters
    ----------
    picture : (H, W, 3) or (H, W, 4) uint8 array
        The character's picture.
    layer_coverage : sequence of (H, W) bool or float arrays
        Each layer's coverage, front to back (layer 0 is the foremost), e.g. each layer of
        the fitted mesh T' rasterised; thresholded at 0.5.
    silhouette : (H, W) bool or float array
        The character's mask or alpha, in [0, 1]; see :func:`character_matte` for how
        it and the picture's alpha decide the matte.
    band_px : float, optional
        Half-width of the matting band (default :func:`default_band_px`); the background's
        hole is the character (every pixel of alpha above 0.5/255, and the silhouette)
        grown by this much, at least 3 pixels and at least ``uncertainty_px``.
    matte : str
        How the character's matte is made (:func:`character_matte`): ``"auto"``,
        ``"poisson"`` or ``"mask"`` (the silhouette as it is, e.g. a curated drawing mask).
    method : str
        Completion method of the background (:func:`charanim.completion.complete`).
    layer_method : str
        Completion method of the layers' hidden parts. Telea by default: the hidden parts
        are seen only when the layer moves and are mostly smooth body and clothing, and
        there the hole is the whole layer's surroundings, which Telea fills in a fraction of
        a second.
    trim_hidden : bool
        Keep of a layer's hidden part only the pixels nearer its visible part than the
        picture's background (alpha 0) inside its coverage. A layer's coverage under a
        front layer is only a guess (the layered front template's trunk under an arm that
        is pressed against it or has a gap beside it); beyond a gap the picture shows the
        background, not more of the layer, and opaque texture there would leave a hole
        between the two when the front layer moves away.
    uncertainty_px : float
        How far the silhouette's outline may miss the character (pixels): a segmentation's
        error (:data:`charanim.shapes.silhouette.GRABCUT_UNCERTAINTY`), 0 for a mask the
        user gives. The background's hole is grown by at least this much, so that no part
        of the character a tight silhouette left out (a beanie against the snow) stays
        on the completed background.
    parts : sequence of (H, W) int arrays or None, optional
        Per layer (None: not for that layer), for every pixel the part of the layer it is
        nearest to (e.g. the trunk and each leg of the body layer:
        :func:`charanim.prepare.nearest_parts`). A layer's hidden pixels of part ``p`` are
        then completed from its visible pixels of part ``p`` alone, so the thigh under a
        hanging forearm is completed with the thigh's colours, not the trunk's. A part
        with no visible pixels keeps the layer's completion from all of them.
    by_colour : bool
        Give the pixels of a front layer that show the colours of a layer behind it (and not
        its own) to that layer (:func:`charanim.ownership.give_back_by_colour`): a front
        layer's outline over another is only a guess (the layered front template's limbs
        over the trunk), and a rim of the trunk's colour on an arm's layer goes with the arm.
        Not on a drawing (:func:`charanim.paper.paper_and_ink`), whose parts share their
        paper and ink.

    Returns
    -------
    textures : list of (H, W, 4) uint8 arrays
        One straight-alpha RGBA texture per layer, in the order given.
    background : (H, W, 4) uint8 array
        The picture without the character, completed; alpha 255.

    Raises
    ------
    ImageError
        ``picture`` is not an (H, W, 3|4) uint8 array.
    InputError
        No layers; a coverage or the silhouette has the wrong size or values, or is
        empty; ``band_px`` is not positive.
    """
    img = _check_image("picture", picture)
    shape = img.shape[:2]
    if isinstance(layer_coverage, np.ndarray) and layer_coverage.ndim == 2:
        raise InputError("layer_coverage must be a list of (H, W) masks, one per layer")
    if len(layer_coverage) == 0:
        raise InputError("layer_coverage is empty: give at least one layer")
    cov_f = [
        _check_mask(f"layer_coverage[{k}]", c, shape, nonempty=True)
        for k, c in enumerate(layer_coverage)
    ]
    sil = _check_mask("silhouette", silhouette, shape, nonempty=True)
    band = default_band_px(*shape) if band_px is None else _check_band(band_px)
    if not (np.isfinite(uncertainty_px) and uncertainty_px >= 0):
        raise InputError(f"uncertainty_px must be a non-negative number, got {uncertainty_px!r}")
    cov = [c > 0.5 for c in cov_f]
    part_maps: list[NDArray[np.integer] | None] = [None] * len(cov)
    if parts is not None:
        if len(parts) != len(cov):
            raise InputError(f"parts must give one map (or None) per layer, got {len(parts)}")
        for k, m in enumerate(parts):
            if m is not None:
                m = np.asarray(m)
                if m.shape != shape or m.dtype.kind not in "iu":
                    raise InputError(f"parts[{k}] must be an {shape} int array, got {m.shape}")
                part_maps[k] = m
    rgb = np.ascontiguousarray(img[..., :3])

    # The depth peeling of step 2 needs the matte only at its end: its search for the
    # nearest covered pixel runs in a worker thread during step 1.
    nearest = _start(_nearest_layer, cov)

    # 1. The character's matte.
    alpha = character_matte(img, sil, band_px=band, matte=matte)

    # 2. Depth peeling, front to back.
    owner = _owner(alpha, nearest.result())
    rows = np.flatnonzero(sil.max(axis=1) > 0.5)
    height = float(rows[-1] - rows[0] + 1)  # the figure's height, for the strokes' width
    # On a drawing limb and trunk are the same paper and ink: colour tells them not apart.
    if by_colour and paper_and_ink(rgb, (sil > 0.5) & (alpha >= 0.5), height) is None:
        for k in range(len(cov) - 1):
            for j in range(k + 1, len(cov)):
                owner = give_back_by_colour(rgb, owner, cov, k, j)

    # 3. The background: the character grown by the band, completed.
    character = (alpha > 0.5 / 255.0) | (sil > 0.5)
    grow = max(3.0, band, float(uncertainty_px))
    hole = cv2.dilate(character.astype(np.uint8), _disc(grow)) > 0
    if hole.all():
        raise InputError("the character covers the whole picture: no background to complete")
    background = complete(rgb, hole, method=method, dilate_px=0)
    background = np.dstack([background, np.full(shape, 255, np.uint8)])

    # 4. Foreground colours where the matte is soft.
    if (alpha >= 0.98).any():
        fg = estimate_foreground(rgb, alpha, background)
    else:
        fg = rgb.astype(np.float32)
    fg_u8 = np.clip(np.rint(fg), 0, 255).astype(np.uint8)

    # 5. One texture per layer.
    textures: list[NDArray[np.uint8]] = []
    margin = int(np.ceil(band)) + 4
    for k, ck in enumerate(cov):
        visible = owner == k
        hidden = ck & (owner >= 0) & (owner < k)
        if trim_hidden and hidden.any() and visible.any():
            hidden &= _nearer_visible(visible, ck & (owner < 0), hidden)
        layer_alpha = np.where(visible, alpha, 0.0)
        layer_alpha = np.where(hidden, np.maximum(layer_alpha, cov_f[k]), layer_alpha)
        tex = np.zeros((*shape, 4), np.uint8)
        region = visible | hidden | ck
        ys, xs = np.nonzero(region)
        y0, y1 = max(0, ys.min() - margin), min(shape[0], ys.max() + margin + 1)
        x0, x1 = max(0, xs.min() - margin), min(shape[1], xs.max() + margin + 1)
        box = (slice(y0, y1), slice(x0, x1))
        # The layer's own colours: its visible pixels, less a strip along the front layers
        # (the mesh's outline there is only as exact as the fit, and a pixel of the front
        # layer's colour at the rim would be smeared over the whole hidden part).
        front = cv2.dilate(((owner >= 0) & (owner < k)).astype(np.uint8), _disc(band)) > 0
        source = visible[box] & (alpha[box] >= _SOURCE_ALPHA) & ~front[box]
        if not source.any():
            source = visible[box]
        # A layer hidden entirely has no colours of its own; it keeps the picture's.
        colours = fg_u8[box]
        # A drawn layer's hidden part is paper: completed from the paper alone, and the
        # outline drawn on along its edge (:mod:`charanim.paper`).
        ink = paper_and_ink(colours, source, height) if hidden.any() else None
        own = source if ink is None else ink.paper
        if own.any() and not source.all():
            # Fill everything in the box that is not the layer's own colour: the hidden
            # part and the margin, from the layer's visible pixels alone.
            filled = complete(colours, ~own, method=layer_method, dilate_px=0)
            colours = np.where(source[..., None], colours, filled)
        part_map = part_maps[k]
        if part_map is not None and hidden.any():
            colours = _complete_by_part(colours, own, hidden[box], part_map[box], layer_method)
        if ink is not None:
            region = layer_alpha[box] > 0.5
            colours = continue_outline(colours, region, region & ~source, ink)
        tex[box][..., :3] = colours
        tex[..., 3] = np.clip(np.rint(layer_alpha * 255.0), 0, 255).astype(np.uint8)
        textures.append(tex)
    return textures, background
