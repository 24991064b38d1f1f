"""BlazePose's person detector, after its model: the SSD anchors, the decoding of its boxes and
keypoints, weighted non-max suppression and the letterbox removal, in numpy.

From MediaPipe's ``modules/pose_detection/pose_detection_cpu.pbtxt`` (commit 85c0cdc): the SSD
anchors (``SsdAnchorsCalculator``: 5 layers, strides 8-16-32-32-32, scales 0.1484375-0.75,
fixed anchor size), the box and keypoint decoding (``TensorsToDetectionsCalculator``: 12
coordinates, x-first, scale 224, score clipping at 100, sigmoid, threshold 0.5), weighted
non-max suppression (``NonMaxSuppressionCalculator``: IoU 0.3, WEIGHTED) and the letterbox
removal (``DetectionLetterboxRemovalCalculator``). :class:`charanim.detect.blazepose.BlazePose`
runs the model and calls these.

Coordinates: normalised to the detector's square (letterboxed) input, then to the picture.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from scipy.special import expit

F32 = np.float32

#: Side of the detector's square input.
DETECTOR_SIZE: Final[int] = 224

#: ``SsdAnchorsCalculatorOptions`` of ``pose_detection_cpu.pbtxt`` (plus the proto's defaults
#: that matter: ``interpolated_scale_aspect_ratio`` 1.0, ``reduce_boxes_in_lowest_layer``
#: false).
ANCHOR_OPTIONS: Final[dict[str, object]] = {
    "num_layers": 5,
    "min_scale": 0.1484375,
    "max_scale": 0.75,
    "input_size": DETECTOR_SIZE,
    "anchor_offset": 0.5,
    "strides": (8, 16, 32, 32, 32),
    "aspect_ratios": (1.0,),
    "interpolated_scale_aspect_ratio": 1.0,
    "fixed_anchor_size": True,
}

#: ``TensorsToDetectionsCalculatorOptions``: coordinates per box, keypoints, scales.
NUM_COORDS: Final[int] = 12
NUM_KEYPOINTS: Final[int] = 4
COORD_SCALE: Final[float] = 224.0
SCORE_CLIP: Final[float] = 100.0
MIN_SCORE: Final[float] = 0.5

#: ``NonMaxSuppressionCalculatorOptions``: IoU above which boxes are merged.
NMS_IOU: Final[float] = 0.3


def _sigmoid(x: np.ndarray) -> np.ndarray:
    # expit does not overflow on the heatmap's large negative logits.
    return expit(np.asarray(x, dtype=np.float32)).astype(F32)


def ssd_anchors() -> np.ndarray:
    """The detector's SSD anchors, as ``SsdAnchorsCalculator::GenerateAnchors`` makes them.

    Layers with the same stride share one grid; each layer contributes one anchor per
    aspect ratio plus one interpolated-scale anchor per cell. With the pose detector's
    options that is 28x28x2 + 14x14x2 + 7x7x6 = 2254 anchors.

    Returns
    -------
    (2254, 4) float32 array
        ``(x_center, y_center, width, height)`` of each anchor, normalised to [0, 1]; the
        anchor size is fixed at 1.
    """
    o = ANCHOR_OPTIONS
    strides: tuple[int, ...] = o["strides"]  # type: ignore[assignment]
    ratios: tuple[float, ...] = o["aspect_ratios"]  # type: ignore[assignment]
    n_layers = int(o["num_layers"])  # type: ignore[call-overload]
    size = int(o["input_size"])  # type: ignore[call-overload]
    offset = float(o["anchor_offset"])  # type: ignore[arg-type]
    interpolated = float(o["interpolated_scale_aspect_ratio"])  # type: ignore[arg-type]
    out = []
    layer = 0
    while layer < n_layers:
        n_per_cell = 0
        last = layer
        while last < len(strides) and strides[last] == strides[layer]:
            n_per_cell += len(ratios) + (1 if interpolated > 0 else 0)
            last += 1
        fm = math.ceil(size / strides[layer])
        ys, xs = np.meshgrid(np.arange(fm), np.arange(fm), indexing="ij")
        centres = np.stack([(xs + offset) / fm, (ys + offset) / fm], axis=-1).reshape(-1, 2)
        centres = np.repeat(centres, n_per_cell, axis=0)
        # fixed_anchor_size: every anchor is 1 x 1.
        out.append(np.concatenate([centres, np.ones_like(centres)], axis=1))
        layer = last
    return np.concatenate(out).astype(F32)


def decode_detections(
    raw_boxes: np.ndarray, raw_scores: np.ndarray, anchors: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decode the detector's raw tensors (``TensorsToDetectionsCalculator``).

    Parameters
    ----------
    raw_boxes : (N, 12) float array
        Per anchor: box centre offset x, y, box width, height, then 4 keypoints (x, y), all in
        224-pixel units relative to the anchor (``reverse_output_order``: x first).
    raw_scores : (N,) or (N, 1) float array
        Logits.
    anchors : (N, 4) float array
        From :func:`ssd_anchors`.

    Returns
    -------
    boxes : (M, 4) float32 array
        ``(xmin, ymin, xmax, ymax)`` of each box scoring at least :data:`MIN_SCORE`,
        normalised to the detector's (letterboxed) input.
    keypoints : (M, 4, 2) float32 array
        Its keypoints (0: mid-hip, 1: full-body size and rotation, 2: mid-shoulder, 3: upper
        body size and rotation), normalised likewise.
    scores : (M,) float32 array
        Sigmoid of the logit clipped to +-100.
    """
    raw = np.asarray(raw_boxes, dtype=F32).reshape(-1, NUM_COORDS)
    a = np.asarray(anchors, dtype=F32)
    logits = np.clip(np.asarray(raw_scores, dtype=F32).reshape(-1), -SCORE_CLIP, SCORE_CLIP)
    scores = _sigmoid(logits)
    keep = scores >= MIN_SCORE
    raw, a, scores = raw[keep], a[keep], scores[keep]
    axy, awh = a[:, None, :2], a[:, None, 2:]
    centre = raw[:, 0:2] / COORD_SCALE * a[:, 2:] + a[:, :2]
    wh = raw[:, 2:4] / COORD_SCALE * a[:, 2:]
    boxes = np.concatenate([centre - wh / 2, centre + wh / 2], axis=1)
    kp = raw[:, 4:].reshape(-1, NUM_KEYPOINTS, 2) / COORD_SCALE * awh + axy
    return boxes.astype(F32), kp.astype(F32), scores


