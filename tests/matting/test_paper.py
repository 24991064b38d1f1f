"""A drawn layer's hidden part is paper, its outline drawn on (issue 18, item 3): the trunk
completed under ad_char1's arms and legs, each in a layer of its own, takes the paper's
colour, not the strokes' ink smeared into it, and the trunk's outline goes on under them."""

from __future__ import annotations

import cv2
import numpy as np

from charanim import data, textures
from charanim.image import read_image
from charanim.motion import load_motion
from charanim.paper import paper_and_ink
from charanim.prepare import prepare_character


def _prepare(**kw):
    return prepare_character(
        data.character_picture("ad_char1"),
        data.character_joints("ad_char1"),
        load_motion(data.motion_path("zombie_walk_fair")),
        mask=data.character_dir("ad_char1") / "mask.png",
        limb_layers="all",
        progress=False,
        **kw,
    )


def _hidden_colours(c):
    """The body texture's pixels under the limb layers: (inner, rim) colour arrays, the rim
    within 12 px of the body's edge (about a stroke's width)."""
    body = c.layer_names.index("body")
    alpha = [np.asarray(t)[..., 3] > 127 for t in c.textures]
    under = alpha[body] & np.any([a for k, a in enumerate(alpha) if k != body], axis=0)
    inside = cv2.distanceTransform(alpha[body].astype(np.uint8), cv2.DIST_L2, 3)
    rgb = np.asarray(c.textures[body])[..., :3].astype(np.float64)
    return rgb[under & (inside > 20)], rgb[under & (inside <= 12)]


def _paper_and_ink_of_the_drawing():
    pic = read_image(data.character_picture("ad_char1"))[..., :3]
    mask = read_image(data.character_dir("ad_char1") / "mask.png")[..., 0] > 127
    ink = paper_and_ink(pic, mask, 594.0)
    assert ink is not None  # the drawing reads as paper and ink
    return np.median(pic[ink.paper], axis=0), ink


def _shares(c, paper, ink):
    """The share of the inner hidden pixels near the paper's colour, of the rim's near the
    ink's."""
    inner, rim = _hidden_colours(c)
    assert len(inner) > 5000 and len(rim) > 3000
    near_paper = np.linalg.norm(inner - paper, axis=1) <= 40
    near_ink = np.linalg.norm(rim - ink.colour.astype(np.float64), axis=1) <= 60
    return near_paper.mean(), near_ink.mean()


def test_the_trunk_under_the_limbs_is_paper_with_its_outline(monkeypatch):
    """Measured: of the trunk's pixels under the limbs, 100 % paper-coloured inside and 75 %
    ink-coloured along the edge (the outline follows the edge smoothed, the rest is paper);
    from every visible pixel, the former completion: 74 % and 61 %, the ink smeared over the
    paper."""
    paper, ink = _paper_and_ink_of_the_drawing()
    c = _prepare()
    assert len(c.layer_names) == 5
    on_paper, on_outline = _shares(c, paper, ink)
    assert on_paper > 0.98 and on_outline > 0.7, (on_paper, on_outline)
    # The oracle can fail: completed from every visible pixel, the ink smears.
    monkeypatch.setattr(textures, "paper_and_ink", lambda *a: None)
    # (A drawing is no picture for the colour ownership either, which this leaves as it was.)
    monkeypatch.setattr(textures, "give_back_by_colour", lambda rgb, owner, *a: owner)
    former_paper, former_outline = _shares(_prepare(), paper, ink)
    assert former_paper < 0.9, former_paper
    assert former_outline < on_outline - 0.1, (former_outline, on_outline)


def _sheet(thickness: int, ink=(60, 40, 110)):
    pic = np.full((200, 160, 3), (200, 196, 190), np.uint8)
    cv2.ellipse(pic, (80, 100), (50, 80), 0, 0, 360, ink, thickness)
    cv2.line(pic, (60, 90), (100, 90), ink, thickness)
    own = np.zeros((200, 160), bool)
    own[15:186, 25:136] = True
    return pic, own


def test_paper_and_ink_needs_thin_dark_strokes():
    pic, own = _sheet(6)
    ink = paper_and_ink(pic, own, 200.0)
    assert ink is not None
    assert ink.paper[100, 80] and not ink.paper[100, 30]  # inside the ellipse; on its stroke
    assert np.abs(ink.colour.astype(int) - (60, 40, 110)).max() <= 2
    assert 4.0 <= ink.width <= 9.0, ink.width  # drawn 6 px wide
    # Wide dark parts (a photo's garment, a label picture's flat part) are no strokes ...
    assert paper_and_ink(*_sheet(40), 200.0) is None
    # ... nor bright ones, nor a layer of one colour.
    assert paper_and_ink(*_sheet(6, ink=(255, 255, 255)), 200.0) is None
    assert paper_and_ink(np.full((50, 50, 3), 128, np.uint8), np.ones((50, 50), bool), 50.0) is None
