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

__all__ = ["MASK_SIDE", "drawn_pieces", "ink_strength", "paper_mask"]

F32 = NDArray[np.float32]

#: The longer side of the picture the segmentation works on, in pixels.
MASK_SIDE = 512
#: The longer side of the coarse copy the paper colour is fitted on, in pixels.
FIT_SIDE = 128
#: Width of the border band taken for paper at first, as a fraction of the shorter side.
BORDER = 0.04
#: Width of the neighbourhood the local paper colour is taken from, as a fraction of the
#: longer side (0: the fitted paper colour only).
LOCAL = 0.08
#: The sheet of paper is at least this bright, relative to the fitted paper colour.
SHEET_BRIGHT = 0.6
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
#: A piece smaller than this fraction of the largest is not offered as a figure.
PIECE = 0.05
#: A figure must cover at least this fraction of the picture.
MIN_AREA = 0.003


def _quadratic(h: int, w: int, coef: NDArray[np.float64]) -> F32:
    """The surface ``coef`` (6, 3) over an (H, W) grid spanning [-0.5, 0.5]^2: (H, W, 3)."""
    u = (np.arange(w, dtype=np.float32) / max(w - 1, 1) - 0.5)[None, :, None]
    v = (np.arange(h, dtype=np.float32) / max(h - 1, 1) - 0.5)[:, None, None]
    c = coef.astype(np.float32)
    full = c[0] + c[1] * u + c[2] * v + c[3] * u * u + c[4] * u * v + c[5] * v * v
    return np.clip(full, 1e-3, None).astype(np.float32)


