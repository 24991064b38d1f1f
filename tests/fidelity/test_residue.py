"""The figure's residue on the completed background (issue 18): the measure against exact
oracles, and the bundled photos prepared without a mask (GrabCut) leave at most 1 % of the
figure - by a hand-drawn outline - on the background, where a hole grown by the matting
band alone leaves more (the skier's beanie)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from charanim import data
from charanim.errors import InputError
from charanim.fidelity.metrics import background_residue, outline_mask
from charanim.image import read_image
from charanim.joints import read_joints
from charanim.motion import load_motion
from charanim.prepare import complete_joints, layer_coverage
from charanim.shapes.silhouette import GRABCUT_UNCERTAINTY
from charanim.shapes.templates import figure_height
from charanim.textures import cut_layers

OUTLINES = Path(__file__).resolve().parents[1] / "data" / "figure_outlines.json"


def test_outline_mask_takes_the_pixels_whose_centre_is_inside():
    # A 4 x 3 rectangle on pixel corners covers exactly 12 pixels.
    m = outline_mask([[(2, 1), (6, 1), (6, 4), (2, 4)]], (6, 8))
    assert m.sum() == 12 and m[1:4, 2:6].all()
    # The lower-left half of a 10 x 10 square: the 45 centres strictly below the diagonal
    # (the 10 on it are on the outline, outside by the half-open rule).
    t = outline_mask([[(0, 0), (0, 10), (10, 10)]], (10, 10))
    i, j = np.mgrid[0:10, 0:10]
    np.testing.assert_array_equal(t, j < i)
    # Two polygons make their union; the vertex order does not matter.
    u = outline_mask([[(2, 4), (2, 1), (6, 1), (6, 4)], [(0, 0), (3, 0), (3, 2), (0, 2)]], (6, 8))
    assert u.sum() == 12 + 6 - 1  # they share pixel (row 1, column 2)
    with pytest.raises(InputError, match="3 or more"):
        outline_mask([[(0, 0), (1, 1)]], (4, 4))


def test_residue_is_the_share_of_the_figure_left_unchanged():
    rng = np.random.default_rng(0)
    pic = rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    fig = np.zeros((20, 30), bool)
    fig[5:15, 10:20] = True  # 100 pixels
    bg = pic.copy()
    bg[fig] = pic[fig] ^ 1  # every figure pixel completed
    bg[5, 10:17] = pic[5, 10:17]  # 7 left behind
    share, res = background_residue(pic, bg, fig)
    assert share == pytest.approx(0.07, abs=1e-12)
    assert res.sum() == 7 and res[5, 10:17].all()
    assert background_residue(pic, pic, fig)[0] == 1.0
    with pytest.raises(InputError, match="share their size"):
        background_residue(pic, bg[:-1], fig)


@pytest.fixture(scope="module", params=["photo_skier_coco785", "photo_street_man_usgov"])
def fitted(request):
    """A bundled photo's shape fitted without a mask (GrabCut), and its true figure."""
    from charanim.camera import fit_camera
    from charanim.shapes import fit_shape

    name = request.param
    pic = read_image(data.character_picture(name))[..., :3]
    size = (pic.shape[1], pic.shape[0])
    joints = read_joints(data.character_joints(name))
    motion = load_motion(data.motion_path("walk_cmu131_01"))
    fit = fit_camera(joints, motion, size)
    start = np.asarray(motion.positions[fit.start_frame], dtype=np.float64)
    shape = fit_shape(pic, complete_joints(joints, fit.reprojected), fit, start)
    doc = json.loads(OUTLINES.read_text())
    return (
        name,
        pic,
        shape,
        layer_coverage(shape, size),
        outline_mask(doc[name]["polygons"], pic.shape[:2]),
    )


def test_the_completed_background_keeps_no_part_of_the_figure(fitted):
    name, pic, shape, coverage, fig = fitted
    assert shape.silhouette_source == "grabcut"
    unsure = GRABCUT_UNCERTAINTY * figure_height(shape.joints)
    _, bg = cut_layers(pic, coverage, shape.silhouette, uncertainty_px=unsure)
    share, _ = background_residue(pic, bg, fig)
    assert share <= 0.01, f"{name}: {share:.2%} of the figure left on the background"
    if name == "photo_skier_coco785":
        # Grown by the matting band alone, the hole leaves the top of her beanie (~2 %).
        _, tight = cut_layers(pic, coverage, shape.silhouette)
        before, res = background_residue(pic, tight, fig)
        assert before > 0.01 and before > 5 * share
        ys, _ = np.nonzero(res)
        head_y = read_joints(data.character_joints(name)).joints["head"][1]
        assert np.median(ys) < head_y  # above the head joint: the beanie


def test_the_hole_grows_by_the_uncertainty():
    pic = np.full((40, 40, 3), 200, np.uint8)
    pic[12:28, 12:28] = (200, 0, 0)  # the figure, red
    sil = np.zeros((40, 40), bool)
    sil[17:23, 17:23] = True  # a tight silhouette: a 5 px rim of the figure outside it
    fig = pic[..., 1] == 0
    kw = {"band_px": 1.0, "matte": "mask", "method": "telea"}
    _, tight = cut_layers(pic, [sil], sil, **kw)
    _, grown = cut_layers(pic, [sil], sil, uncertainty_px=7.5, **kw)
    assert background_residue(pic, tight, fig)[0] > 0.3  # grown 3 px, 2 px of the rim left
    assert background_residue(pic, grown, fig)[0] == 0.0
    with pytest.raises(InputError, match="uncertainty_px"):
        cut_layers(pic, [sil], sil, uncertainty_px=-1.0, **kw)
