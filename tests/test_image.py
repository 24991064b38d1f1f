"""Picture and mask reading: good files load as RGBA, bad ones raise ImageError by name."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from charanim import data
from charanim.errors import ImageError
from charanim.image import image_size, read_image, read_mask, write_png
from pictures import png_with_header


def test_bundled_pictures_read_as_rgba():
    for name in data.characters():
        path = data.character_picture(name)
        rgba = read_image(path)
        w, h = image_size(path)
        assert rgba.shape == (h, w, 4)
        assert rgba.dtype == np.uint8
        assert rgba.flags.c_contiguous


def test_jpeg_gets_opaque_alpha():
    rgba = read_image(data.character_picture("photo_skier_coco785"))
    assert (rgba[..., 3] == 255).all()


def test_missing_file(tmp_path):
    with pytest.raises(ImageError, match=r"nothere\.png: no such picture file"):
        read_image(tmp_path / "nothere.png")


def test_empty_file(tmp_path):
    p = tmp_path / "empty.png"
    p.write_bytes(b"")
    with pytest.raises(ImageError, match=r"empty\.png: the file is empty"):
        read_image(p)


def test_not_a_picture(tmp_path):
    p = tmp_path / "notes.png"
    p.write_text("this is text, not a picture")
    with pytest.raises(ImageError, match=r"notes\.png: not a picture in a known format"):
        read_image(p)


def test_truncated_picture(tmp_path):
    src = tmp_path / "full.png"
    Image.fromarray(np.random.default_rng(0).integers(0, 255, (64, 64, 3), np.uint8)).save(src)
    p = tmp_path / "cut.png"
    p.write_bytes(src.read_bytes()[:300])
    with pytest.raises(ImageError, match=r"cut\.png: the picture data is corrupt or truncated"):
        read_image(p)


def test_huge_picture_refused_before_decoding(tmp_path):
    p = tmp_path / "bomb.png"
    png_with_header(p, 100_000, 100_000)
    with pytest.raises(
        ImageError, match=r"bomb\.png: the picture is over the limit of 64000000 pixels"
    ):
        read_image(p)
    with pytest.raises(ImageError, match="over the limit"):
        image_size(p)


def test_mask_size_mismatch(tmp_path):
    p = tmp_path / "mask.png"
    Image.fromarray(np.zeros((10, 20), np.uint8)).save(p)
    with pytest.raises(ImageError, match=r"mask is 20x10 but the picture is 30x10"):
        read_mask(p, size=(30, 10))


def test_mask_values_and_alpha_mask(tmp_path):
    grey = tmp_path / "grey.png"
    Image.fromarray(np.array([[0, 255, 51]], np.uint8)).save(grey)
    np.testing.assert_allclose(read_mask(grey), [[0.0, 1.0, 0.2]], atol=1e-6)
    rgba = np.zeros((1, 2, 4), np.uint8)
    rgba[0, 1, 3] = 255
    alpha = tmp_path / "alpha.png"
    Image.fromarray(rgba).save(alpha)
    np.testing.assert_allclose(read_mask(alpha), [[0.0, 1.0]])
    real = read_mask(data.character_dir("ad_char1") / "mask.png", size=(508, 602))
    assert 0.05 < real.mean() < 0.95


def test_write_png_atomic_roundtrip(tmp_path):
    img = np.random.default_rng(1).integers(0, 255, (5, 7, 4), np.uint8)
    p = tmp_path / "out.png"
    write_png(p, img)
    np.testing.assert_array_equal(read_image(p), img)
    assert [q.name for q in tmp_path.iterdir()] == ["out.png"]
    with pytest.raises(ImageError, match=r"expected an \(H, W, 3\|4\) uint8 image"):
        write_png(p, img.astype(np.float32))
    np.testing.assert_array_equal(read_image(p), img)


def test_limit_names_the_size(tmp_path):
    p = tmp_path / "big.png"
    png_with_header(p, 300, 200)
    with pytest.raises(
        ImageError, match=r"big\.png: 300x200 = 60000 pixels is over the limit of 1000"
    ):
        image_size(p, max_pixels=1000)


def test_a_non_picture_is_named_once(tmp_path):
    """The error of a file that is no picture says so once, not wrapped in "corrupt"."""
    from charanim.errors import ImageError
    from charanim.image import read_image

    p = tmp_path / "notes.png"
    p.write_text("not a picture at all")
    with pytest.raises(ImageError) as info:
        read_image(p)
    message = str(info.value)
    assert message.count(str(p)) == 1, message
    assert "corrupt or truncated" not in message