def _paper_fit(img: F32, paper: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Least-squares quadratic surface per channel through the paper pixels: (6, 3)."""
    h, w = img.shape[:2]
    ys, xs = np.nonzero(paper)
    u = xs / max(w - 1, 1) - 0.5
    v = ys / max(h - 1, 1) - 0.5
    a = np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=-1)
    # Normal equations: 6 unknowns, coordinates in [-0.5, 0.5], well conditioned (and far
    # cheaper than an SVD of the N x 6 matrix). A tiny ridge keeps a thin strip solvable.
    ata = a.T @ a + 1e-9 * np.eye(6)
    return np.linalg.solve(ata, a.T @ img[ys, xs].astype(np.float64))


def ink_strength(rgb: NDArray[np.uint8]) -> tuple[F32, NDArray[np.bool_]]:
    """How much darker than the paper each pixel is, relatively, in its darkest channel.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array

    Returns
    -------
    strength : (H, W) float32 array
        0 on paper, up to 1 for black ink; negative where brighter than the paper.
    sheet : (H, W) bool array
        The sheet of paper: the largest piece of paper-bright pixels with what it encloses
        (all True when that piece is small: a picture cropped to the figure).
    """
    img = rgb.astype(np.float32) / 255.0
    h, w = img.shape[:2]
    # The smooth paper colour is fitted on a coarse copy (FIT_SIDE on its longer side).
    f = min(1.0, FIT_SIDE / max(h, w))
    coarse = cv2.resize(img, (max(1, round(w * f)), max(1, round(h * f))), cv2.INTER_AREA)
    ch, cw = coarse.shape[:2]
    band = max(1, round(BORDER * min(ch, cw)))
    paper = np.zeros((ch, cw), dtype=bool)
    paper[:band], paper[-band:], paper[:, :band], paper[:, -band:] = True, True, True, True
    # The border's own ink (a figure cut by the frame, or filling most of it) is left out of
    # the first fit: paper is the brightest part of the band.
    lum = coarse.mean(axis=2)
    paper &= lum >= np.percentile(lum[paper], 90) - 0.1
    coef = _paper_fit(coarse, paper)
    for _ in range(2):
        bg = _quadratic(ch, cw, coef)
        paper = ((bg - coarse) / bg).max(axis=2) < 0.5 * INK_MIN
        if paper.sum() < 0.05 * ch * cw:  # nearly everything is ink: no paper to model
            break
        coef = _paper_fit(coarse, paper)
    bg = _quadratic(h, w, coef)
    strength = ((bg - img) / bg).max(axis=2)
    if LOCAL > 0:
        # A shadow across the paper, or the table beyond its edge, is darker than the fitted
        # paper over a wide area; a stroke is darker than the paper right beside it. The
        # local paper is the brightest colour within LOCAL of the longer side (a grey closing);
        # the ink is what is darker than both.
        k = max(3, 2 * round(0.5 * LOCAL * max(h, w)) + 1)
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
        local = cv2.morphologyEx(img, cv2.MORPH_CLOSE, kernel, borderType=cv2.BORDER_REPLICATE)
        local = cv2.blur(local, (k, k))
        local = np.clip(np.minimum(local, bg), 1e-3, None)
        strength = np.minimum(strength, ((local - img) / local).max(axis=2))
    return strength, _sheet(img, bg, strength)


def _sheet(img: F32, bg: F32, strength: F32) -> NDArray[np.bool_]:
    """The sheet: everything but the dark surroundings of a photographed page.

    The paper is the largest piece of bright (at least SHEET_BRIGHT of the fitted paper colour)
    pixels without ink. What is not paper and touches the picture's border is off the sheet
    when it is dark on the whole (a table, a cloth); what it encloses, or a light piece (a
    figure cut by the frame), stays on it.
    """
    h, w = strength.shape
    rel = img.mean(axis=2) / bg.mean(axis=2)
    paper = (rel >= SHEET_BRIGHT) & (strength < INK_MIN)
    labels, n = ndimage.label(paper)
    if n == 0:
        return np.ones((h, w), dtype=bool)
    area = np.bincount(labels.ravel())
    area[0] = 0
    rest, m = ndimage.label(labels != area.argmax())
    if m == 0:
        return np.ones((h, w), dtype=bool)
    idx = np.arange(1, m + 1)
    mean_rel = ndimage.mean(rel, rest, idx)
    edge = np.zeros(m + 1, dtype=bool)
    edge[np.unique(np.concatenate([rest[0], rest[-1], rest[:, 0], rest[:, -1]]))] = True
    off = np.zeros(m + 1, dtype=bool)
    off[1:] = edge[1:] & (mean_rel < SHEET_BRIGHT)
    return ~off[rest]


def _drop_small(fg: NDArray[np.bool_], min_area: float) -> NDArray[np.bool_]:
    labels, n = ndimage.label(fg, structure=np.ones((3, 3)))
    if n == 0:
        return fg
    area = np.bincount(labels.ravel(), minlength=n + 1)
    keep = area >= min_area
    keep[0] = False
    return keep[labels]


def drawn_pieces(rgb: NDArray[np.uint8], *, most: int = 1) -> list[F32]:
    """The pieces drawn on the paper, each an outline and everything it encloses, largest first.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array
    most : int
        How many pieces to return at most; pieces smaller than PIECE of the largest are left out.

    Returns
    -------
    list of (H, W) float32 arrays in [0, 1]
        Empty when nothing is drawn (a blank page: no ink, or too little of it).
    """
    h, w = rgb.shape[:2]
    scale = min(1.0, MASK_SIDE / max(h, w))
    small = rgb
    if scale < 1.0:
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        small = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    sh, sw = small.shape[:2]
    strength, sheet = ink_strength(small)
    # Hysteresis: a faint stretch of a stroke (a light pencil) is ink where it joins ink. Only
    # ink on the sheet counts: the table or cloth around a photographed page is no figure.
    ink = apply_hysteresis_threshold(strength, INK_LOW, INK_MIN) & sheet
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
    if n == 0:
        return []
    area = np.bincount(labels.ravel(), minlength=n + 1)
    area[0] = 0
    order = np.argsort(-area, kind="stable")
    if area[order[0]] < MIN_AREA * sh * sw:
        return []
    g = max(1, round(GROW * max(sh, sw)))
    grow = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * g + 1, 2 * g + 1))
    out = []
    for lab in order[:most]:
        if area[lab] < PIECE * area[order[0]] or lab == 0:
            break
        fig = cv2.dilate((labels == lab).astype(np.uint8), grow).astype(np.float32)
        if scale < 1.0:
            fig = cv2.resize(fig, (w, h), interpolation=cv2.INTER_LINEAR)
        out.append(np.clip(fig, 0.0, 1.0).astype(np.float32))
    return out


def paper_mask(rgb: NDArray[np.uint8]) -> F32:
    """The largest piece drawn on the paper (:func:`drawn_pieces`), or all zero if none.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array

    Returns
    -------
    (H, W) float32 array in [0, 1]
    """
    pieces = drawn_pieces(rgb, most=1)
    return pieces[0] if pieces else np.zeros(rgb.shape[:2], dtype=np.float32)
