"""FrameWriter.write_yuv420p: which writers take planes, what a malformed frame is told,
and that a refused frame leaves nothing behind."""

from __future__ import annotations

import numpy as np
import pytest
from video_clips import decode

from charanim.errors import InputError
from charanim.video import open_writer


def planes(w: int, h: int, y: int = 63, u: int = 102, v: int = 240) -> np.ndarray:
    p = np.empty((3 * h // 2, w), np.uint8)
    p.ravel()[: w * h] = y
    p.ravel()[w * h : w * h * 5 // 4] = u
    p.ravel()[w * h * 5 // 4 :] = v
    return p


@pytest.mark.parametrize("suffix", [".mp4", ".webm"])
@pytest.mark.parametrize("size", [(64, 48), (62, 46)])
def test_planes_decode_to_their_colour(tmp_path, suffix, size):
    # BT.709 limited range: red is Y 63, Cb 102, Cr 240 (BT.601 would be 81, 90, 240), so the
    # decoder must read the stream's BT.709 tags to get red back; then green and blue. Every
    # frame decodes to its own colour (the writer reuses one frame buffer), also at a width
    # whose rows are padded in FFmpeg's frames (62: lines of 64).
    codes = [(63, 102, 240), (173, 42, 26), (32, 240, 118)] * 2
    rgb = [(255, 0, 0), (0, 255, 0), (0, 0, 255)] * 2
    w, h = size
    with open_writer(tmp_path / f"rgb{suffix}", fps=10) as writer:
        # H.264 takes an odd size too (as planes padded to even); VP9 stores it unpadded.
        assert writer.takes_yuv420p(size)
        assert writer.takes_yuv420p((w - 1, h)) == (suffix == ".mp4")
        for y, u, v in codes:
            writer.write_yuv420p(planes(w, h, y, u, v))
    assert writer.report.n_frames == 6 and writer.report.size == size
    frames = decode(writer.report.path)
    assert len(frames) == 6
    for got, want in zip(frames, rgb, strict=True):
        assert np.abs(got[8:-8, 8:-8].astype(int).mean(axis=(0, 1)) - want).max() < 12


@pytest.mark.parametrize(
    ("name", "kw"), [("a.gif", {}), ("f/", {}), ("a.webm", {"transparent": True})]
)
def test_writers_of_rgba_refuse_planes_and_leave_nothing(tmp_path, name, kw):
    w = open_writer(tmp_path / name, fps=10, **kw)
    assert not w.takes_yuv420p((64, 48))
    with pytest.raises(InputError, match="takes RGBA frames, not yuv420p planes"):
        w.write_yuv420p(planes(64, 48))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.zeros((72, 64), np.float32), "2-D uint8 array, got float32"),
        (np.zeros((72, 64, 1), np.uint8), "2-D uint8 array"),
        ([[0] * 64] * 72, "2-D uint8 array, got list"),
        (np.zeros((71, 64), np.uint8), r"shape \(71, 64\) are not \(3 H / 2, W\)"),
        (np.zeros((72, 63), np.uint8), r"shape \(72, 63\) are not \(3 H / 2, W\)"),
    ],
)
def test_malformed_planes_are_named(tmp_path, bad, message):
    w = open_writer(tmp_path / "a.mp4", fps=10)
    with pytest.raises(InputError, match=message):
        w.write_yuv420p(bad)
    assert list(tmp_path.iterdir()) == []


def test_a_change_of_size_is_refused(tmp_path):
    w = open_writer(tmp_path / "a.mp4", fps=10)
    w.write_yuv420p(planes(64, 48))
    with pytest.raises(InputError, match="frame 1: is 64x50 but the first frame was 64x48"):
        w.write_yuv420p(planes(64, 50))
    assert list(tmp_path.iterdir()) == []
    sized = open_writer(tmp_path / "b.mp4", fps=10, size=(32, 48))
    with pytest.raises(InputError, match="frame 0: is 64x48 but the writer was opened for 32x48"):
        sized.write_yuv420p(planes(64, 48))


def test_padded_planes_of_an_odd_frame_are_checked_and_reported(tmp_path):
    w = open_writer(tmp_path / "a.mp4", fps=10)
    with pytest.raises(InputError, match="planes of 64x48 are not a 61x47 frame padded"):
        w.write_yuv420p(planes(64, 48), size=(61, 47))
    assert list(tmp_path.iterdir()) == []
    with open_writer(tmp_path / "b.mp4", fps=10, size=(63, 47)) as w:
        w.write_yuv420p(planes(64, 48), size=(63, 47))
        w.write_yuv420p(planes(64, 48), size=(63, 47))
    assert w.report.size == (64, 48) and w.report.input_size == (63, 47)
    assert w.report.notes[0].startswith("padded: 63x47 padded to 64x48")
    frames = decode(w.report.path)
    assert len(frames) == 2 and frames[0].shape == (48, 64, 3)
