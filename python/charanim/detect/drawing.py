"""Joints and mask of a drawing, from the picture alone (issue 15, the drawing path).

A pose model for photographs fails on children's drawings (BlazePose finds nobody in three of
the four AnimatedDrawings drawings), so drawings take their own path:

1. **The mask** is the user's mask when given, else the picture's alpha when it is not all
   opaque (:func:`charanim.shapes.silhouette.silhouette_source`, as ``prepare`` takes it), else
   the figure segmented from the paper around it (:func:`charanim.detect.drawing_mask.paper_mask`:
   ink darker than a fitted paper colour, strokes closed and filled, the largest piece).
2. **The joints** are read off the mask's medial axis
   (:func:`charanim.detect.drawing_skeleton.skeleton_joints`): the limbs are its branches, the
   feet its lowest ends, the head the blob at the end of the most upright branch above the
   crotch. Left and right are the character's own for a figure facing the viewer: its left
   hand is on the viewer's right.

A picture with no figure (a blank page, a page of specks) gives a result with ``score == 0``,
an all-zero mask and no joints (empty ``joints`` and ``confidence``); it does not raise. A
figure whose axis has no limbs (a blob) gives the standing proportions fitted to its box, with
confidence 0.1 and a score of at most 0.1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from charanim.detect.drawing_mask import drawn_pieces
from charanim.detect.drawing_skeleton import skeleton_joints
from charanim.errors import ImageError
from charanim.skeleton import JOINTS

__all__ = ["DrawingResult", "detect_drawing"]

#: How many of the largest drawn pieces are tried as the figure.
PIECES = 4

#: Joints of a standing figure, as fractions of its box (x from the left, y from the top), for
#: a figure whose axis shows no limbs. Left is the character's (the viewer's right).
STANDING_BOX: dict[str, tuple[float, float]] = {
    "pelvis": (0.5, 0.53),
    "spine": (0.5, 0.405),
    "neck": (0.5, 0.28),
    "head": (0.5, 0.13),
    "l_shoulder": (0.62, 0.29),
    "l_elbow": (0.7, 0.42),
    "l_wrist": (0.76, 0.54),
    "r_shoulder": (0.38, 0.29),
    "r_elbow": (0.3, 0.42),
    "r_wrist": (0.24, 0.54),
    "l_hip": (0.58, 0.53),
    "l_knee": (0.6, 0.74),
    "l_ankle": (0.61, 0.95),
    "r_hip": (0.42, 0.53),
    "r_knee": (0.4, 0.74),
    "r_ankle": (0.39, 0.95),
}


@dataclass(frozen=True)
class DrawingResult:
    """A drawn figure found in a picture.

    Attributes
    ----------
    joints : dict of str to (float, float)
        charanim's 16 joint names (:data:`charanim.skeleton.JOINTS`) -> picture pixels (x, y),
        origin at the top-left corner, y down. Empty when ``score == 0``.
    confidence : dict of str to float
        Per joint, in [0, 1]. Empty when ``score == 0``.
    mask : (H, W) float32 array
        The figure, in [0, 1] (a soft one-pixel edge); all zero when none was found.
    score : float
        In [0, 1]: how sure we are that this is a figure. 0 for a blank page.
    """

    joints: dict[str, tuple[float, float]]
    confidence: dict[str, float]
    mask: np.ndarray
    score: float


def _as_rgb(rgb: object) -> NDArray[np.uint8]:
    a = np.asarray(rgb)
    if a.dtype != np.uint8:
        raise ImageError(f"the picture must be a uint8 array, got {a.dtype}")
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ImageError(
            f"the picture must be an (H, W), (H, W, 3) or (H, W, 4) array, got shape {a.shape}"
        )
    if min(a.shape[:2]) < 16:
        raise ImageError(f"the picture is too small to hold a figure: {a.shape[1]}x{a.shape[0]}")
    return a


def _largest_piece(fg: NDArray[np.bool_]) -> NDArray[np.bool_]:
    from scipy import ndimage

    labels, n = ndimage.label(fg)
    if n <= 1:
        return fg
    area = np.bincount(labels.ravel())
    area[0] = 0
    return labels == area.argmax()


def detect_drawing(rgb: np.ndarray, mask: np.ndarray | None = None) -> DrawingResult:
    """Find a drawn figure's mask and its 16 joints from the picture alone.

    Parameters
    ----------
    rgb : (H, W, 3), (H, W, 4) or (H, W) uint8 array
        The picture. An alpha channel that is not all opaque is taken for the figure's mask.
    mask : (H, W) array or None
        The figure's mask, if known (bool, uint8 0/255 or float in [0, 1]); it then replaces
        the segmentation and only the joints are detected.

    Returns
    -------
    DrawingResult
        ``score == 0`` (no joints, an all-zero mask) when the picture holds no figure.

    Raises
    ------
    ImageError
        The picture is not a uint8 image array, or is smaller than 16 pixels on a side; the
        mask is the wrong size or empty.
    """
    from charanim.shapes.silhouette import silhouette_source

    picture = _as_rgb(rgb)
    _, given = silhouette_source(picture, mask)
    if given is None:
        pieces = drawn_pieces(np.ascontiguousarray(picture[..., :3]), most=PIECES)
    else:
        pieces = [given.astype(np.float32)]
    if not pieces:
        return DrawingResult(
            joints={}, confidence={}, mask=np.zeros(picture.shape[:2], np.float32), score=0.0
        )
    # A page may hold more than the figure (a sun, a house, a balloon): the piece that looks
    # most like a figure is it, the larger on a tie.
    tried = []
    for soft in pieces:
        fg = _largest_piece(soft > 0.5)
        tried.append((soft, fg, skeleton_joints(fg) if fg.any() else None))
    scores = [found.score if found is not None else -1.0 for _, _, found in tried]
    soft, fg, found = tried[int(np.argmax(scores))]  # argmax: the first (larger) on a tie
    if not fg.any():
        return DrawingResult(joints={}, confidence={}, mask=soft, score=0.0)
    if found is None:
        ys, xs = np.nonzero(fg)
        x0, x1, y0, y1 = xs.min(), xs.max(), ys.min(), ys.max()
        joints = {
            n: (float(x0 + fx * (x1 - x0)), float(y0 + fy * (y1 - y0)))
            for n, (fx, fy) in STANDING_BOX.items()
        }
        return DrawingResult(
            joints=joints, confidence=dict.fromkeys(JOINTS, 0.1), mask=soft, score=0.1
        )
    # A mask the user gave is a figure by their word; a segmented one must also look like one.
    score = found.score if given is None else max(found.score, 0.5)
    return DrawingResult(
        joints=found.joints, confidence=found.confidence, mask=soft, score=float(score)
    )
