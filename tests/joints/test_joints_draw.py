"""draw_joints: it marks the joints and bones and leaves the input alone."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.errors import ImageError, JointsError
from charanim.joints import Joints2D, draw_joints

JOINTS = Joints2D(
    200,
    160,
    {
        "pelvis": (100.0, 100.0),
        "neck": (100.0, 40.0),
        "l_shoulder": (130.0, 45.0),
        "r_shoulder": (70.0, 45.0),
        "l_hip": (120.0, 100.0),
        "r_hip": (80.0, 100.0),
    },
    frozenset({"r_hip"}),
)
LEFT, RIGHT, CENTRE = (255, 0, 0), (0, 0, 255), (0, 255, 0)


def draw(image: np.ndarray, joints: Joints2D = JOINTS, **kw) -> np.ndarray:
    return draw_joints(image, joints, color_left=LEFT, color_right=RIGHT, color_centre=CENTRE, **kw)


def test_draws_joints_in_their_side_colour() -> None:
    image = np.full((160, 200, 3), 128, np.uint8)
    out = draw(image, labels=False)
    assert out.shape == image.shape and out.dtype == np.uint8
    assert (image == 128).all()  # input untouched
    assert out[45, 130].tolist() == list(LEFT)
    assert out[45, 70].tolist() == list(RIGHT)
    assert out[100, 100].tolist() == list(CENTRE)
    # The spine bone (neck -> pelvis, spine missing) is drawn between them.
    r, g, b = out[70, 100].tolist()
    assert g > 200 and r < 40 and b < 40
    # Far from the skeleton nothing changes.
    assert (out[150:, :20] == 128).all() and (out[:20, :20] == 128).all()


def test_inactive_joints_are_hollow() -> None:
    out = draw(np.full((160, 200, 3), 128, np.uint8), labels=False)
    # The active left hip is a filled disc, the inactive right hip a ring.
    assert out[100, 120].tolist() == list(LEFT)
    assert out[100, 80].tolist() != list(RIGHT)
    ring = out[95:106, 75:86].reshape(-1, 3)
    assert (ring == RIGHT).all(axis=1).any()


def test_labels_add_text_and_rgba_keeps_alpha() -> None:
    image = np.zeros((160, 200, 4), np.uint8)
    plain, labelled = draw(image, labels=False), draw(image, labels=True)
    assert (labelled != plain).any(axis=2).sum() > 100
    assert labelled.shape == (160, 200, 4)
    assert labelled[45, 130].tolist() == [*LEFT, 255]
    assert (labelled[150:, :20] == 0).all()


def test_antialiased_edges() -> None:
    out = draw(np.zeros((160, 200, 3), np.uint8), labels=False)
    values = np.unique(out[..., 1])
    assert len(values) > 10  # intermediate shades at the edges, not just on/off


def test_empty_joints() -> None:
    image = np.full((160, 200, 3), 7, np.uint8)
    assert (draw(image, Joints2D(200, 160, {})) == 7).all()


def test_refuses_bad_images_and_sizes() -> None:
    with pytest.raises(ImageError, match=r"draw_joints: image must be a uint8 numpy array"):
        draw(np.zeros((160, 200, 3), np.float32))
    with pytest.raises(ImageError, match=r"draw_joints: image must be \(H, W, 3\) or \(H, W, 4\)"):
        draw(np.zeros((160, 200), np.uint8))
    with pytest.raises(JointsError, match=r"joints are for a 200x160 picture, the image is 100x80"):
        draw(np.zeros((80, 100, 3), np.uint8))
