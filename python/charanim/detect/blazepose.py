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

This module holds the landmark model's side (its names and sizes, the heatmap refinement, the
results :class:`PersonBox` and :class:`PoseLandmarks`) and :class:`BlazePose`, which runs both
models; the detector's decoding (anchors, boxes and keypoints, weighted NMS, the letterbox) is
in :mod:`charanim.detect.blazepose_detector`, the regions of interest and the crops in
:mod:`charanim.detect.blazepose_roi`. Their names are importable from here too.
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import cv2
import numpy as np

from charanim.detect import model_files
from charanim.detect.blazepose_detector import (
    ANCHOR_OPTIONS,
    COORD_SCALE,
    DETECTOR_SIZE,
    F32,
    MIN_SCORE,
    NMS_IOU,
    NUM_COORDS,
    NUM_KEYPOINTS,
    SCORE_CLIP,
    _sigmoid,
    box_iou,
    decode_detections,
    letterbox_padding,
    remove_letterbox,
    ssd_anchors,
    weighted_nms,
)
from charanim.detect.blazepose_roi import (
    ROI_SCALE,
    RotatedRect,
    crop,
    detection_roi,
    full_picture_roi,
    normalize_radians,
    roi_affine,
)

#: Side of the landmark model's square input.
LANDMARK_SIZE: Final[int] = 256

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


@functools.cache
def _anchors() -> np.ndarray:
    """:func:`ssd_anchors`, made once (read-only)."""
    a = ssd_anchors()
    a.flags.writeable = False
    return a


#: One lock per interpreter (keyed by its ``id``): an interpreter runs one input at a time,
#: and the cached ones are shared by every :class:`BlazePose` of the process.
_LOCKS: dict[int, threading.Lock] = {}
_LOCKS_GUARD = threading.Lock()


def _lock_of(it: Any) -> threading.Lock:
    with _LOCKS_GUARD:
        return _LOCKS.setdefault(id(it), threading.Lock())


class BlazePose:
    """MediaPipe's BlazePose detector and landmark model on one picture at a time.

    Parameters
    ----------
    threads : int, optional
        CPU threads LiteRT may use per model run. Default: one for the detector passes that
        run side by side, :attr:`workers` for a model that runs alone (the landmark pass, a
        pass left over when the passes do not divide among the workers). The threads do not
        change the models' answers (XNNPACK splits each layer's outputs among them).
    refine : bool
        Refine the landmarks with the heatmap (as MediaPipe does); false only to measure
        what the step brings.
    workers : int, optional
        How many detector passes (:meth:`detect_many`) may run at the same time, each in
        its own thread on its own copy of the detector (LiteRT releases the GIL while a
        model runs). Default: one per core this process may use, at most 3.

    Raises
    ------
    ModelFileError
        If a model file is missing or corrupt, or LiteRT is missing.
    """

    def __init__(
        self, threads: int | None = None, *, refine: bool = True, workers: int | None = None
    ) -> None:
        self.workers = (
            min(3, model_files.available_cores()) if workers is None else max(1, int(workers))
        )
        #: LiteRT threads of a model that runs alone, and of passes side by side.
        # Not gated on the load average, which says little of the next 100 ms: on this
        # 2-core machine under other jobs, two threads cost ~4 % more CPU while the other
        # core is busy and halve a model's time when it is free (docs/detection.md).
        self._alone = self.workers if threads is None else max(1, int(threads))
        self._side = 1 if threads is None else max(1, int(threads))
        self._det = model_files.interpreter(model_files.DETECTOR, self._alone)
        self._dets: list[Any] = []
        self._lmk = model_files.interpreter(model_files.LANDMARKER, self._alone)
        self._anchors = _anchors()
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

    def _detector(self, copy: int | None) -> Any:
        """The detector that runs alone (``copy`` None), or side-by-side copy ``copy``."""
        if copy is None:
            return self._det
        while len(self._dets) <= copy:
            self._dets.append(
                model_files.interpreter(
                    model_files.DETECTOR, self._side, None, copy=len(self._dets)
                )
            )
        return self._dets[copy]

    def detect_people(self, rgb: np.ndarray, *, copy: int | None = None) -> list[PersonBox]:
        """Every person the detector finds on ``rgb``, best score first.

        Parameters
        ----------
        rgb : (H, W, 3) uint8 array
        copy : int, optional
            Run it on side-by-side copy ``copy`` of the detector (threads running at the same
            time use different copies; each copy runs one input at a time); default the
            detector that runs alone.
        """
        h, w = rgb.shape[:2]
        roi = full_picture_roi(w, h)
        x = crop(rgb, roi, DETECTOR_SIZE, replicate=False, value_range=(-1.0, 1.0))
        it = self._detector(copy)
        with _lock_of(it):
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

    def detect_many(self, pictures: Sequence[np.ndarray]) -> list[list[PersonBox]]:
        """:meth:`detect_people` of each picture, in order; up to :attr:`workers` of them
        at the same time (the answers are those of running them one after the other).

        The passes that divide evenly among the workers run side by side, one thread each;
        the ones left over (the third of three on two cores) run after them, alone, on all
        the workers' cores (LiteRT's own threads), so that no core waits for another.

        Parameters
        ----------
        pictures : sequence of (H, W, 3) uint8 arrays
        """
        n = min(self.workers, len(pictures))
        if n <= 1:
            return [self.detect_people(p) for p in pictures]
        side = len(pictures) // n * n
        for k in range(n):
            self._detector(k)  # made here, not in the threads: the cache is not theirs
        out: list[list[PersonBox] | None] = [None] * len(pictures)
        errors: list[BaseException] = []

        def run(k: int) -> None:
            try:
                for i in range(k, side, n):
                    out[i] = self.detect_people(pictures[i], copy=k)
            except BaseException as exc:  # re-raised in the caller's thread
                errors.append(exc)

        helpers = [
            threading.Thread(target=run, args=(k,), name=f"charanim-detect-{k}", daemon=True)
            for k in range(1, n)
        ]
        for t in helpers:
            t.start()
        run(0)
        for t in helpers:
            t.join()
        if errors:
            raise errors[0]
        for i in range(side, len(pictures)):
            out[i] = self.detect_people(pictures[i])
        return [people for people in out if people is not None]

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
        with _lock_of(it):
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
        mask = _mask_to_picture(_sigmoid(seg), roi, w, h)
        return PoseLandmarks(
            points=xy[:33],
            z=raw[:33, 2].astype(np.float64) / LANDMARK_SIZE * roi.width,
            visibility=_sigmoid(raw[:33, 3]),
            presence=_sigmoid(raw[:33, 4]),
            auxiliary=xy[33:35],
            pose_presence=flag,
            mask=mask,
            roi=roi,
        )


