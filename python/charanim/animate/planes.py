"""Frames as the video encoders take them: planar YUV 4:2:0 (BT.709, limited range).

The renderer converts the frames it draws itself (:meth:`charanim.render.Renderer.
render_yuv420p`); :func:`yuv420p` converts a frame composed in Python (over a moving
background) the same way, and :func:`pad_layer` is the layer with which the renderer paints
the one-pixel padding that an odd-sized MP4 frame is stored with
(:meth:`charanim.animate.Animation.yuv420p_frames`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from charanim.errors import InputError

_KR, _KB = 0.2126, 0.0722
_KG = 1.0 - _KR - _KB
# BT.709 limited range, RGB -> (Y, Cb, Cr) as an affine map of 0..255 values.
_YCC = np.array(
    [
        [_KR * 219 / 255, _KG * 219 / 255, _KB * 219 / 255, 16.0],
        [-_KR / (2 * (1 - _KB)) * 224 / 255, -_KG / (2 * (1 - _KB)) * 224 / 255, 112 / 255, 128.0],
        [112 / 255, -_KG / (2 * (1 - _KR)) * 224 / 255, -_KB / (2 * (1 - _KR)) * 224 / 255, 128.0],
    ],
    dtype=np.float32,
)


def yuv420p(rgba: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Planar YUV 4:2:0 (BT.709, limited range) of an opaque ``(H, W, 3|4)`` uint8 frame of
    even size, laid out as :meth:`charanim.render.Renderer.render_yuv420p` lays it out
    (chroma from each 2x2 block's mean colour); for frames composed in Python (a moving
    background). Within 0.5 of the exact values before rounding.
    """
    import cv2

    rgb = np.ascontiguousarray(np.asarray(rgba)[..., :3])
    h, w = rgb.shape[:2]
    out = np.empty((3 * h // 2, w), dtype=np.uint8)
    out[:h] = cv2.transform(rgb, _YCC[:1])
    mean = cv2.resize(rgb.astype(np.float32), (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    chroma = np.clip(np.rint(cv2.transform(mean, _YCC[1:])), 0, 255).astype(np.uint8)
    flat = out[h:].reshape(-1)
    q = (h // 2) * (w // 2)
    flat[:q] = chroma[..., 0].ravel()
    flat[q:] = chroma[..., 1].ravel()
    return out


def colour3(value: Any) -> tuple[int, int, int]:
    """An (r, g, b) colour of 0..255 integers."""
    rgb = tuple(int(v) for v in np.asarray(value).ravel())
    if len(rgb) != 3 or not all(0 <= v <= 255 for v in rgb):
        raise InputError(f"padding must be an (r, g, b) colour of 0..255 values, got {value!r}")
    return rgb  # type: ignore[return-value]


def pad_layer(width: int, height: int, texture: int) -> tuple[Any, ...]:
    """The layer that paints the padding of an odd-sized frame: one quad over the column
    right of ``width`` and one over the row below ``height`` (each reaching past the padded
    canvas), sampling the centre of ``texture``, a solid (2, 2) texture of the padding
    colour. A pixel is drawn when its centre is inside a triangle, and the quads' inner
    edges lie half a pixel outside the frame (``width - 0.5``, ``height - 0.5``), so they
    cover the padding exactly and no pixel of the frame.

    Returns
    -------
    (texture, (N, 2) float32 positions, (N, 2) float32 uvs, (M, 3) uint32 triangles, None)
    """
    x1, y1 = width + 1.5, height + 1.5
    quads = []
    if width % 2:
        quads.append((width - 0.5, -1.0, x1, y1))
    if height % 2:
        quads.append((-1.0, height - 0.5, x1, y1))
    pos = np.array(
        [[(a, b), (c, b), (c, d), (a, d)] for a, b, c, d in quads], dtype=np.float32
    ).reshape(-1, 2)
    tris = np.array(
        [[4 * q, 4 * q + 1, 4 * q + 2, 4 * q, 4 * q + 2, 4 * q + 3] for q in range(len(quads))],
        dtype=np.uint32,
    ).reshape(-1, 3)
    uvs = np.full_like(pos, 1.0)  # the middle of the (2, 2) texture: its one colour
    return (texture, pos, uvs, tris, None)


__all__ = ["colour3", "pad_layer", "yuv420p"]
