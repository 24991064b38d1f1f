"""Background seen through the figure (a hand on the hip, the waist beside it): the mask's
hole is filled for the fit but stays background in the textures, so the body's completion
under a limb layer does not spread the background's colour (issue 18: the pale panel the
zombie walk's front picture showed beside the trunk once the arm rose)."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.data import motion_path
from charanim.fidelity.runner import Case, load_clip
from charanim.fidelity.scene import View, make_scene
from charanim.shapes.silhouette import SEE_THROUGH_SHARE, clean_silhouette, see_through


def test_see_through_keeps_the_large_holes_only():
    yy, xx = np.mgrid[:200, :200]
    disc = (yy - 100) ** 2 + (xx - 100) ** 2 < 80**2
    mask = disc.copy()
    mask[60:80, 60:80] = False  # a hole of 400 px: background seen through
    mask[120, 120] = False  # one pixel: the mask's noise
    seeds = np.zeros_like(mask)
    seeds[100, 40:160] = True
    filled = clean_silhouette(mask, seeds)
    assert filled[70, 70] and filled[120, 120]  # both filled for the fit
    height = 160.0
    assert (SEE_THROUGH_SHARE * height) ** 2 < 400
    holes = see_through(mask, filled, height)
    assert holes.sum() == 400 and holes[60:80, 60:80].all() and not holes[120, 120]
    assert not see_through(disc, clean_silhouette(disc, seeds), height).any()


@pytest.fixture(scope="module")
def zombie_front():
    """The zombie walk's front picture: the left forearm hangs beside the hip, a gap of
    background between them enclosed where the hand comes close."""
    case = Case(str(motion_path("zombie_walk_fair")), View(yaw_deg=0.0))
    motion = load_clip(case.clip)
    scene = make_scene(motion, case.frames(motion), case.view)
    return scene


def _pale(rgb: np.ndarray) -> np.ndarray:
    """The scene's background colours (light grey-green; no body part is that light)."""
    rgb = rgb.astype(np.int64)
    return (rgb.min(axis=-1) > 165) & (np.ptp(rgb, axis=-1) < 30)


def test_the_hole_beside_the_hip_stays_background(zombie_front):
    from charanim.joints import Joints2D
    from charanim.prepare import prepare_character
    from charanim.skeleton import JOINTS

    scene = zombie_front
    w, h = scene.view.size
    joints = Joints2D(
        w, h, {n: (float(x), float(y)) for n, (x, y) in zip(JOINTS, scene.joints, strict=True)}
    )
    seeds_filled = clean_silhouette(scene.mask, scene.mask)
    hole = seeds_filled & ~scene.mask
    assert hole.sum() >= 20  # the picture has the gap this test is about
    assert _pale(scene.picture[..., :3])[hole].mean() > 0.9
    char = prepare_character(
        scene.picture, joints, motion_path("zombie_walk_fair"), mask=scene.mask, progress=False
    )
    assert len(char.layer_names) > 1
    for name, tex in zip(char.layer_names, char.textures, strict=True):
        # No layer draws the background seen through the gap ...
        # (only its rim is soft, the picture being antialiased; filled, all of it was opaque).
        assert (tex[..., 3][hole] > 127).mean() < 0.05, name
        # ... and no layer's completion under a limb carries its colour: before, the body's
        # hidden part beside the trunk took it.
        pale = _pale(tex[..., :3]) & (tex[..., 3] > 127)
        assert pale.sum() < 40, (name, int(pale.sum()))
