"""The figure of a drawing on paper, segmented from the paper around it.

A drawing is ink (pencil, marker, crayon) on paper whose colour changes slowly across the
photograph (a shadow, a lamp's falloff). The paper's colour is modelled per channel as a
quadratic surface fitted to the pixels taken for paper (the picture's border band first, then
every pixel that is not ink, twice over). A pixel's ink strength is how much darker than the
paper it is in its darkest channel, relatively: ``max_c (paper_c - pixel_c) / paper_c``, so a
yellow crayon (darker in blue only) counts as much as a grey pencil. Ink is what is stronger than
a threshold; the lines are closed over small gaps and everything they enclose is filled, as
AnimatedDrawings' own segmentation does (Smith et al. 2023: threshold, close, flood-fill from
the border), and the largest piece is the figure.

The work runs on the picture downscaled to :data:`MASK_SIDE` pixels on its longer side; the
mask is scaled back up with linear interpolation, which gives it a soft one-pixel edge.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from skimage.filters import apply_hysteresis_threshold

__all__ = ["MASK_SIDE", "ink_strength", "paper_mask"]

F32 = NDArray[np.float32]

#: The longer side of the picture the segmentation works on, in pixels.
MASK_SIDE = 512
#: Width of the border band taken for paper at first, as a fraction of the shorter side.
BORDER = 0.04
#: A pixel is ink above this relative darkening in its darkest channel.
INK_MIN = 0.16
#: ... and so is a pixel above this one joined to such ink (hysteresis).
INK_LOW = 0.08
#: Closing radius joining the strokes of an outline, as a fraction of the longer side.
CLOSE = 0.012
#: Pieces of ink smaller than this fraction of the picture are specks, not strokes.
SPECK = 2e-5
#: The figure is grown by this fraction of the longer side, to take in the soft edge of its
#: outline's ink (the strokes' antialiased rim is below the ink threshold).
GROW = 0.004
#: A figure must cover at least this fraction of the picture.
MIN_AREA = 0.003


def _quadratic_design(h: int, w: int, ys: NDArray, xs: NDArray) -> NDArray[np.float64]:
    u = xs / max(w - 1, 1) - 0.5
    v = ys / max(h - 1, 1) - 0.5
    return np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=-1)


def _paper_colour(img: F32, paper: NDArray[np.bool_]) -> F32:
    """Least-squares quadratic surface per channel through the paper pixels; (H, W, 3)."""
    h, w = img.shape[:2]
    ys, xs = np.nonzero(paper)
    if ys.size > 20000:  # a regular subsample is plenty for 6 coefficients per channel
        step = ys.size // 20000 + 1
        ys, xs = ys[::step], xs[::step]
    a = _quadratic_design(h, w, ys.astype(np.float64), xs.astype(np.float64))
    coef, *_ = np.linalg.lstsq(a, img[ys, xs].astype(np.float64), rcond=None)
    gy, gx = np.mgrid[0:h, 0:w]
    full = _quadratic_design(h, w, gy.astype(np.float64), gx.astype(np.float64)) @ coef
    return np.clip(full, 1e-3, None).astype(np.float32)


def ink_strength(rgb: NDArray[np.uint8]) -> F32:
    """How much darker than the paper each pixel is, relatively, in its darkest channel.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array

    Returns
    -------
    (H, W) float32 array
        0 on paper, up to 1 for black ink; negative where brighter than the paper model.
    """
    img = rgb.astype(np.float32) / 255.0
    h, w = img.shape[:2]
    band = max(1, round(BORDER * min(h, w)))
    paper = np.zeros((h, w), dtype=bool)
    paper[:band], paper[-band:], paper[:, :band], paper[:, -band:] = True, True, True, True
    # The border's own ink (a figure cut by the frame, or filling most of it) is left out of
    # the first fit: paper is the brightest part of the band.
    lum = img.mean(axis=2)
    paper &= lum >= np.percentile(lum[paper], 90) - 0.1
    strength = np.zeros((h, w), dtype=np.float32)
    for _ in range(3):
        bg = _paper_colour(img, paper)
        strength = ((bg - img) / bg).max(axis=2)
        paper = strength < 0.5 * INK_MIN
        if paper.sum() < 0.05 * h * w:  # nearly everything is ink: no paper to model
            break
    return strength


def _drop_small(fg: NDArray[np.bool_], min_area: float) -> NDArray[np.bool_]:
    labels, n = ndimage.label(fg, structure=np.ones((3, 3)))
    if n == 0:
        return fg
    area = np.bincount(labels.ravel(), minlength=n + 1)
    keep = area >= min_area
    keep[0] = False
    return keep[labels]


def paper_mask(rgb: NDArray[np.uint8]) -> F32:
    """The figure drawn on the paper: its outline and everything the outline encloses.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array

    Returns
    -------
    (H, W) float32 array in [0, 1]
        All zero when no figure is found (a blank page: no ink, or too little of it).
    """
    h, w = rgb.shape[:2]
    scale = min(1.0, MASK_SIDE / max(h, w))
    small = rgb
    if scale < 1.0:
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        small = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    sh, sw = small.shape[:2]
    strength = ink_strength(small)
    # Hysteresis: a faint stretch of a stroke (a light pencil) is ink where it joins ink.
    ink = apply_hysteresis_threshold(strength, INK_LOW, INK_MIN)
    # Specks of paper texture and noise are dropped (small pieces of ink); thin faint strokes
    # are kept, as a median filter would not keep them.
    ink = _drop_small(ink, SPECK * sh * sw)
    r = max(1, round(CLOSE * max(sh, sw)))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    pad = 2 * r + 2  # closing near the border must not glue strokes to the frame
    closed = cv2.morphologyEx(
        np.pad(ink.astype(np.uint8), pad), cv2.MORPH_CLOSE, disc, borderValue=0
    )[pad:-pad, pad:-pad]
    filled = ndimage.binary_fill_holes(closed > 0)
    labels, n = ndimage.label(filled)
    out = np.zeros((h, w), dtype=np.float32)
    if n == 0:
        return out
    area = np.bincount(labels.ravel(), minlength=n + 1)
    area[0] = 0
    best = int(area.argmax())
    if area[best] < MIN_AREA * sh * sw:
        return out
    fig = labels == best
    g = max(1, round(GROW * max(sh, sw)))
    fig = cv2.dilate(
        fig.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * g + 1, 2 * g + 1))
    ).astype(np.float32)
    if scale < 1.0:
        fig = cv2.resize(fig, (w, h), interpolation=cv2.INTER_LINEAR)
    return np.clip(fig, 0.0, 1.0).astype(np.float32)
