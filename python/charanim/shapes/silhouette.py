"""The character's silhouette, the evidence the template is snapped to (paper §6).

Sources, in order of preference: a mask the user gives; the picture's own alpha (when it is
not all opaque); else a GrabCut segmentation (Rother et al. 2004, ``cv2.grabCut`` with
``GC_INIT_WITH_MASK``) seeded by the fitted template D: its skeleton is sure foreground, the
inside of its layers probable foreground, a band around it probable background and the
rest of the picture background. Whatever the source, only the connected components that
touch the skeleton are kept and their holes are filled. A hole of a mask the user gives or
of the picture's alpha (the background seen between a hand on the hip and the waist) is
filled for the fit and the snapping, but kept as background for the textures
(:func:`see_through`): else the matte made it opaque and the body's completion under a limb
spread the background's colour seen there.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from charanim.errors import ImageError, InputError

__all__ = [
    "GRABCUT_UNCERTAINTY",
    "SEE_THROUGH_SHARE",
    "clean_silhouette",
    "grabcut_silhouette",
    "rasterize_triangles",
    "see_through",
    "silhouette_source",
]

F32 = NDArray[np.float32]

#: How far a GrabCut outline may miss the figure, as a share of the figure's height: parts
#: whose colours the background shares (a striped beanie against the snow, a white sleeve
#: on a white wall) fall outside it by up to this much. The completed background's hole is
#: grown by it (:func:`charanim.textures.cut_layers`), so that they do not stay there.
GRABCUT_UNCERTAINTY = 0.04

#: GrabCut works on a crop around the figure, downscaled so its longer side is at most this.
GRABCUT_SIDE = 600


def rasterize_triangles(
    vertices: NDArray[np.float64], triangles: NDArray[np.int64], shape: tuple[int, int]
) -> NDArray[np.bool_]:
    """Pixels whose centre a triangle covers (the union of all triangles).

    Parameters
    ----------
    vertices : (V, 2) float array
        Picture pixels, x right, y down, pixel centres at integers.
    triangles : (T, 3) int array
    shape : (H, W)

    Returns
    -------
    (H, W) bool array
    """
    from charanim.render import Renderer

    h, w = shape
    if len(triangles) == 0:
        return np.zeros(shape, dtype=bool)
    # The CPU rasteriser: deterministic, and the same pixel-centre rule as animation frames.
    white = np.full((1, 1, 4), 255, dtype=np.uint8)
    renderer = Renderer(w, h, [white], transparent=True, backend="cpu")
    uv = np.zeros((len(vertices), 2))
    out = renderer.render([(vertices, uv, np.asarray(triangles), None)])
    return out[..., 3] > 127


def _validate_mask(mask: NDArray, size: tuple[int, int], name: str = "mask") -> F32:
    w, h = size
    m = np.asarray(mask)
    if m.ndim == 3 and m.shape[2] in (1, 3, 4):
        m = m[..., -1] if m.shape[2] == 4 else m[..., 0]
    if m.ndim != 2:
        raise ImageError(f"{name} must be an (H, W) array, got shape {np.shape(mask)}")
    if m.shape != (h, w):
        raise ImageError(
            f"{name} is {m.shape[1]}x{m.shape[0]} but the picture is {w}x{h} (width x height)"
        )
    if m.dtype == np.bool_:
        out = m.astype(np.float32)
    elif m.dtype.kind in "iu":
        out = m.astype(np.float32) / (255.0 if m.max(initial=0) > 1 else 1.0)
    elif m.dtype.kind == "f":
        out = np.nan_to_num(m.astype(np.float32), nan=0.0)
    else:
        raise ImageError(f"{name} must be a numeric or bool array, got {m.dtype}")
    out = np.clip(out, 0.0, 1.0)
    if not (out > 0.5).any():
        raise ImageError(f"{name} is empty: no pixel is foreground (above 0.5)")
    return out


def clean_silhouette(
    mask: NDArray, seeds: NDArray[np.bool_], *, min_touch: int = 1
) -> NDArray[np.bool_]:
    """Keep the components of a binary mask that touch the skeleton; fill their holes.

    Parameters
    ----------
    mask : (H, W) bool or float array
        Foreground where above 0.5.
    seeds : (H, W) bool array
        The skeleton's pixels (its bones drawn as lines).
    min_touch : int
        Skeleton pixels a component must contain to be kept.

    Returns
    -------
    (H, W) bool array
        Empty when no component touches the skeleton.
    """
    fg = np.asarray(mask) > 0.5
    labels, n = ndimage.label(fg)
    if n == 0:
        return fg
    touch = np.bincount(labels[seeds & fg], minlength=n + 1)
    keep = touch >= min_touch
    keep[0] = False
    return ndimage.binary_fill_holes(keep[labels])


#: A hole of the mask is seen through (:func:`see_through`) when its area is at least the
#: square of this share of the figure's height: smaller ones are the mask's noise.
SEE_THROUGH_SHARE = 0.01


def see_through(mask: NDArray, filled: NDArray[np.bool_], height: float) -> NDArray[np.bool_]:
    """The holes of ``mask`` that :func:`clean_silhouette` filled and that are large enough
    to be background seen through the figure.

    Parameters
    ----------
    mask : (H, W) bool or float array
        The silhouette as given (foreground above 0.5).
    filled : (H, W) bool array
        Its cleaned, filled silhouette.
    height : float
        The figure's height in pixels.

    Returns
    -------
    (H, W) bool array
        Holes of at least ``(SEE_THROUGH_SHARE * height) ** 2`` pixels.
    """
    holes = np.asarray(filled, dtype=bool) & ~(np.asarray(mask) > 0.5)
    labels, n = ndimage.label(holes)
    if n == 0:
        return holes
    keep = np.bincount(labels.ravel(), minlength=n + 1) >= (SEE_THROUGH_SHARE * height) ** 2
    keep[0] = False
    return np.asarray(keep[labels])


def grabcut_silhouette(
    picture: NDArray[np.uint8],
    inside: NDArray[np.bool_],
    skeleton_px: NDArray[np.bool_],
    *,
    band: float,
    iterations: int = 5,
) -> NDArray[np.bool_]:
    """Segment the character with GrabCut seeded by the template (paper §6; no mask given).

    Parameters
    ----------
    picture : (H, W, 3) or (H, W, 4) uint8 array
    inside : (H, W) bool array
        The fitted template D rasterised: probable foreground.
    skeleton_px : (H, W) bool array
        The bones drawn thick: sure foreground.
    band : float
        Pixels around the template that may still be foreground (probable background);
        beyond it is sure background.
    iterations : int

    Returns
    -------
    (H, W) bool array
    """
    h, w = inside.shape
    ys, xs = np.nonzero(inside)
    if ys.size == 0:
        raise InputError("grabcut: the template covers no pixel of the picture")
    pad = int(np.ceil(2 * band)) + 4
    y0, y1 = max(0, ys.min() - pad), min(h, ys.max() + pad + 1)
    x0, x1 = max(0, xs.min() - pad), min(w, xs.max() + pad + 1)
    crop = np.ascontiguousarray(picture[y0:y1, x0:x1, :3])
    ins, ske = inside[y0:y1, x0:x1], skeleton_px[y0:y1, x0:x1]
    scale = min(1.0, GRABCUT_SIDE / max(crop.shape[:2]))
    if scale < 1.0:
        size = (max(1, round(crop.shape[1] * scale)), max(1, round(crop.shape[0] * scale)))
        crop = cv2.resize(crop, size, interpolation=cv2.INTER_AREA)
        ins = cv2.resize(ins.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
        ske = cv2.resize(ske.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
    dist_out = ndimage.distance_transform_edt(~ins)
    gc = np.full(ins.shape, cv2.GC_BGD, dtype=np.uint8)
    gc[dist_out <= band * scale] = cv2.GC_PR_BGD
    gc[ins] = cv2.GC_PR_FGD
    gc[ske] = cv2.GC_FGD
    if not (gc == cv2.GC_BGD).any():  # GrabCut needs both models; the crop edge is background
        gc[[0, -1], :] = cv2.GC_BGD
        gc[:, [0, -1]] = cv2.GC_BGD
    fg_seed = (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)
    if fg_seed.all() or not fg_seed.any():
        # GrabCut cannot learn a colour model without samples of both (a crop only a pixel
        # or two across): the template is the best guess there is.
        return inside.copy()
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)
    cv2.grabCut(crop, gc, None, bgd, fgd, iterations, cv2.GC_INIT_WITH_MASK)
    fg = (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)
    if scale < 1.0:
        fg = cv2.resize(fg.astype(np.uint8), (x1 - x0, y1 - y0), interpolation=cv2.INTER_LINEAR) > 0
    # A light opening removes one-pixel whiskers along the edge.
    fg = ndimage.binary_opening(fg, iterations=1) | (skeleton_px[y0:y1, x0:x1] & fg)
    out = np.zeros((h, w), dtype=bool)
    out[y0:y1, x0:x1] = fg
    return out


def silhouette_source(picture: NDArray[np.uint8], mask: NDArray | None) -> tuple[str, F32 | None]:
    """Which silhouette to use: ``("mask", m)``, ``("alpha", a)`` or ``("grabcut", None)``.

    Parameters
    ----------
    picture : (H, W, 3|4) uint8 array
    mask : (H, W) array or None
        The user's mask; validated against the picture's size.

    Raises
    ------
    ImageError
        A mask of the wrong size or shape, or an empty one.
    """
    h, w = picture.shape[:2]
    if mask is not None:
        return "mask", _validate_mask(mask, (w, h))
    if picture.ndim == 3 and picture.shape[2] == 4 and (picture[..., 3] < 255).any():
        return "alpha", _validate_mask(picture[..., 3], (w, h), "the picture's alpha")
    return "grabcut", None
