"""Planar YUV 4:2:0 frames composed in Python (:func:`yuv420p`), as the renderer lays out its
own (:meth:`charanim.render.Renderer.render_yuv420p`): for an animation whose background moves
(:mod:`charanim.animate.framing`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["yuv420p"]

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
