"""Image completion: no hole left, no trace of the removed character, plausible colours."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from matting_scenes import MAGENTA, blob, border_blob

from charanim import data
from charanim.completion import complete, completion_methods, register_completion
from charanim.errors import InputError, NumericalError
from charanim.image import read_image


def _distance_to(img: np.ndarray, colour: np.ndarray) -> np.ndarray:
    return np.linalg.norm(img[..., :3].astype(np.float64) - colour * 255, axis=2)


def _ring(mask: np.ndarray, width: int) -> np.ndarray:
    k = 2 * width + 1
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    return grown & ~mask


def _check_removed(scene_picture: np.ndarray, alpha: np.ndarray, out: np.ndarray) -> None:
    hole = alpha > 0.5
    # No hole left: every pixel of the character changed.
    assert (np.abs(out.astype(int) - scene_picture.astype(int)).sum(axis=2)[hole] > 0).all()
    # No trace of the character's magenta anywhere, its soft rim (alpha > 0) included:
    # the background is >= 200 from magenta; a pixel 10 % magenta would be ~180.
    assert _distance_to(out, MAGENTA).min() > 190
    assert _distance_to(out, MAGENTA)[alpha > 0].min() > 190
    # The filled region's mean colour is that of the background around it.
    ring = _ring(alpha > 0, 6)
    fill_mean = out[hole, :3].astype(float).mean(axis=0)
    ring_mean = out[ring, :3].astype(float).mean(axis=0)
    assert np.abs(fill_mean - ring_mean).max() < 25


@pytest.mark.parametrize("method", ["auto", "telea", "ns", "multiscale", "fsr_fast"])
def test_completion_of_a_magenta_blob_leaves_no_hole_and_no_magenta(method: str) -> None:
    s = blob(ramp=3.0, magenta=True)
    out = complete(s.picture, s.alpha > 0.5, method=method)  # the dilation takes the rim
    assert out.shape == s.picture.shape and out.dtype == np.uint8
    _check_removed(s.picture, s.alpha, out)
    # Outside the dilated hole nothing changed.
    far = ~(cv2.dilate((s.alpha > 0.5).astype(np.uint8), np.ones((9, 9), np.uint8)) > 0)
    assert np.array_equal(out[far], s.picture[far])


@pytest.mark.parametrize("method", ["auto", "telea", "multiscale"])
def test_completion_of_a_big_hole_on_the_border(method: str) -> None:
    """A hole covering ~40 % of the picture and touching two borders."""
    s = border_blob()
    hole = s.alpha > 0.5
    assert 0.35 < hole.mean() < 0.5
    out = complete(s.picture, hole, method=method)
    _check_removed(s.picture, s.alpha, out)


def test_completion_without_dilation_keeps_the_rim() -> None:
    s = blob(ramp=3.0, magenta=True)
    out = complete(s.picture, s.alpha > 0.5, method="telea", dilate_px=0)
    keep = ~(s.alpha > 0.5)
    assert np.array_equal(out[keep], s.picture[keep])


def test_completion_of_rgba_completes_alpha_too() -> None:
    s = blob(ramp=3.0, magenta=True)
    pic = s.picture.copy()
    pic[..., 3] = 200
    pic[s.alpha > 0.5, 3] = 0
    out = complete(pic, s.alpha > 0.5)
    assert (out[..., 3] == 200).all()


def test_empty_hole_is_a_copy() -> None:
    s = blob()
    out = complete(s.picture, np.zeros(s.alpha.shape, bool))
    assert np.array_equal(out, s.picture) and out is not s.picture


def test_thin_and_slow_methods_run_on_a_small_picture() -> None:
    s = blob(40, 50, ramp=2.0, magenta=True)
    for method in ("shiftmap", "fsr_best"):
        out = complete(s.picture, s.alpha > 0.5, method=method)
        assert _distance_to(out, MAGENTA).min() > 150


def test_registered_method_is_used_and_listed() -> None:
    calls: list[int] = []

    def grey(rgb: np.ndarray, hole: np.ndarray) -> np.ndarray:
        calls.append(int(hole.sum()))
        out = rgb.copy()
        out[hole] = 77
        return out

    register_completion("test_grey", grey, replace=True)
    assert "test_grey" in completion_methods() and completion_methods()[0] == "auto"
    s = blob()
    out = complete(s.picture, s.alpha > 0.5, method="test_grey", dilate_px=0)
    assert calls == [int((s.alpha > 0.5).sum())]
    assert (out[s.alpha > 0.5, :3] == 77).all()
    with pytest.raises(
        InputError, match=r"'test_grey' is already registered \(pass replace=True\)"
    ):
        register_completion("test_grey", grey)


def test_registry_errors() -> None:
    with pytest.raises(InputError, match="the completion method name 'auto' is reserved"):
        register_completion("auto", lambda rgb, hole: rgb)
    with pytest.raises(InputError, match="a completion method needs a non-empty name"):
        register_completion("", lambda rgb, hole: rgb)
    with pytest.raises(InputError, match="completion method 'x' must be callable, got int"):
        register_completion("x", 3)  # type: ignore[arg-type]
    register_completion("test_bad_shape", lambda rgb, hole: rgb[:1], replace=True)
    s = blob()
    with pytest.raises(NumericalError, match="completion method 'test_bad_shape' returned uint8"):
        complete(s.picture, s.alpha > 0.5, method="test_bad_shape")


def skier_hole(pic: np.ndarray) -> np.ndarray:
    """A rough mask of the skier: ellipses around her joints' bones, grown."""
    doc = json.loads(data.character_joints("photo_skier_coco785").read_text())
    pts = np.array(list(doc["joints"].values()), float)
    hole = np.zeros(pic.shape[:2], np.uint8)
    hull = cv2.convexHull(np.round(pts[:, :2]).astype(np.int32))
    cv2.fillConvexPoly(hole, hull, 1)
    return cv2.dilate(hole, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (81, 81))) > 0


