"""The BlazePose pipeline's numpy parts against hand-computed cases (no model needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from charanim.detect.blazepose import (
    RotatedRect,
    crop,
    decode_detections,
    detection_roi,
    letterbox_padding,
    normalize_radians,
    refine_from_heatmap,
    remove_letterbox,
    roi_affine,
    ssd_anchors,
    weighted_nms,
)


def test_anchor_count_and_layout_match_the_model() -> None:
    a = ssd_anchors()
    assert a.shape == (2254, 4)  # the detector's output rows
    # stride 8: 28x28 cells, 2 anchors each (aspect 1 + the interpolated scale)
    np.testing.assert_allclose(a[0], [0.5 / 28, 0.5 / 28, 1, 1], atol=1e-7)
    np.testing.assert_allclose(a[1], a[0])
    np.testing.assert_allclose(a[2], [1.5 / 28, 0.5 / 28, 1, 1], atol=1e-7)
    np.testing.assert_allclose(a[2 * 28], [0.5 / 28, 1.5 / 28, 1, 1], atol=1e-7)
    # stride 16 starts after 28*28*2 = 1568 anchors
    np.testing.assert_allclose(a[1568], [0.5 / 14, 0.5 / 14, 1, 1], atol=1e-7)
    # the three stride-32 layers share one 7x7 grid, 6 anchors per cell
    s32 = 1568 + 14 * 14 * 2
    np.testing.assert_allclose(a[s32 : s32 + 6], np.tile([0.5 / 7, 0.5 / 7, 1, 1], (6, 1)))
    np.testing.assert_allclose(a[s32 + 6], [1.5 / 7, 0.5 / 7, 1, 1], atol=1e-7)
    np.testing.assert_allclose(a[-1], [6.5 / 7, 6.5 / 7, 1, 1], atol=1e-7)


def test_decode_of_a_synthetic_tensor() -> None:
    anchors = np.array([[0.25, 0.5, 1, 1], [0.75, 0.5, 1, 1], [0.5, 0.5, 1, 1]], dtype=np.float32)
    raw = np.zeros((3, 12), dtype=np.float32)
    # x-first: centre offset (+0.1, -0.05), size 0.2 x 0.3, keypoints offsets
    raw[0, :4] = [22.4, -11.2, 44.8, 67.2]
    raw[0, 4:] = [0, 0, 0, 22.4, 11.2, 0, -22.4, -22.4]
    raw[2, :4] = [0, 0, 224, 224]
    logits = np.array([1e6, -1.0, 0.0])  # clipped to 100 -> 1.0; below 0.5; exactly 0.5
    boxes, kps, scores = decode_detections(raw, logits, anchors)
    assert len(boxes) == 2
    np.testing.assert_allclose(scores, [1.0, 0.5], atol=1e-7)
    np.testing.assert_allclose(boxes[0], [0.25, 0.3, 0.45, 0.6], atol=1e-6)
    np.testing.assert_allclose(
        kps[0], [[0.25, 0.5], [0.25, 0.6], [0.3, 0.5], [0.15, 0.4]], atol=1e-6
    )
    np.testing.assert_allclose(boxes[1], [0.0, 0.0, 1.0, 1.0], atol=1e-6)


def test_weighted_nms_merges_overlapping_boxes_by_score() -> None:
    boxes = np.array([[0, 0, 1, 1], [2, 2, 3, 3], [0.1, 0, 1.1, 1]], dtype=np.float64)
    kps = np.array([[[0, 0]], [[5, 5]], [[1, 1]]], dtype=np.float64)
    scores = np.array([0.9, 0.8, 0.6])
    b, k, s = weighted_nms(boxes, kps, scores)
    assert len(b) == 2
    # A and C overlap by IoU 0.9 / 1.1 > 0.3: averaged with weights 0.9 and 0.6
    np.testing.assert_allclose(b[0], [0.04, 0.0, 1.04, 1.0], atol=1e-6)
    np.testing.assert_allclose(k[0], [[0.4, 0.4]], atol=1e-6)
    np.testing.assert_allclose(s, [0.9, 0.8], atol=1e-6)  # the best box's score is kept
    np.testing.assert_allclose(b[1], [2, 2, 3, 3])


def test_weighted_nms_keeps_boxes_below_the_threshold_apart() -> None:
    # IoU of these two is 0.25 / 1.75 = 0.14 < 0.3
    boxes = np.array([[0, 0, 1, 1], [0.5, 0.5, 1.5, 1.5]])
    b, _, s = weighted_nms(boxes, np.zeros((2, 1, 2)), np.array([0.7, 0.9]))
    np.testing.assert_allclose(b, boxes[[1, 0]])
    np.testing.assert_allclose(s, [0.9, 0.7], atol=1e-6)


def test_letterbox_padding_and_its_removal() -> None:
    pad = letterbox_padding(640, 425)
    v = (1 - 425 / 640) / 2
    np.testing.assert_allclose(pad, [0, v, 0, v])
    np.testing.assert_allclose(remove_letterbox(np.array([0.5, v]), pad), [0.5, 0.0])
    np.testing.assert_allclose(remove_letterbox(np.array([1.0, 1 - v]), pad), [1.0, 1.0])
    tall = letterbox_padding(200, 400)
    np.testing.assert_allclose(tall, [0.25, 0, 0.25, 0])
    np.testing.assert_allclose(remove_letterbox(np.array([0.25, 0.3]), tall), [0.0, 0.3])


def test_roi_of_constructed_keypoints() -> None:
    # Hip centre at (100, 200), scale point straight above: no rotation, side 2 * 100 * 1.25.
    up = detection_roi(np.array([[100.0, 200.0], [100.0, 100.0]]))
    assert (up.cx, up.cy, up.width, up.height) == (100.0, 200.0, 250.0, 250.0)
    assert up.rotation == pytest.approx(0.0)
    # Scale point to the right: the body lies along +x, the ROI turns by +90 degrees so that
    # the top of the crop looks towards it.
    right = detection_roi(np.array([[100.0, 200.0], [140.0, 200.0]]))
    assert right.rotation == pytest.approx(math.pi / 2)
    assert right.width == pytest.approx(100.0)
    np.testing.assert_allclose(right.to_picture(np.array([0.5, 0.0])), [150.0, 200.0])
    # ... and downwards (a person upside down): +-180 degrees.
    down = detection_roi(np.array([[0.0, 0.0], [0.0, 10.0]]))
    assert abs(down.rotation) == pytest.approx(math.pi)
    assert normalize_radians(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


def test_roi_maps_and_inverse_agree() -> None:
    roi = RotatedRect(120.0, 80.0, 60.0, 60.0, 0.7)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0.3, 0.8]])
    np.testing.assert_allclose(roi.from_picture(roi.to_picture(uv)), uv, atol=1e-12)
    m = roi_affine(roi, 256)
    px = uv * 256
    np.testing.assert_allclose(
        px @ m[:, :2].T + m[:, 2], roi.to_picture(uv), atol=1e-3
    )  # the crop's pixels and the normalised ROI agree


def test_crop_and_uncrop_round_trip() -> None:
    # A dot at a known picture position lands where the ROI's inverse says in the crop ...
    rgb = np.zeros((300, 400, 3), dtype=np.uint8)
    yy, xx = np.mgrid[0:300, 0:400]
    dot = (260.0, 120.0)
    rgb[(xx - dot[0]) ** 2 + (yy - dot[1]) ** 2 <= 9] = 255
    roi = RotatedRect(230.0, 140.0, 150.0, 150.0, -0.5)
    out = crop(rgb, roi, 256, replicate=True, value_range=(0.0, 1.0))
    assert out.shape == (256, 256, 3) and out.dtype == np.float32
    w = out[..., 0]
    found = np.array([(w * np.arange(256)).sum() / w.sum(), (w.T * np.arange(256)).sum() / w.sum()])
    expected = roi.from_picture(np.array(dot)) * 256
    np.testing.assert_allclose(found, expected, atol=0.75)  # within a pixel of the crop
    # ... and the crop's centroid, mapped back, is the dot.
    np.testing.assert_allclose(roi.to_picture(found / 256), dot, atol=0.5)
    # The value range: 255 -> 1, 0 -> -1 for the detector's input.
    det = crop(rgb, roi, 224, replicate=False, value_range=(-1.0, 1.0))
    assert det.min() == pytest.approx(-1.0) and det.max() == pytest.approx(1.0)


def test_heatmap_refinement() -> None:
    hm = np.full((64, 64, 3), -20.0, dtype=np.float32)  # sigmoid ~ 0 everywhere
    hm[20, 10, 0] = hm[20, 12, 0] = 5.0  # two equal peaks around (11, 20)
    hm[40, 40, 1] = -1.0  # a weak peak (sigmoid 0.27 < 0.5): no refinement
    lm = np.array([[11.5 / 64, 21.2 / 64], [40.2 / 64, 40.2 / 64], [1.2, 0.5]])
    out = refine_from_heatmap(lm, hm)
    np.testing.assert_allclose(out[0], [11 / 64, 20 / 64], atol=1e-6)  # no half-cell offset
    np.testing.assert_allclose(out[1:], lm[1:])  # weak, and outside the heatmap: kept
    # The kernel reaches 3 cells each way: a peak 4 cells off is not seen.
    far = np.full((64, 64, 1), -20.0, dtype=np.float32)
    far[20, 14, 0] = 5.0
    assert refine_from_heatmap(np.array([[10.5 / 64, 20.5 / 64]]), far)[0, 0] == pytest.approx(
        10.5 / 64
    )
    # At the heatmap's edge the window is cut (zero border), not wrapped.
    edge = np.full((64, 64, 1), -20.0, dtype=np.float32)
    edge[0, 63, 0] = 5.0
    edge[0, 0, 0] = 5.0  # would be reached if indices wrapped around
    np.testing.assert_allclose(
        refine_from_heatmap(np.array([[63.5 / 64, 0.5 / 64]]), edge)[0], [63 / 64, 0.0], atol=1e-6
    )


def test_weighted_nms_of_nothing() -> None:
    b, k, s = weighted_nms(np.zeros((0, 4)), np.zeros((0, 4, 2)), np.zeros(0))
    assert b.shape == (0, 4) and k.shape == (0, 4, 2) and s.shape == (0,)
