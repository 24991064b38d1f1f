"""An independent BT.709 limited-range RGB -> yuv420p conversion in floating point, the
oracle the renderer's own conversion is tested against."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

KR, KB = 0.2126, 0.0722
KG = 1.0 - KR - KB


def yuv420p_reference(rgba: NDArray[np.uint8]) -> NDArray[np.float64]:
    """Planar YUV 4:2:0 of an opaque frame, unrounded.

    Parameters
    ----------
    rgba : (H, W, 3|4) uint8 array
        Even ``H`` and ``W``; alpha, if present, is ignored (the frame must be opaque).

    Returns
    -------
    (3 * H // 2, W) float64 array
        Luma rows ``16 + 219 Y'/255`` with ``Y' = 0.2126 R + 0.7152 G + 0.0722 B``, then the
        Cb and Cr planes (``128 + 224 (B - Y') / (1.8556 * 255)`` and
        ``128 + 224 (R - Y') / (1.5748 * 255)``) of each 2x2 block's mean colour, laid out
        as FFmpeg's ``yuv420p``.
    """
    rgb = rgba[..., :3].astype(np.float64)
    h, w = rgb.shape[:2]
    luma = 16.0 + 219.0 / 255.0 * (rgb @ np.array([KR, KG, KB]))
    mean = rgb.reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3))
    y = mean @ np.array([KR, KG, KB])
    cb = 128.0 + 224.0 / 255.0 * (mean[..., 2] - y) / (2.0 * (1.0 - KB))
    cr = 128.0 + 224.0 / 255.0 * (mean[..., 0] - y) / (2.0 * (1.0 - KR))
    return np.concatenate([luma.ravel(), cb.ravel(), cr.ravel()]).reshape(3 * h // 2, w)