def test_completion_of_a_real_photo() -> None:
    """The skier removed from her photo: no red jacket left, snow-like colours (the same
    picture, before and after, is docs/images/completion_example.png)."""
    pic = read_image(data.character_picture("photo_skier_coco785"))
    hole = skier_hole(pic)
    assert 0.1 < hole.mean() < 0.5
    out = complete(pic, hole)
    rgb = out[..., :3].astype(int)
    red = (rgb[..., 0] > 120) & (rgb[..., 1] < 80) & (rgb[..., 2] < 80)
    before = pic[..., :3].astype(int)
    red_before = (before[..., 0] > 120) & (before[..., 1] < 80) & (before[..., 2] < 80)
    assert red_before[hole].sum() > 2000  # the jacket was there
    assert red[hole].mean() < 0.005
    # Snow around and in the fill: bright and nearly grey.
    assert rgb[hole].mean() > 150
    assert np.abs(rgb[hole].mean(axis=0) - rgb[_ring(hole, 10)].mean(axis=0)).max() < 30


def test_a_hole_at_the_picture_border_is_filled_with_its_surroundings():
    """FSR left a band of green where a hole met the border (ad_char1's hand at the right
    edge: 339 green pixels in the bundled demo's background); the fill there must look like
    the paper around it."""
    from charanim import data
    from charanim.adimport import prepare_ad_character
    from charanim.motion import load_motion

    c = prepare_ad_character(
        data.character_dir("ad_char1"), load_motion(data.motion_path(data.DEFAULT_MOTION))
    )
    bg = np.asarray(c.background)[..., :3].astype(int)
    green = (bg[..., 1] - bg[..., 0] > 40) & (bg[..., 1] - bg[..., 2] > 40)
    assert green.sum() == 0
    edge = bg[:, -6:]  # the right edge, where the hand touched it
    assert np.abs(edge - np.median(bg.reshape(-1, 3), axis=0)).max() < 80
