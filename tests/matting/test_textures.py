"""cut_layers: depth peeling, per-layer mattes and completion, the background (paper §6)."""

from __future__ import annotations

import numpy as np
import pytest
from matting_scenes import MAGENTA, blob, two_layers

from charanim import data
from charanim.image import read_image, read_mask
from charanim.matting import TRIMAP_UNKNOWN, trimap_from_mask
from charanim.textures import character_matte, cut_layers, default_band_px


def _dist(img: np.ndarray, colour: np.ndarray) -> np.ndarray:
    return np.linalg.norm(img[..., :3].astype(np.float64) - np.asarray(colour) * 255, axis=-1)


@pytest.fixture(scope="module")
def cut() -> tuple:
    s = two_layers()
    textures, background = cut_layers(s.picture, s.coverage, s.alpha > 0.5, band_px=4)
    return s, textures, background


def test_shapes_and_types(cut: tuple) -> None:
    s, textures, background = cut
    assert len(textures) == 2
    for t in (*textures, background):
        assert t.shape == s.picture.shape and t.dtype == np.uint8
    assert (background[..., 3] == 255).all()


def test_hidden_part_of_the_back_layer_has_the_back_layers_colour(cut: tuple) -> None:
    """Where the front disc hides the rectangle, the rectangle's texture is yellow (measured
    within 19 of it in RGB), nowhere near the disc's magenta, and opaque."""
    s, textures, _ = cut
    hidden = s.coverage[0] & s.coverage[1]
    back = textures[1][hidden]
    assert (back[:, 3] == 255).all()
    assert _dist(back, s.back).max() < 40
    assert _dist(back, s.front).min() > 200


def test_background_has_no_character_colour(cut: tuple) -> None:
    s, _, background = cut
    assert _dist(background, s.front).min() > 190
    assert _dist(background, s.back).min() > 150


def test_alpha_follows_the_coverage(cut: tuple) -> None:
    """Measured mean |alpha - coverage|: 0.004 (front), 0.006 (back); soft only on the
    silhouette."""
    s, textures, _ = cut
    for tex, cov in zip(textures, s.coverage, strict=True):
        assert np.abs(tex[..., 3] / 255 - cov).mean() < 0.02
    # The front disc's alpha inside the rectangle is a hard edge (no matte there).
    inner = s.coverage[1] & ~s.coverage[0]
    assert (textures[0][..., 3][inner & (s.alpha >= 1)] == 0).all()


def test_layers_over_the_background_give_the_picture_back(cut: tuple) -> None:
    """Composited back to front over the completed background at rest, the layers
    reproduce the picture (measured mean error ~1 level of 255)."""
    s, textures, background = cut
    out = background[..., :3].astype(np.float64)
    for tex in reversed(textures):
        a = tex[..., 3:4] / 255
        out = a * tex[..., :3] + (1 - a) * out
    err = np.abs(out - s.picture[..., :3])
    assert err.mean() < 3
    assert np.percentile(err, 99) < 40


def test_layer_textures_extend_colour_past_their_edge(cut: tuple) -> None:
    """Just outside a layer (alpha 0) the colour is the layer's, not black, so bilinear
    sampling at the edge does not darken it."""
    s, textures, _ = cut
    yy, xx = np.mgrid[: s.alpha.shape[0], : s.alpha.shape[1]]
    ring = (np.hypot(yy - 60, xx - 70) > 27) & (np.hypot(yy - 60, xx - 70) < 29)
    assert _dist(textures[0][ring], MAGENTA).max() < 60


def test_character_matte_rule() -> None:
    s = blob(ramp=6.0)
    hard = s.alpha > 0.5
    # 1. An informative picture alpha wins.
    pic = s.picture.copy()
    pic[..., 3] = np.rint(s.alpha * 255).astype(np.uint8)
    assert np.array_equal(character_matte(pic, hard), pic[..., 3] / np.float32(255))
    # 2. A soft silhouette is the matte.
    assert np.array_equal(character_matte(s.picture, s.alpha), s.alpha)
    # 3. A hard one is Poisson-matted in the band, and better than itself.
    est = character_matte(s.picture, hard, band_px=8)
    unknown = trimap_from_mask(hard, 8) == TRIMAP_UNKNOWN
    assert np.abs(est - s.alpha)[unknown].mean() < np.abs(hard - s.alpha)[unknown].mean() / 4


def test_default_band() -> None:
    assert default_band_px(100, 120) == 2
    assert default_band_px(602, 508) == 3
    assert default_band_px(1000, 2000) == 10


def test_one_layer_drawing_from_its_mask() -> None:
    """An Animated Drawings character (opaque texture, hard mask): one layer covering the
    mask; the background is the paper with no drawing left."""
    name = "ad_char2"
    pic = read_image(data.character_picture(name))
    mask = read_mask(data.character_dir(name) / "mask.png")
    textures, background = cut_layers(pic, [mask], mask, band_px=3)
    alpha = textures[0][..., 3] / 255
    # Poisson matting softens the edge within the band (the strokes' blur), not beyond.
    tri = trimap_from_mask(mask, 3)
    assert (alpha[tri == 255] == 1).all()
    assert (alpha[tri == 0] == 0).all()
    assert alpha[mask > 0.5].mean() > 0.8  # measured 0.86: the limbs are thin, the band 3 px
    assert alpha[mask < 0.5].mean() < 0.02
    # matte="mask" takes the mask as it is.
    as_mask, _ = cut_layers(pic, [mask], mask, matte="mask")
    assert np.array_equal(as_mask[0][..., 3] > 0, mask > 0.5)
    # The drawing's dark strokes are gone from the background.
    dark = background[..., :3].max(axis=2) < 60
    assert dark[mask > 0.5].mean() < 0.01


def test_rendered_at_rest_the_layers_give_the_picture_back(cut: tuple) -> None:
    """The same check through charanim's renderer (CPU rasteriser): each layer a quad over
    the picture with uv = position, drawn back to front over the completed background
    (measured mean error ~1 level of 255)."""
    from charanim.render import Renderer

    s, textures, background = cut
    h, w = s.alpha.shape
    quad = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
    tris = np.array([[0, 1, 2], [0, 2, 3]])  # positive signed area, as Character's
    r = Renderer(w, h, list(reversed(textures)), background=background, backend="cpu")
    frame = r.render([(quad, quad, tris, None)] * len(textures))
    err = np.abs(frame[..., :3].astype(float) - s.picture[..., :3])
    assert err.mean() < 3
    assert np.percentile(err, 99) < 40
