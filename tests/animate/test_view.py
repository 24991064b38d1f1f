"""The output's view (charanim.animate.view): the window that shows the whole figure, against
hand-computed cases, and on a bundled drawing whose dance kicks out of its tight picture."""

from __future__ import annotations

import numpy as np
import pytest

import charanim
from charanim.animate.view import (
    FIT_MARGIN,
    FIT_TOLERANCE,
    MIN_FIT_SCALE,
    bone_reach,
    character_reach,
    figure_boxes,
    fit_view,
)
from charanim.errors import InputError
from charanim.skeleton import BONES, INDEX, JOINTS


def _apply(V: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ V[:, :2].T + V[:, 2]


def test_fit_view_is_none_while_the_figure_stays_inside():
    inside = np.array([[10.0, 10.0, 300.0, 390.0], [0.0, -0.5 + 1.0, 319.0, 399.0]])
    assert fit_view(inside, (320, 400)) is None
    # Past the top by less than the tolerance: still the picture's frame.
    near = np.array([[10.0, -0.5 - 0.9 * FIT_TOLERANCE * 400, 300.0, 390.0]])
    assert fit_view(near, (320, 400)) is None


def test_fit_view_holds_every_box_with_the_margin_and_keeps_the_aspect():
    w, h = 320, 400
    boxes = np.array([[40.0, -80.5, 280.0, 390.0], [-30.5, 100.0, 200.0, 380.0]])
    V = fit_view(boxes, (w, h))
    assert V is not None
    s = V[0, 0]
    assert V[1, 1] == s and V[0, 1] == V[1, 0] == 0 and MIN_FIT_SCALE <= s < 1
    # The union of the boxes and the picture: x -30.5 .. 319.5, y -80.5 .. 399.5, 350 x 480
    # (aspect 0.8 needs 384 wide): s = 320 (1 - 2 margin) / 384.
    np.testing.assert_allclose(s, w * (1 - 2 * FIT_MARGIN) / 384.0, rtol=1e-12)
    corners = np.array([[-30.5, -80.5], [319.5, 399.5]])
    lo, hi = _apply(V, corners)
    # The height decides: the margin above and below is FIT_MARGIN of the output's height,
    # and more is left at the sides.
    np.testing.assert_allclose([lo[1] + 0.5, h - 0.5 - hi[1]], FIT_MARGIN * h, rtol=1e-9)
    assert lo[0] + 0.5 > FIT_MARGIN * w and w - 0.5 - hi[0] > FIT_MARGIN * w
    # Centred on the union: equal room left and right, and above and below.
    np.testing.assert_allclose(lo + 0.5, (w - 0.5, h - 0.5) - hi, atol=1e-9)


def test_fit_view_keeps_a_cut_figure_and_stops_at_the_smallest_zoom():
    boxes = np.array([[0.0, -300.0, 319.0, 399.0]])
    assert fit_view(boxes, (320, 400), cut=True) is None
    far = np.array([[-5000.0, -5000.0, 5000.0, 5000.0], [np.nan] * 4])
    V = fit_view(far, (320, 400))
    assert V is not None and V[0, 0] == MIN_FIT_SCALE


def test_bone_reach_and_boxes_against_hand_computed_distances():
    joints = np.zeros((len(JOINTS), 2))
    joints[INDEX["neck"]] = (100.0, 100.0)
    joints[INDEX["head"]] = (100.0, 50.0)
    head = BONES.index(("neck", "head"))
    weights = np.zeros((4, len(BONES)))
    weights[:, head] = 1.0
    # 30 px right of the bone's middle, 20 px above its end, 40 px left (not opaque).
    vertices = np.array([[130.0, 75.0], [100.0, 30.0], [60.0, 75.0], [100.0, 100.0]])
    opaque = np.array([True, True, False, True])
    reach = bone_reach(vertices, opaque, weights, joints)
    np.testing.assert_allclose(reach[head], 30.0)
    assert np.count_nonzero(reach) == 1
    box = figure_boxes(joints[None], reach, slack=[0.0, 10.0, 0.0, 0.0])[0]
    # Every other bone has zero reach and joins joints at the origin.
    np.testing.assert_allclose(box, [0.0, 0.0 + 10.0, 130.0, 130.0])
    with pytest.raises(InputError, match="must agree"):
        bone_reach(vertices, opaque[:2], weights, joints)


@pytest.fixture(scope="module")
def dancer():
    """The bundled ad_char2 drawing, prepared as ``charanim animate`` would for the dance
    (a Rokoko capture: the third naming convention), whose kicks leave the tight picture."""
    return charanim.prepare("ad_char2", motion="dance_rokoko_jesse", progress=False)


def _border_pixels(frame: np.ndarray) -> int:
    a = frame[..., 3] >= 128
    return int(a[0].sum() + a[-1].sum() + a[:, 0].sum() + a[:, -1].sum())


def test_a_dance_that_kicks_out_of_a_tight_drawing_is_shown_whole(dancer):
    """With the picture's frame the kicks and the hair leave the picture in most sampled
    frames (more of the figure on the border than in frame 0); by default the view zooms
    out once, says so, and no sampled frame has the figure on its border."""
    kw = dict(frames="0:600:50", transparent=True, backend="cpu")
    plain = dancer.animate("dance_rokoko_jesse", framing="picture", **kw)
    edge = [_border_pixels(f) for f in plain]
    assert sum(e > edge[0] + 3 for e in edge) >= 6, edge
    fitted = dancer.animate("dance_rokoko_jesse", **kw)
    assert fitted.view is not None and 0.6 < fitted.view[0, 0] < 0.95
    assert any("zooms out" in n and "--framing picture" in n for n in fitted.notes)
    frames = list(fitted)
    assert all(_border_pixels(f) == 0 for f in frames)
    # The figure is the picture-framed one seen through the window: same pixels, scaled.
    area = np.array([(f[..., 3] >= 128).sum() for f in frames], dtype=float)
    inside = [k for k, e in enumerate(edge) if e == 0]
    plain_area = np.array([(f[..., 3] >= 128).sum() for f in list(plain)], dtype=float)
    ratio = area[inside] / plain_area[inside]
    np.testing.assert_allclose(ratio, fitted.view[0, 0] ** 2, rtol=0.06)
    with_bg = dancer.animate("dance_rokoko_jesse", frames="0:600:300", backend="cpu")
    first = next(iter(with_bg))
    assert first.shape == (dancer.height, dancer.width, 4) and (first[..., 3] == 255).all()


def test_a_clip_that_stays_in_the_picture_is_drawn_in_its_frame():
    """The skier's wave stays inside her photo: no window, the frames are the picture
    framing's, byte for byte."""
    skier = charanim.prepare("photo_skier_coco785", motion="wave_hello_fair", progress=False)
    kw = dict(frames="0:200:100", backend="cpu")
    default = skier.animate("wave_hello_fair", **kw)
    assert default.view is None and not any("zooms out" in n for n in default.notes)
    plain = skier.animate("wave_hello_fair", framing="picture", **kw)
    for a, b in zip(default, plain, strict=True):
        np.testing.assert_array_equal(a, b)
    reach, slack, opaque, cut = character_reach(skier)
    assert not cut and reach.shape == (len(BONES),) and (slack >= 0).all() and opaque.any()
    with pytest.raises(InputError, match="framing must be one of fit, picture"):
        skier.animate("wave_hello_fair", framing="zoom")
