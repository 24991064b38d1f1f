"""Which layer a pixel under a front layer's guessed outline belongs to, by its colour
(issue 18).

The layered front template's limb layers are built from part radii measured generously (the
outline of a drawing, a sleeve's folds are inside them); where a limb lies over the trunk
there is no silhouette edge to snap its outline to, so its mesh covers a rim of the trunk or
thigh beside it, and depth peeling gave those pixels to the limb: on the fidelity benchmark's
label pictures a quarter of each arm layer's pixels were trunk or thigh colour, carried away
with the arm when it rose. :func:`give_back_by_colour` hands such pixels to the layer behind
when their colour is clearly the one that layer shows around the limb and clearly not the
limb's own. The limb's colours are sampled on its core (the middle of its coverage, relative
to its local width: the k-means colours of at least :data:`CORE_LEAST` of it, and the core's
mean colour near each pixel, so that a hand's skin counts where the hand is), the layer
behind's on its visible pixels in a ring around the limb (all its k-means colours). A
pixel moves when it is at least :data:`COLOUR_MARGIN` (RGB units) from every limb colour and
at most :data:`COLOUR_RATIO` of that distance from a colour of the layer behind, and
connects to that layer's visible pixels through other such pixels. Where limb and trunk look
alike (a sleeve over the same shirt) nothing moves. A drawing's limbs and trunk share their
paper and ink, the ink of a limb's outline being a small share of its core: the caller leaves
drawings out (:func:`charanim.textures.cut_layers`; on ad_char1 with every limb in a layer the
arms' outlines went to the trunk).
"""

from __future__ import annotations

from typing import Final

import cv2
import numpy as np
import scipy.ndimage as ndi
from numpy.typing import NDArray

__all__ = ["COLOUR_MARGIN", "COLOUR_RATIO", "give_back_by_colour"]

#: Least RGB distance from every colour of the limb for a pixel to move.
COLOUR_MARGIN: Final[float] = 30.0
#: A pixel moves when its distance to the layer behind's colours is at most this share of
#: its distance to the limb's.
COLOUR_RATIO: Final[float] = 0.5
#: The limb's core: its coverage at least this share of its largest depth from the edge.
CORE_SHARE: Final[float] = 0.5
#: A colour of the core is the limb's when its k-means cluster holds at least this share of
#: the core's pixels (the middle of a generous mesh holds a few of the trunk's).
CORE_LEAST: Final[float] = 0.1
#: k-means colours per sample set.
_CLUSTERS = 6
_SAMPLES = 4000


def _palette(pixels: NDArray[np.uint8], least: float = 0.0) -> NDArray[np.float32]:
    """A few representative colours of ``(N, 3)`` pixels (k-means, deterministic), those
    of clusters holding at least ``least`` of the pixels."""
    px = pixels.astype(np.float32)
    if len(px) > _SAMPLES:
        px = px[np.linspace(0, len(px) - 1, _SAMPLES).astype(np.int64)]
    k = min(_CLUSTERS, len(px))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 0.5)
    cv2.setRNGSeed(0)
    _, labels, centres = cv2.kmeans(px, k, None, criteria, 2, cv2.KMEANS_PP_CENTERS)
    share = np.bincount(labels.ravel(), minlength=k) / len(px)
    return centres[share >= least]


def _nearest(pixels: NDArray[np.uint8], palette: NDArray[np.float32]) -> NDArray[np.float64]:
    d = pixels.astype(np.float64)[:, None, :] - palette[None].astype(np.float64)
    return np.sqrt((d**2).sum(axis=2)).min(axis=1)


def give_back_by_colour(
    rgb: NDArray[np.uint8],
    owner: NDArray[np.int64],
    coverage: list[NDArray[np.bool_]],
    front: int,
    behind: int,
) -> NDArray[np.int64]:
    """``owner`` with the pixels of layer ``front`` that show layer ``behind``'s colours
    given to ``behind``.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array
    owner : (H, W) int array
        The layer each pixel shows (-1: background).
    coverage : list of (H, W) bool arrays
        Every layer's coverage; only pixels ``behind`` covers can move.
    front, behind : int
        The limb layer and the layer behind it.

    Returns
    -------
    (H, W) int array
    """
    mine = owner == front
    if not mine.any():
        return owner
    depth = cv2.distanceTransform(coverage[front].astype(np.uint8), cv2.DIST_L2, 3)
    reach = float(depth.max())
    # The core: the middle of the coverage, relative to its local width (a hand is narrower
    # than the upper arm, and its middle is the hand's).
    window = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * int(reach) + 1,) * 2)
    core = mine & (depth >= CORE_SHARE * cv2.dilate(depth, window)) & (depth >= 2.0)
    near = cv2.distanceTransform((~coverage[front]).astype(np.uint8), cv2.DIST_L2, 3)
    ring = (owner == behind) & (near > 2.0) & (near <= 3.0 * reach)
    candidates = mine & ~core & coverage[behind]
    if core.sum() < 16 or ring.sum() < 16 or not candidates.any():
        return owner
    own_palette, their_palette = _palette(rgb[core], CORE_LEAST), _palette(rgb[ring])
    px = rgb[candidates]
    d_own, d_their = _nearest(px, own_palette), _nearest(px, their_palette)
    # ... and the core's mean colour nearby (a hand's skin, too rare in the whole limb's
    # core to make its palette, is the limb's own where the hand is).
    weight = cv2.GaussianBlur(core.astype(np.float32), (0, 0), max(reach, 1.0))
    local = cv2.GaussianBlur(rgb.astype(np.float32) * core[..., None], (0, 0), max(reach, 1.0))
    local = local[candidates] / np.maximum(weight[candidates], 1e-6)[:, None]
    near_core = weight[candidates] > 1e-3
    d_local = np.linalg.norm(px.astype(np.float64) - local, axis=1)
    d_own = np.where(near_core, np.minimum(d_own, d_local), d_own)
    theirs = np.zeros(owner.shape, dtype=bool)
    theirs[candidates] = (d_own >= COLOUR_MARGIN) & (d_their <= COLOUR_RATIO * d_own)
    # Only pieces that reach the layer behind's visible pixels (not a stain in the limb).
    pieces, n = ndi.label(theirs, structure=np.ones((3, 3), bool))
    if n == 0:
        return owner
    touching = cv2.dilate((owner == behind).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    keep = np.zeros(n + 1, dtype=bool)
    keep[np.unique(pieces[touching & theirs])] = True
    keep[0] = False
    out = owner.copy()
    out[keep[pieces]] = behind
    return out