def _mask_to_picture(seg: np.ndarray, roi: RotatedRect, width: int, height: int) -> np.ndarray:
    """The landmark model's (256, 256) mask warped back onto the picture (zero outside the
    ROI), as ``WarpAffineCalculator`` does; only the ROI's bounding box is resampled.

    Parameters
    ----------
    seg : (256, 256) float32 array
        The mask in the crop, [0, 1].

    Returns
    -------
    (height, width) float32 array
        [0, 1]: bilinear weights of values in [0, 1] with a zero border stay in [0, 1].
    """
    x0, y0, x1, y1 = roi.bounds()
    # One pixel more on each side: bilinear sampling reaches half a pixel past the corners.
    c0, r0 = max(0, math.floor(x0) - 1), max(0, math.floor(y0) - 1)
    c1, r1 = min(width, math.ceil(x1) + 2), min(height, math.ceil(y1) + 2)
    out = np.zeros((height, width), dtype=F32)
    if c1 <= c0 or r1 <= r0:
        return out
    m = roi_affine(roi, LANDMARK_SIZE)
    m[:, 2] -= (c0, r0)  # crop pixels -> pixels of the box
    out[r0:r1, c0:c1] = cv2.warpAffine(
        seg,
        m,
        (c1 - c0, r1 - r0),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    return out


__all__ = [
    "ANCHOR_OPTIONS",
    "COORD_SCALE",
    "DETECTOR_SIZE",
    "HEATMAP_KERNEL",
    "HEATMAP_MIN_CONFIDENCE",
    "LANDMARK_NAMES",
    "LANDMARK_SIZE",
    "MIN_SCORE",
    "NMS_IOU",
    "NUM_COORDS",
    "NUM_KEYPOINTS",
    "NUM_LANDMARKS",
    "ROI_SCALE",
    "SCORE_CLIP",
    "BlazePose",
    "PersonBox",
    "PoseLandmarks",
    "RotatedRect",
    "box_iou",
    "crop",
    "decode_detections",
    "detection_roi",
    "full_picture_roi",
    "letterbox_padding",
    "normalize_radians",
    "refine_from_heatmap",
    "remove_letterbox",
    "roi_affine",
    "ssd_anchors",
    "weighted_nms",
]
