"""Inputs at the edge of what is accepted give the right result, not just no error: 16-bit
pictures read at their values, the deepest accepted BVH and the extreme frame times read,
GrabCut without samples of both kinds falls back to the template."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest
from bad_inputs import bvh_with, deep_bvh

from charanim.errors import BVHError, InputError
from charanim.image import read_image, read_mask
from charanim.motion import read_bvh
from charanim.motion.bvh import MAX_DEPTH, MAX_FRAME_TIME, MIN_FRAME_TIME
from charanim.shapes.silhouette import grabcut_silhouette


@pytest.fixture
def grey16():
    """A 16-bit ramp over the whole range, odd values included."""
    return np.linspace(0, 65535, 40 * 30).round().astype(np.uint16).reshape(30, 40)


@pytest.mark.parametrize("suffix", [".png", ".tiff"])
def test_a_16_bit_grey_picture_reads_at_its_values(grey16, tmp_path, suffix):
    path = tmp_path / f"grey16{suffix}"
    assert cv2.imwrite(str(path), grey16)
    # the oracle: OpenCV's own 16-bit read, scaled to 8 bits by 255/65535 and rounded
    truth = np.rint(cv2.imread(str(path), cv2.IMREAD_UNCHANGED) * (255 / 65535))
    rgba = read_image(path)
    assert rgba.shape == (30, 40, 4) and rgba.dtype == np.uint8
    for c in range(3):
        np.testing.assert_array_equal(rgba[..., c], truth)
    assert (rgba[..., 3] == 255).all()
    np.testing.assert_allclose(read_mask(path), truth / 255, atol=1e-6)


def test_a_float_grey_picture_reads_as_0_to_1(grey16, tmp_path):
    path = tmp_path / "grey.tiff"
    values = grey16.astype(np.float32) / 65535
    assert cv2.imwrite(str(path), values)
    rgba = read_image(path)
    np.testing.assert_array_equal(rgba[..., 0], np.rint(values.astype(np.float64) * 255))


def test_a_16_bit_rgba_picture_keeps_colour_and_alpha(grey16, tmp_path):
    bgra = np.dstack([grey16, grey16[::-1], np.full_like(grey16, 30000), grey16.T.reshape(30, 40)])
    path = tmp_path / "rgba16.png"
    assert cv2.imwrite(str(path), bgra)
    rgba = read_image(path).astype(np.int64)
    truth = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[..., [2, 1, 0, 3]] * (255 / 65535)
    assert np.abs(rgba - truth).max() <= 1.0  # Pillow keeps the high byte: within one step


def test_the_deepest_accepted_hierarchy_reads(tmp_path):
    path = tmp_path / "deep.bvh"
    path.write_text(deep_bvh(MAX_DEPTH))
    bvh = read_bvh(path)
    assert len(bvh.joint_names) == MAX_DEPTH
    assert bvh.parents.tolist() == [-1, *range(MAX_DEPTH - 1)]
    positions, _ = bvh.forward_kinematics()
    np.testing.assert_allclose(positions[0, -1], [0, MAX_DEPTH - 1, 0], atol=1e-9)
    path.write_text(deep_bvh(MAX_DEPTH + 1))
    with pytest.raises(BVHError, match=f"nested more than {MAX_DEPTH} joints deep"):
        read_bvh(path)


@pytest.mark.parametrize("frame_time", [MIN_FRAME_TIME, MAX_FRAME_TIME])
def test_the_extreme_frame_times_read(tmp_path, frame_time):
    path = tmp_path / "clip.bvh"
    path.write_text(bvh_with(18, f"Frame Time: {frame_time!r}"))
    assert read_bvh(path).frame_time == frame_time


def test_large_but_real_rotations_read(tmp_path):
    """An exporter that unwraps a spinning joint's angles writes thousands of degrees."""
    path = tmp_path / "spin.bvh"
    path.write_text(bvh_with(20, "1 2 3 10 20 -7200.5 40 50 999999"))
    assert read_bvh(path).motion[1, [5, 8]].tolist() == [-7200.5, 999999.0]


def test_grabcut_without_both_samples_keeps_the_template():
    """The template covers a 2-pixel-wide picture: the crop's edges, GrabCut's background
    samples, are all of it."""
    picture = np.zeros((50, 2, 3), dtype=np.uint8)
    inside = np.ones((50, 2), dtype=bool)
    sure = np.zeros_like(inside)
    sure[20:30] = True
    out = grabcut_silhouette(picture, inside, sure, band=3.0)
    np.testing.assert_array_equal(out, inside)


def test_video_fps_too_low_for_a_time_base_is_refused():
    from charanim.video import _check_fps

    assert _check_fps(0.001) > 0
    with pytest.raises(InputError, match=r"fps must be at least 0\.001, got 1e-06"):
        _check_fps(1e-6)


@pytest.mark.parametrize("odd", ["\x0b", "\x0c"])
def test_frame_lines_with_odd_whitespace(tmp_path, odd):
    """Vertical tab and form feed, which numpy's reader takes for line breaks (and warns
    about when that leaves no line), are the whitespace they are in C: a blank line is
    skipped."""
    path = tmp_path / "odd.bvh"
    path.write_bytes(bvh_with(20, f"1 2 3 10 20 30 40 50 60\n{odd}").encode("latin-1"))
    assert read_bvh(path).motion[1].tolist() == [1, 2, 3, 10, 20, 30, 40, 50, 60]


@pytest.mark.parametrize("odd", ["\x1c", "\x1d", "\x1e", "\x85"])
def test_frame_lines_with_odd_line_breaks(tmp_path, odd):
    """The separators and NEL, line breaks to numpy's reader but no whitespace in C: a value
    that is no number, shown escaped."""
    path = tmp_path / "odd.bvh"
    path.write_bytes(bvh_with(20, f"1 2 3 10 20 30 40 50 60\n{odd}").encode("latin-1"))
    expected = (
        "more frame lines than Frames: 2 declares"  # \x85 is no break to the line counter
        if odd == "\x85"
        else re.escape(f"value 1 ('{odd.encode('unicode_escape').decode()}') is not a number")
    )
    with pytest.raises(BVHError, match=r"odd\.bvh line 21: " + expected):
        read_bvh(path)
