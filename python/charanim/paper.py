"""Paper and ink: how the hidden part of a drawn layer is completed (issue 18).

A drawing is paper with ink strokes on it. Where a layer is hidden behind a front layer (the
trunk under an arm of the layered front template), :func:`charanim.textures.cut_layers`
completes its colours from its visible pixels; on a drawing those include the strokes, and
Telea smeared the outline's ink into the paper (the trunk under ad_char1's shoulders came out
purple-grey). :func:`paper_and_ink` tells whether a layer's own pixels read as paper and
strokes, and which are which, so that the hidden part is completed from the paper alone;
:func:`continue_outline` then draws the outline on along the hidden part's edge with the
strokes' colour and width, where the drawn outline would run under the front layer.

A layer is a drawing when at least :data:`PAPER_SHARE` of its pixels lie within
:data:`PAPER_TOLERANCE` of their median colour (the paper), the rest (the ink) is darker than
the paper by :data:`INK_CONTRAST` on average, and the ink is thin: its strokes' half-width
(the median of the ink's distance to the paper along its ridge) at most :data:`STROKE_SHARE`
of the figure's height. Flat-coloured parts (the fidelity benchmark's label pictures) and photos'
dark garments are wide, not strokes, and keep the plain completion.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "INK_CONTRAST",
    "PAPER_SHARE",
    "PAPER_TOLERANCE",
    "STROKE_SHARE",
    "Ink",
    "continue_outline",
    "paper_and_ink",
]

#: Share of a layer's own pixels that must be paper (near their median colour).
PAPER_SHARE: Final[float] = 0.5
#: Largest RGB distance from the median colour of a paper pixel (0-255 units).
PAPER_TOLERANCE: Final[float] = 40.0
#: How much darker than the paper the ink must be on average (luma, 0-255 units).
INK_CONTRAST: Final[float] = 40.0
#: Largest half-width of a stroke, as a share of the figure's height.
STROKE_SHARE: Final[float] = 0.02

_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


@dataclass(frozen=True)
class Ink:
    """A drawn layer's paper and ink.

    Attributes
    ----------
    paper : (H, W) bool array
        The layer's own pixels that are paper.
    colour : (3,) uint8 array
        The ink's median colour.
    width : float
        The strokes' width in pixels (twice their half-width).
    """

    paper: NDArray[np.bool_]
    colour: NDArray[np.uint8]
    width: float


def paper_and_ink(colours: NDArray[np.uint8], own: NDArray[np.bool_], height: float) -> Ink | None:
    """The paper and ink of a layer, or None when it does not read as a drawing.

    Parameters
    ----------
    colours : (H, W, 3) uint8 array
        The picture's (foreground) colours.
    own : (H, W) bool array
        The layer's own pixels (visible and opaque).
    height : float
        The figure's height in pixels (for :data:`STROKE_SHARE`).
    """
    px = colours[own].astype(np.float32)
    if len(px) < 16:
        return None
    median = np.median(px, axis=0)
    near = np.linalg.norm(px - median, axis=1) <= PAPER_TOLERANCE
    if near.mean() < PAPER_SHARE or near.all():
        return None
    luma = px @ _LUMA
    if luma[~near].mean() > luma[near].mean() - INK_CONTRAST:
        return None
    paper = np.zeros(own.shape, dtype=bool)
    paper[own] = near
    ink = own & ~paper
    # A stroke's half-width is its distance transform on its ridge (the local maxima): the
    # median over the ridge is the typical stroke's, whatever blobs (a hair crown) there are.
    dist = cv2.distanceTransform(ink.astype(np.uint8), cv2.DIST_L2, 3)
    ridge = ink & (dist >= cv2.dilate(dist, np.ones((3, 3), np.uint8)))
    half_width = float(np.median(dist[ridge]))
    if half_width > STROKE_SHARE * height:
        return None
    colour = np.median(colours[ink], axis=0).astype(np.uint8)
    return Ink(paper=paper, colour=colour, width=2.0 * half_width)


def continue_outline(
    colours: NDArray[np.uint8],
    region: NDArray[np.bool_],
    hidden: NDArray[np.bool_],
    ink: Ink,
) -> NDArray[np.uint8]:
    """``colours`` with the ink drawn over the hidden pixels within a stroke's width of the
    layer's edge, smoothed over a stroke's width (the outline continued under the front
    layer).

    Parameters
    ----------
    colours : (H, W, 3) uint8 array
    region : (H, W) bool array
        The layer (visible and hidden): its edge is the outline.
    hidden : (H, W) bool array
        The pixels that may be drawn on.
    ink : Ink
    """
    # The outline follows the layer's edge smoothed over a stroke's width (the hidden part's
    # edge is the mesh's, ragged where depth peeling trimmed it).
    sigma = max(ink.width, 1.0)
    smooth = cv2.GaussianBlur(region.astype(np.float32), (0, 0), sigma) > 0.5
    inside = cv2.distanceTransform(smooth.astype(np.uint8), cv2.DIST_L2, 3)
    stroke = hidden & region & smooth & (inside <= ink.width)
    out = colours.copy()
    out[stroke] = ink.colour
    return out
