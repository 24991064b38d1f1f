"""Synthetic pictures with a known answer for the matting, completion and texture tests.

Every scene is composited with the matting equation ``I = alpha F + (1 - alpha) B`` from a
known alpha, foreground F and background B (colours in [0, 1]), so the tests can measure
how close each estimate comes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: The character's colour in the completion scenes: pure magenta, absent from every background.
MAGENTA = np.array([1.0, 0.0, 1.0])


@dataclass(frozen=True)
class Scene:
    picture: NDArray[np.uint8]  # (H, W, 4), opaque
    alpha: NDArray[np.float32]  # (H, W) true alpha
    foreground: NDArray[np.float64]  # (H, W, 3) true F in [0, 1]
    background: NDArray[np.float64]  # (H, W, 3) true B in [0, 1]


def _grid(h: int, w: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    yy, xx = np.mgrid[:h, :w].astype(np.float64)
    return yy, xx


def textured_background(h: int, w: int) -> NDArray[np.float64]:
    """A blue-green background with smooth stripes (no red-magenta anywhere)."""
    yy, xx = _grid(h, w)
    return np.stack(
        [
            0.15 + 0.1 * np.sin(yy / 13),
            0.45 + 0.2 * np.cos(xx / 15),
            0.6 + 0.15 * np.sin((xx + yy) / 19),
        ],
        -1,
    )


def _composite(alpha: np.ndarray, fg: np.ndarray, bg: np.ndarray) -> Scene:
    img = alpha[..., None] * fg + (1 - alpha[..., None]) * bg
    rgb = np.rint(img * 255).astype(np.uint8)
    pic = np.dstack([rgb, np.full(alpha.shape, 255, np.uint8)])
    return Scene(pic, alpha.astype(np.float32), fg, bg)


def blob(h: int = 160, w: int = 200, ramp: float = 6.0, *, magenta: bool = False) -> Scene:
    """A wobbly blob whose alpha falls linearly from 1 to 0 over ``ramp`` pixels, with a
    textured orange foreground (or flat magenta) over :func:`textured_background`."""
    yy, xx = _grid(h, w)
    cy, cx, r = h / 2, w / 2, min(h, w) * 0.3
    ang = np.arctan2(yy - cy, xx - cx)
    radius = r * (1 + 0.12 * np.sin(3 * ang) + 0.05 * np.cos(5 * ang))
    dist = np.hypot(yy - cy, xx - cx) - radius
    alpha = np.clip(0.5 - dist / ramp, 0, 1)
    if magenta:
        fg = np.broadcast_to(MAGENTA, (h, w, 3)).copy()
    else:
        fg = np.stack(
            [
                0.85 + 0.1 * np.sin(xx / 9),
                0.35 + 0.15 * np.sin(yy / 11 + xx / 17),
                0.2 + 0.1 * np.cos(yy / 7),
            ],
            -1,
        )
    return _composite(alpha, fg, textured_background(h, w))


def border_blob(h: int = 120, w: int = 160) -> Scene:
    """A magenta blob cut by the picture's left and bottom borders, covering ~40 % of it."""
    yy, xx = _grid(h, w)
    dist = np.hypot((yy - h) / 1.0, (xx - 0) / 1.2) - 0.75 * h
    alpha = np.clip(0.5 - dist / 3.0, 0, 1)
    fg = np.broadcast_to(MAGENTA, (h, w, 3)).copy()
    return _composite(alpha, fg, textured_background(h, w))


@dataclass(frozen=True)
class TwoLayers:
    picture: NDArray[np.uint8]
    coverage: list[NDArray[np.bool_]]  # front disc, back rectangle
    alpha: NDArray[np.float32]
    front: NDArray[np.float64]  # (3,) colour of the front layer
    back: NDArray[np.float64]  # (3,) colour of the back layer


def two_layers(h: int = 120, w: int = 160) -> TwoLayers:
    """A magenta disc (layer 0) in front of a yellow rectangle (layer 1), soft-edged (3 px)
    on the silhouette, over :func:`textured_background`. The picture's disc is half a pixel
    larger than the disc's coverage, as a fitted mesh is never exact."""
    yy, xx = _grid(h, w)
    disc_d = np.hypot(yy - 60, xx - 70) - 25
    rect_d = np.maximum(np.abs(xx - 90) - 40, np.abs(yy - 60) - 18)
    alpha = np.clip(0.5 - np.minimum(disc_d, rect_d) / 3, 0, 1)
    front, back = MAGENTA, np.array([1.0, 0.9, 0.0])
    fg = np.where((disc_d < 0.5)[..., None], front, back)
    scene = _composite(alpha, fg, textured_background(h, w))
    return TwoLayers(scene.picture, [disc_d < 0, rect_d < 0], scene.alpha, front, back)
