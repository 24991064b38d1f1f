"""Bad inputs to matting, completion and cut_layers raise charanim errors naming the input."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.completion import complete
from charanim.errors import ImageError, InputError
from charanim.matting import estimate_foreground, poisson_matte, trimap_from_mask
from charanim.textures import character_matte, cut_layers

PIC = np.zeros((20, 30, 4), np.uint8)
MASK = np.zeros((20, 30), bool)
MASK[5:15, 10:20] = True
TRI = trimap_from_mask(MASK, 2)


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (
            np.zeros((20, 30, 3), np.float32),
            r"image must be a uint8 array of shape \(H, W, 3\|4\), got float32",
        ),
        (
            np.zeros((20, 30), np.uint8),
            r"image must have shape \(H, W, 3\|4\) with H, W > 0, got \(20, 30\)",
        ),
        (np.zeros((20, 30, 2), np.uint8), r"got \(20, 30, 2\)"),
        (np.zeros((0, 30, 3), np.uint8), r"with H, W > 0, got \(0, 30, 3\)"),
    ],
)
def test_bad_images(image: np.ndarray, match: str) -> None:
    with pytest.raises(ImageError, match=match):
        poisson_matte(image, TRI)
    with pytest.raises(ImageError, match=match):
        complete(image, MASK)
    with pytest.raises(ImageError, match=match):
        estimate_foreground(image, MASK)
    with pytest.raises(ImageError, match=match.replace("image", "picture")):
        cut_layers(image, [MASK], MASK)


def test_trimap_errors() -> None:
    with pytest.raises(
        InputError, match=r"mask must be an \(H, W\) array, got shape \(20, 30, 4\)"
    ):
        trimap_from_mask(PIC, 2)
    with pytest.raises(InputError, match=r"mask is empty \(no pixel above 0.5\)"):
        trimap_from_mask(np.zeros((20, 30)), 2)
    with pytest.raises(InputError, match=r"mask must hold values in \[0, 1\]"):
        trimap_from_mask(MASK * 2.0, 2)
    with pytest.raises(InputError, match="mask holds NaN or infinite values"):
        trimap_from_mask(np.full((20, 30), np.nan), 2)
    for bad in (0, -1, True, "3", float("inf")):
        with pytest.raises(InputError, match="band_px must be a positive number of pixels"):
            trimap_from_mask(MASK, bad)  # type: ignore[arg-type]


def test_poisson_matte_errors() -> None:
    with pytest.raises(InputError, match=r"trimap must have the picture's shape \(20, 30\)"):
        poisson_matte(PIC, TRI[:10])
    with pytest.raises(InputError, match=r"trimap must be an \(H, W\) array"):
        poisson_matte(PIC, TRI[None])
    with pytest.raises(InputError, match=r"trimap must be uint8 \(0, 128, 255\), got int64"):
        poisson_matte(PIC, TRI.astype(np.int64))
    with pytest.raises(InputError, match=r"trimap must hold only 0 \(background\), 128"):
        poisson_matte(PIC, np.where(MASK, 200, 0).astype(np.uint8))
    with pytest.raises(InputError, match=r"trimap has no definite foreground \(255\) pixel"):
        poisson_matte(PIC, np.where(MASK, 128, 0).astype(np.uint8))
    with pytest.raises(InputError, match=r"trimap has no definite background \(0\) pixel"):
        poisson_matte(PIC, np.where(MASK, 255, 128).astype(np.uint8))
    with pytest.raises(InputError, match="iterations must be a positive int, got 0"):
        poisson_matte(PIC, TRI, iterations=0)
    with pytest.raises(InputError, match="guide is 10x20 pixels but the picture is 30x20"):
        poisson_matte(PIC, TRI, guide=np.zeros((20, 10)))


def test_estimate_foreground_errors() -> None:
    with pytest.raises(InputError, match="alpha is 30x10 pixels but the picture is 30x20"):
        estimate_foreground(PIC, MASK[:10])
    with pytest.raises(
        InputError, match=r"alpha has no definite foreground pixel \(alpha >= 0.98\)"
    ):
        estimate_foreground(PIC, np.full((20, 30), 0.5))
    with pytest.raises(InputError, match="background is 15x20 pixels but the picture is 30x20"):
        estimate_foreground(PIC, MASK, np.zeros((20, 15, 3), np.uint8))
    with pytest.raises(ImageError, match="background must be a uint8 array"):
        estimate_foreground(PIC, MASK, np.zeros((20, 30, 3)))
    with pytest.raises(InputError, match="sigma must be a positive number of pixels, got 0"):
        estimate_foreground(PIC, MASK, sigma=0)


def test_complete_errors() -> None:
    with pytest.raises(InputError, match="hole is 30x10 pixels but the picture is 30x20"):
        complete(PIC, MASK[:10])
    with pytest.raises(InputError, match="unknown completion method 'magic'; known: auto, "):
        complete(PIC, MASK, method="magic")
    with pytest.raises(InputError, match="dilate_px must be a non-negative int, got -1"):
        complete(PIC, MASK, dilate_px=-1)
    with pytest.raises(InputError, match="hole covers the whole picture: there is nothing"):
        complete(PIC, np.ones((20, 30), bool))
    with pytest.raises(InputError, match="hole covers the whole picture"):
        complete(PIC, MASK, dilate_px=40)  # grown over everything


def test_cut_layers_errors() -> None:
    with pytest.raises(InputError, match="layer_coverage is empty: give at least one layer"):
        cut_layers(PIC, [], MASK)
    with pytest.raises(InputError, match=r"layer_coverage must be a list of \(H, W\) masks"):
        cut_layers(PIC, MASK, MASK)
    with pytest.raises(
        InputError, match="layer_coverage\\[1\\] is 30x10 pixels but the picture is 30x20"
    ):
        cut_layers(PIC, [MASK, MASK[:10]], MASK)
    with pytest.raises(InputError, match=r"layer_coverage\[1\] is empty \(no pixel above 0.5\)"):
        cut_layers(PIC, [MASK, np.zeros_like(MASK)], MASK)
    with pytest.raises(InputError, match=r"silhouette is empty \(no pixel above 0.5\)"):
        cut_layers(PIC, [MASK], np.zeros_like(MASK))
    with pytest.raises(InputError, match="silhouette is 10x20 pixels but the picture is 30x20"):
        cut_layers(PIC, [MASK], MASK[:, :10])
    with pytest.raises(InputError, match="band_px must be a positive number of pixels, got -2"):
        cut_layers(PIC, [MASK], MASK, band_px=-2)
    with pytest.raises(InputError, match="the character covers the whole picture"):
        cut_layers(PIC, [np.ones_like(MASK)], np.ones_like(MASK))
    with pytest.raises(InputError, match="matte must be one of auto, poisson, mask, got 'x'"):
        character_matte(PIC, MASK, matte="x")