def box_iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Intersection over union of one ``(xmin, ymin, xmax, ymax)`` box with (M, 4) boxes."""
    box = np.asarray(box, dtype=np.float64)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    iw = np.minimum(box[2], boxes[:, 2]) - np.maximum(box[0], boxes[:, 0])
    ih = np.minimum(box[3], boxes[:, 3]) - np.maximum(box[1], boxes[:, 1])
    inter = np.where((iw > 0) & (ih > 0), iw * ih, 0.0)
    area = (box[2] - box[0]) * (box[3] - box[1])
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    union = area + areas - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def weighted_nms(
    boxes: np.ndarray, keypoints: np.ndarray, scores: np.ndarray, threshold: float = NMS_IOU
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted non-max suppression (``NonMaxSuppressionCalculator``, algorithm WEIGHTED).

    The best remaining box and every remaining box overlapping it by an IoU above
    ``threshold`` are merged into one detection: their boxes and keypoints averaged with the
    scores as weights, the score the best box's.

    Parameters
    ----------
    boxes : (M, 4) float array
        ``(xmin, ymin, xmax, ymax)``.
    keypoints : (M, K, 2) float array
    scores : (M,) float array
    threshold : float
        IoU above which a box joins the best one.

    Returns
    -------
    boxes : (D, 4) float32 array
    keypoints : (D, K, 2) float32 array
    scores : (D,) float32 array
        The merged detections, best first.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    keypoints = np.asarray(keypoints, dtype=np.float64)
    k = keypoints.shape[1] if keypoints.ndim == 3 else 0
    keypoints = keypoints.reshape(len(boxes), k, 2)
    order = np.argsort(-scores, kind="stable")
    out_b, out_k, out_s = [], [], []
    # One pass per output detection (a handful), each vectorised over the boxes left.
    while order.size:
        best = order[0]
        iou = box_iou(boxes[best], boxes[order])
        take = iou > threshold
        take[0] = True  # the best box itself (even a degenerate one, whose IoU is 0)
        cand = order[take]
        w = scores[cand]
        out_b.append((boxes[cand] * w[:, None]).sum(0) / w.sum())
        out_k.append((keypoints[cand] * w[:, None, None]).sum(0) / w.sum())
        out_s.append(scores[best])
        order = order[~take]
    return (
        np.asarray(out_b, dtype=F32).reshape(-1, 4),
        np.asarray(out_k, dtype=F32).reshape(-1, k, 2),
        np.asarray(out_s, dtype=F32).reshape(-1),
    )


def letterbox_padding(width: int, height: int, size: int = DETECTOR_SIZE) -> np.ndarray:
    """The padding of a ``width`` x ``height`` picture fitted into a square (``PadRoi``).

    Returns
    -------
    (4,) float array
        ``(left, top, right, bottom)`` as fractions of the square's side.
    """
    roi_aspect = height / width
    if roi_aspect < 1.0:  # wider than tall: bands above and below
        v = (1.0 - roi_aspect) / 2.0
        return np.array([0.0, v, 0.0, v])
    h = (1.0 - 1.0 / roi_aspect) / 2.0
    return np.array([h, 0.0, h, 0.0])


def remove_letterbox(points: np.ndarray, padding: np.ndarray) -> np.ndarray:
    """Points normalised to the letterboxed square -> normalised to the picture
    (``DetectionLetterboxRemovalCalculator``).

    Parameters
    ----------
    points : (..., 2) float array
    padding : (4,) float array
        From :func:`letterbox_padding`.
    """
    left, top, right, bottom = np.asarray(padding, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    return np.stack(
        [(p[..., 0] - left) / (1.0 - left - right), (p[..., 1] - top) / (1.0 - top - bottom)],
        axis=-1,
    )


__all__ = [
    "ANCHOR_OPTIONS",
    "COORD_SCALE",
    "DETECTOR_SIZE",
    "MIN_SCORE",
    "NMS_IOU",
    "NUM_COORDS",
    "NUM_KEYPOINTS",
    "SCORE_CLIP",
    "box_iou",
    "decode_detections",
    "letterbox_padding",
    "remove_letterbox",
    "ssd_anchors",
    "weighted_nms",
]
