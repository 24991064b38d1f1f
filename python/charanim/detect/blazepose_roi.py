"""BlazePose's regions of interest: the rotated rectangle, the landmark model's region of a
detection, and the affine crops both models take as input, in numpy and OpenCV.

From MediaPipe's ``modules/pose_landmark/pose_detection_to_roi.pbtxt`` (commit 85c0cdc): the
detection's region (``AlignmentPointsRectsCalculator`` from keypoint 0 to keypoint 1, target
angle 90 degrees; ``RectTransformationCalculator``: scale 1.25, square long side); the crop as
``ImageToTensorCalculator`` makes it (``cv2.warpAffine`` of the rectangle's corners) and the
projection back from a rectangle (``LandmarkProjectionCalculator``).

Coordinates: pixels of the picture, origin at its top-left corner, x right, y down. A
rotation is in radians, positive from +x towards +y (clockwise on screen), as MediaPipe's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import cv2
import numpy as np

F32 = np.float32

#: ``RectTransformationCalculatorOptions`` of the detection's ROI.
ROI_SCALE: Final[float] = 1.25


@dataclass(frozen=True)
class RotatedRect:
    """A rotated rectangle in picture pixels (MediaPipe's ``NormalizedRect`` times the size).

    Attributes
    ----------
    cx, cy : float
        Centre.
    width, height : float
        Side lengths before rotation.
    rotation : float
        Radians, positive from +x towards +y.
    """

    cx: float
    cy: float
    width: float
    height: float
    rotation: float

    def corners(self) -> np.ndarray:
        """(4, 2) float array: the top-left, top-right, bottom-right, bottom-left corners (in
        the rectangle's own frame) in picture pixels."""
        u = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
        return self.to_picture(u + 0.5)

    def to_picture(self, uv: np.ndarray) -> np.ndarray:
        """Points normalised to the rectangle, (..., 2) in [0, 1], -> picture pixels
        (``LandmarkProjectionCalculator``)."""
        uv = np.asarray(uv, dtype=np.float64)
        x = (uv[..., 0] - 0.5) * self.width
        y = (uv[..., 1] - 0.5) * self.height
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        return np.stack([self.cx + c * x - s * y, self.cy + s * x + c * y], axis=-1)

    def from_picture(self, xy: np.ndarray) -> np.ndarray:
        """Picture pixels, (..., 2), -> normalised to the rectangle (the inverse of
        :meth:`to_picture`)."""
        xy = np.asarray(xy, dtype=np.float64)
        dx, dy = xy[..., 0] - self.cx, xy[..., 1] - self.cy
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        return np.stack(
            [(c * dx + s * dy) / self.width + 0.5, (-s * dx + c * dy) / self.height + 0.5],
            axis=-1,
        )

    def bounds(self) -> tuple[float, float, float, float]:
        """The axis-aligned box ``(x0, y0, x1, y1)`` around the rectangle."""
        c = self.corners()
        return (
            float(c[:, 0].min()),
            float(c[:, 1].min()),
            float(c[:, 0].max()),
            float(c[:, 1].max()),
        )


def normalize_radians(angle: float) -> float:
    """``angle`` in [-pi, pi) (MediaPipe's ``NormalizeRadians``)."""
    return angle - 2 * math.pi * math.floor((angle + math.pi) / (2 * math.pi))


def detection_roi(keypoints: np.ndarray) -> RotatedRect:
    """The landmark model's ROI of one detection (``pose_detection_to_roi.pbtxt``).

    ``AlignmentPointsRectsCalculator``: centred on keypoint 0 (mid-hip), a square of side twice
    the distance to keypoint 1, rotated so that keypoint 0 -> 1 points up (target angle 90
    degrees); then ``RectTransformationCalculator``: square on the long side, scaled by 1.25.

    Parameters
    ----------
    keypoints : (K, 2) float array
        The detection's keypoints in picture pixels (K >= 2).
    """
    kp = np.asarray(keypoints, dtype=np.float64)
    (x0, y0), (x1, y1) = kp[0], kp[1]
    side = 2.0 * math.hypot(x1 - x0, y1 - y0)
    rotation = normalize_radians(math.pi / 2 - math.atan2(-(y1 - y0), x1 - x0))
    side *= ROI_SCALE  # square_long: the side is already the long side
    return RotatedRect(float(x0), float(y0), side, side, rotation)


def roi_affine(roi: RotatedRect, size: int) -> np.ndarray:
    """The affine map from a ``size`` x ``size`` crop's pixels to the picture's pixels.

    As MediaPipe's OpenCV converter: the crop's corners (0, 0), (size, 0), (size, size) go to
    the ROI's corners (``cv::boxPoints``), and ``cv2.warpAffine`` samples at pixel indices.

    Returns
    -------
    (2, 3) float64 array
    """
    c = roi.corners().astype(np.float32)
    dst = np.array([[0, 0], [size, 0], [size, size]], dtype=np.float32)
    return cv2.getAffineTransform(dst, c[:3]).astype(np.float64)


def crop(
    rgb: np.ndarray, roi: RotatedRect, size: int, *, replicate: bool, value_range: tuple
) -> np.ndarray:
    """The ROI of ``rgb`` resampled to ``size`` x ``size`` (``ImageToTensorCalculator``).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array
    roi : RotatedRect
    size : int
    replicate : bool
        Extend the picture's border pixels beyond it (else black).
    value_range : (float, float)
        What 0 and 255 become.

    Returns
    -------
    (size, size, 3) float32 array
    """
    m = roi_affine(roi, size)
    out = cv2.warpAffine(
        rgb,
        m,
        (size, size),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REPLICATE if replicate else cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    lo, hi = value_range
    return out.astype(F32) * F32((hi - lo) / 255.0) + F32(lo)


def full_picture_roi(width: int, height: int) -> RotatedRect:
    """The whole picture, padded to a square around its centre (the detector's input)."""
    side = float(max(width, height))
    return RotatedRect(width / 2.0, height / 2.0, side, side, 0.0)


__all__ = [
    "ROI_SCALE",
    "RotatedRect",
    "crop",
    "detection_roi",
    "full_picture_roi",
    "normalize_radians",
    "roi_affine",
]
