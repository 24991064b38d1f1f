"""BlazePose (MediaPipe's pose detector and landmark model) as MediaPipe runs it, in numpy.

The two models (:mod:`charanim.detect.model_files`) run in LiteRT; everything around them is
re-implemented here from MediaPipe's source (github.com/google-ai-edge/mediapipe, commit
85c0cdc), with the constants of its graphs:

* ``modules/pose_detection/pose_detection_cpu.pbtxt``: the 224x224 letterboxed input in
  [-1, 1] (``ImageToTensorCalculator``), the SSD anchors (``SsdAnchorsCalculator``: 5 layers,
  strides 8-16-32-32-32, scales 0.1484375-0.75, fixed anchor size), the box and keypoint
  decoding (``TensorsToDetectionsCalculator``: 12 coordinates, x-first, scale 224, score
  clipping at 100, sigmoid, threshold 0.5), weighted non-max suppression
  (``NonMaxSuppressionCalculator``: IoU 0.3, WEIGHTED) and the letterbox removal;
* ``modules/pose_landmark/pose_detection_to_roi.pbtxt``: the detection's region of interest
  (``AlignmentPointsRectsCalculator`` from keypoint 0 to keypoint 1, target angle 90 degrees;
  ``RectTransformationCalculator``: scale 1.25, square long side);
* ``modules/pose_landmark/pose_landmark_by_roi_cpu.pbtxt`` and
  ``tensors_to_pose_landmarks_and_segmentation.pbtxt``: the 256x256 rotated crop in [0, 1]
  (border replicated), 39 landmarks x 5 values (``TensorsToLandmarksCalculator``: sigmoid
  visibility and presence), the heatmap refinement (``RefineLandmarksFromHeatmapCalculator``:
  kernel 7, minimum confidence 0.5), the pose presence flag and the sigmoid segmentation;
* ``pose_landmarks_and_segmentation_inverse_projection.pbtxt``: landmarks projected back
  from the ROI (``LandmarkProjectionCalculator``) and the mask warped back to the picture
  (``WarpAffineCalculator``, zero border).

Coordinates: pixels of the picture, origin at its top-left corner, x right, y down. A
rotation is in radians, positive from +x towards +y (clockwise on screen), as MediaPipe's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import cv2
import numpy as np
from scipy.special import expit

from charanim.detect import model_files

F32 = np.float32

#: Side of the detector's square input.
DETECTOR_SIZE: Final[int] = 224

#: Side of the landmark model's square input.
LANDMARK_SIZE: Final[int] = 256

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

#: ``RectTransformationCalculatorOptions`` of the detection's ROI.
ROI_SCALE: Final[float] = 1.25

#: ``RefineLandmarksFromHeatmapCalculatorOptions``: kernel (the graph's) and the proto's
#: default minimum confidence.
HEATMAP_KERNEL: Final[int] = 7
HEATMAP_MIN_CONFIDENCE: Final[float] = 0.5

#: Landmarks the model outputs (33 body landmarks, 2 auxiliary, 4 unused).
NUM_LANDMARKS: Final[int] = 39

#: MediaPipe's names of the 33 body landmarks, in the model's order. "left" is the person's.
LANDMARK_NAMES: Final[tuple[str, ...]] = (
    "nose",
    "left_eye_inner",
    "left_eye",
    "left_eye_outer",
    "right_eye_inner",
    "right_eye",
    "right_eye_outer",
    "left_ear",
    "right_ear",
    "mouth_left",
    "mouth_right",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_pinky",
    "right_pinky",
    "left_index",
    "right_index",
    "left_thumb",
    "right_thumb",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_heel",
    "right_heel",
    "left_foot_index",
    "right_foot_index",
)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    # expit does not overflow on the heatmap's large negative logits.
    return expit(np.asarray(x, dtype=np.float32)).astype(F32)


# -- the detector ----------------------------------------------------------------------------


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


# -- regions of interest ---------------------------------------------------------------------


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


# -- the landmark model ----------------------------------------------------------------------


def refine_from_heatmap(
    landmarks: np.ndarray,
    heatmap: np.ndarray,
    kernel: int = HEATMAP_KERNEL,
    min_confidence: float = HEATMAP_MIN_CONFIDENCE,
) -> np.ndarray:
    """Move each landmark to the heatmap's weighted mean near it
    (``RefineLandmarksFromHeatMap``).

    Around the heatmap cell holding the landmark (``int(x * w)``, ``int(y * h)``), a
    ``kernel`` x ``kernel`` window (cut at the heatmap's edge) of sigmoid confidences gives
    the weighted mean cell; the landmark moves there (cell index / size, as MediaPipe, with
    no half-cell offset) when the window's largest confidence is at least
    ``min_confidence``. Landmarks outside the heatmap stay.

    Parameters
    ----------
    landmarks : (L, 2) float array
        Normalised to the crop, [0, 1].
    heatmap : (h, w, L) float array
        Logits.

    Returns
    -------
    (L, 2) float64 array
    """
    lm = np.asarray(landmarks, dtype=np.float64).reshape(-1, 2)
    hm = np.asarray(heatmap, dtype=np.float32)
    h, w, n = hm.shape
    if n != len(lm):
        raise ValueError(f"the heatmap has {n} layers for {len(lm)} landmarks")
    # C++'s int() truncates towards zero.
    col = np.trunc(lm[:, 0] * w).astype(np.int64)
    row = np.trunc(lm[:, 1] * h).astype(np.int64)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    half = (kernel - 1) // 2
    off = np.arange(-half, half + 1)
    cols = col[:, None, None] + off[None, None, :]  # (L, 1, k)
    rows = row[:, None, None] + off[None, :, None]  # (L, k, 1)
    valid = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h) & inside[:, None, None]
    cc = np.clip(cols, 0, w - 1)
    rr = np.clip(rows, 0, h - 1)
    layer = np.arange(len(lm))[:, None, None]
    conf = np.where(valid, _sigmoid(hm[rr, cc, layer]).astype(np.float64), 0.0)  # (L, k, k)
    total = conf.sum(axis=(1, 2))
    peak = conf.max(axis=(1, 2))
    wc = (conf * cols).sum(axis=(1, 2))
    wr = (conf * rows).sum(axis=(1, 2))
    refine = inside & (peak >= min_confidence) & (total > 0)
    safe = np.where(total > 0, total, 1.0)
    out = lm.copy()
    out[refine, 0] = wc[refine] / w / safe[refine]
    out[refine, 1] = wr[refine] / h / safe[refine]
    return out


@dataclass(frozen=True)
class PersonBox:
    """One person the detector found.

    Attributes
    ----------
    score : float
        The detector's confidence, [0.5, 1].
    face_box : (4,) float array
        ``(x0, y0, x1, y1)`` of the face box, picture pixels.
    keypoints : (4, 2) float array
        Mid-hip, full-body scale point, mid-shoulder, upper-body scale point (pixels).
    roi : RotatedRect
        The landmark model's region for this person.
    """

    score: float
    face_box: np.ndarray
    keypoints: np.ndarray
    roi: RotatedRect

    @property
    def body_box(self) -> tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)``: the circle around the mid-hip through the scale point, the
        detector's estimate of the whole body, as an axis-aligned box (may pass the picture's
        edges)."""
        (x0, y0), (x1, y1) = self.keypoints[0], self.keypoints[1]
        r = math.hypot(x1 - x0, y1 - y0)
        return (x0 - r, y0 - r, x0 + r, y0 + r)


@dataclass(frozen=True)
class PoseLandmarks:
    """The landmark model's answer for one ROI, in picture pixels.

    Attributes
    ----------
    points : (33, 2) float64 array
        The body landmarks (:data:`LANDMARK_NAMES`), ``(x, y)`` pixels; may lie outside the
        picture.
    z : (33,) float64 array
        Depth, in the units of x (smaller = nearer).
    visibility, presence : (33,) float32 arrays
        Sigmoid of the model's visibility and presence logits.
    auxiliary : (2, 2) float64 array
        The two auxiliary landmarks (body centre, a point setting the body's size).
    pose_presence : float
        The model's flag that there is a person in the ROI, [0, 1].
    mask : (H, W) float32 array
        The person's soft segmentation over the whole picture, [0, 1].
    roi : RotatedRect
        Where the model looked.
    """

    points: np.ndarray
    z: np.ndarray
    visibility: np.ndarray
    presence: np.ndarray
    auxiliary: np.ndarray
    pose_presence: float
    mask: np.ndarray
    roi: RotatedRect


class BlazePose:
    """MediaPipe's BlazePose detector and landmark model on one picture at a time.

    Parameters
    ----------
    threads : int
        CPU threads LiteRT may use per model.
    refine : bool
        Refine the landmarks with the heatmap (as MediaPipe does); false only to measure
        what the step brings.

    Raises
    ------
    ModelFileError
        If a model file is missing or corrupt, or LiteRT is missing.
    """

    def __init__(self, threads: int = 1, *, refine: bool = True) -> None:
        self._det = model_files.interpreter(model_files.DETECTOR, threads)
        self._lmk = model_files.interpreter(model_files.LANDMARKER, threads)
        self._anchors = ssd_anchors()
        self.refine = refine
        n = len(self._anchors)
        det_out = {tuple(d["shape"]): d["index"] for d in self._det.get_output_details()}
        self._det_boxes = det_out[(1, n, NUM_COORDS)]
        self._det_scores = det_out[(1, n, 1)]
        lmk_out = {tuple(d["shape"]): d["index"] for d in self._lmk.get_output_details()}
        self._lmk_points = lmk_out[(1, NUM_LANDMARKS * 5)]
        self._lmk_flag = lmk_out[(1, 1)]
        self._lmk_mask = lmk_out[(1, LANDMARK_SIZE, LANDMARK_SIZE, 1)]
        self._lmk_heat = next(v for k, v in lmk_out.items() if len(k) == 4 and k[3] == 39)

    def detect_people(self, rgb: np.ndarray) -> list[PersonBox]:
        """Every person the detector finds on ``rgb``, best score first.

        Parameters
        ----------
        rgb : (H, W, 3) uint8 array
        """
        h, w = rgb.shape[:2]
        roi = full_picture_roi(w, h)
        x = crop(rgb, roi, DETECTOR_SIZE, replicate=False, value_range=(-1.0, 1.0))
        it = self._det
        it.set_tensor(it.get_input_details()[0]["index"], x[None])
        it.invoke()
        raw_boxes = it.get_tensor(self._det_boxes)[0]
        raw_scores = it.get_tensor(self._det_scores)[0]
        boxes, kps, scores = decode_detections(raw_boxes, raw_scores, self._anchors)
        boxes, kps, scores = weighted_nms(boxes, kps, scores)
        pad = letterbox_padding(w, h)
        size = np.array([w, h], dtype=np.float64)
        boxes_px = remove_letterbox(boxes.reshape(-1, 2, 2), pad).reshape(-1, 4) * np.tile(size, 2)
        kps_px = remove_letterbox(kps, pad) * size
        return [
            PersonBox(float(s), b, k, detection_roi(k))
            for s, b, k in zip(scores, boxes_px, kps_px, strict=True)
        ]

    def landmarks(self, rgb: np.ndarray, roi: RotatedRect) -> PoseLandmarks:
        """Run the landmark model on ``roi`` of ``rgb`` and map its answer to the picture.

        Parameters
        ----------
        rgb : (H, W, 3) uint8 array
        roi : RotatedRect
            A square region in picture pixels (e.g. :func:`detection_roi`).
        """
        h, w = rgb.shape[:2]
        x = crop(rgb, roi, LANDMARK_SIZE, replicate=True, value_range=(0.0, 1.0))
        it = self._lmk
        it.set_tensor(it.get_input_details()[0]["index"], x[None])
        it.invoke()
        raw = it.get_tensor(self._lmk_points).reshape(NUM_LANDMARKS, 5)
        flag = float(it.get_tensor(self._lmk_flag).reshape(()))
        seg = it.get_tensor(self._lmk_mask)[0, :, :, 0]
        heat = it.get_tensor(self._lmk_heat)[0]
        uv = raw[:, :2].astype(np.float64) / LANDMARK_SIZE
        if self.refine:
            uv = refine_from_heatmap(uv, heat)
        # The crop is square and so is the ROI: no letterbox to remove before projecting.
        xy = roi.to_picture(uv)
        mask = cv2.warpAffine(
            _sigmoid(seg),
            roi_affine(roi, LANDMARK_SIZE),
            (w, h),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        return PoseLandmarks(
            points=xy[:33],
            z=raw[:33, 2].astype(np.float64) / LANDMARK_SIZE * roi.width,
            visibility=_sigmoid(raw[:33, 3]),
            presence=_sigmoid(raw[:33, 4]),
            auxiliary=xy[33:35],
            pose_presence=flag,
            mask=np.clip(mask, 0.0, 1.0).astype(F32),
            roi=roi,
        )


__all__ = [
    "LANDMARK_NAMES",
    "BlazePose",
    "PersonBox",
    "PoseLandmarks",
    "RotatedRect",
    "box_iou",
    "crop",
    "decode_detections",
    "detection_roi",
    "letterbox_padding",
    "refine_from_heatmap",
    "remove_letterbox",
    "roi_affine",
    "ssd_anchors",
    "weighted_nms",
]
