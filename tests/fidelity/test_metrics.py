"""The benchmark's measures on hand-made masks: IoU, the rigid baseline, the misses."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.camera.model import intrinsics, projection_matrix, rotation
from charanim.fidelity.metrics import coverage, iou, missed_by_group, rigid_baseline
from charanim.skeleton import INDEX


def box(h, w, y0, y1, x0, x1):
    m = np.zeros((h, w), bool)
    m[y0:y1, x0:x1] = True
    return m


def test_iou_of_boxes_and_of_empty_masks():
    a = box(20, 20, 0, 10, 0, 10)
    b = box(20, 20, 5, 15, 0, 10)
    assert iou(a, b) == pytest.approx(50 / 150)
    assert iou(a, a) == 1.0
    empty = np.zeros((20, 20), bool)
    assert iou(empty, empty) == 1.0
    np.testing.assert_allclose(iou(np.stack([a, a]), np.stack([b, a])), [50 / 150, 1.0])


def test_coverage_thresholds_alpha_at_one_half():
    frames = np.zeros((1, 2, 2, 4), np.uint8)
    frames[0, 0, 0, 3] = 128
    frames[0, 0, 1, 3] = 127
    np.testing.assert_array_equal(coverage(frames)[0], [[True, False], [False, False]])


def test_the_baseline_moves_the_mask_by_the_projected_pelvis():
    K = intrinsics(64, 48, 1.0, 40.0)
    R = rotation(0.0, 0.0, 0.0)
    P = projection_matrix(K, R, np.array([0.0, 0.0, 10.0]))
    poses = np.zeros((2, 16, 3))
    step = 10.0 / K[0, 0]  # world units of 1 pixel at the pelvis's depth
    poses[1, INDEX["pelvis"]] = [7 * step, -3 * step, 0.0]  # 7 px right, 3 px down
    mask = box(48, 64, 10, 20, 10, 30)
    out = rigid_baseline(mask, P, poses)
    np.testing.assert_array_equal(out[0], mask)
    np.testing.assert_array_equal(out[1], box(48, 64, 13, 23, 17, 37))


def test_the_misses_and_the_extra_give_back_the_iou():
    rng = np.random.default_rng(3)
    labels = rng.integers(-1, 4, size=(3, 30, 30)).astype(np.int8)
    names = ("head", "l_foot", "chest", "l_hand")
    rendered = rng.random((3, 30, 30)) < 0.6
    shares = missed_by_group(rendered, labels, names)
    m = sum(v for k, v in shares.items() if not k.startswith("extra"))
    np.testing.assert_allclose((1 - m) / (1 + shares["extra"]), iou(rendered, labels >= 0))
    by_part = sum(v for k, v in shares.items() if k.startswith("extra:"))
    np.testing.assert_allclose(by_part, shares["extra"])
    np.testing.assert_array_equal(shares["arms"], 0.0)
    truth = labels >= 0
    feet = (labels == 1) & ~rendered
    np.testing.assert_allclose(shares["feet"], feet.sum(axis=(1, 2)) / truth.sum(axis=(1, 2)))


def test_extra_pixels_go_to_the_nearest_part():
    labels = np.full((1, 10, 30), -1, np.int8)
    labels[0, 2:8, 2:8] = 0  # a head on the left
    labels[0, 2:8, 20:26] = 1  # a foot on the right
    rendered = labels >= 0
    rendered[0, 4, 9:12] = True  # 3 px beside the head
    rendered[0, 4, 16:19] = True  # 3 px beside the foot ...
    rendered[0, 0, 23] = True  # ... and 1 above it
    shares = missed_by_group(rendered, labels, ("head", "l_foot"))
    assert shares["extra:head"][0] == pytest.approx(3 / 72)
    assert shares["extra:feet"][0] == pytest.approx(4 / 72)
    assert shares["extra:arms"][0] == 0.0
