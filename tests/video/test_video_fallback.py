"""The ffmpeg-executable fallback used when PyAV is missing or lacks an encoder: same
files, same guarantees. Runs where imageio-ffmpeg or an ffmpeg on PATH is installed."""

from __future__ import annotations

import os
import shutil

import pytest
from video_clips import SQUARE, box_order, clip, decode, frame_pix_fmt, inner, leftovers, probe

from charanim import video
from charanim.errors import CharanimError
from charanim.video import write_video


@pytest.fixture
def no_pyav(monkeypatch):
    monkeypatch.setattr(video, "_pyav_has", lambda encoder: False)


def needs_ffmpeg(encoder: str) -> None:
    if video._ffmpeg_with(encoder) is None:
        pytest.skip(f"no ffmpeg executable with {encoder} (pip install imageio-ffmpeg)")


def test_mp4_through_ffmpeg(tmp_path, no_pyav):
    needs_ffmpeg("libx264")
    out = tmp_path / "clip.mp4"
    report = write_video(out, clip(333, 392), fps=24)
    assert report.size == (334, 392) and report.codec == "h264"
    info = probe(out)
    assert (info["codec"], info["pix_fmt"], info["width"], info["average_rate"]) == (
        "h264",
        "yuv420p",
        334,
        24,
    )
    boxes = box_order(out)
    assert boxes.index(b"moov") < boxes.index(b"mdat")
    frames = decode(out)
    assert len(frames) == 12
    assert all(
        abs(f[inner(i, 333, 392)].mean((0, 1)) - SQUARE).max() <= 6 for i, f in enumerate(frames)
    )


def test_webm_alpha_through_ffmpeg(tmp_path, no_pyav):
    needs_ffmpeg("libvpx-vp9")
    out = tmp_path / "alpha.webm"
    write_video(out, clip(64, 48, transparent=True), fps=24, transparent=True)
    assert probe(out)["metadata"].get("alpha_mode") == "1"
    assert frame_pix_fmt(out, "libvpx-vp9") == {"yuva420p"}
    frames = decode(out, decoder="libvpx-vp9", fmt="rgba")
    assert len(frames) == 12 and frames[3][inner(3, 64, 48)][..., 3].min() >= 240


def test_ffmpeg_failure_mid_write_keeps_the_old_file(tmp_path, no_pyav):
    needs_ffmpeg("libx264")
    out = tmp_path / "clip.mp4"
    out.write_bytes(b"old")

    def frames():
        yield from clip(16, 16, 3)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_video(out, frames(), fps=24)
    assert out.read_bytes() == b"old" and leftovers(tmp_path) == []


def test_no_encoder_anywhere(tmp_path, monkeypatch, no_pyav):
    monkeypatch.setattr(video, "_ffmpeg_with", lambda encoder: None)
    with pytest.raises(CharanimError, match=r"no libx264 encoder: PyAV is missing or built"):
        write_video(tmp_path / "a.mp4", clip(4, 4, 1), fps=24)
    assert os.listdir(tmp_path) == []


def test_ffmpeg_dying_is_reported_and_cleaned_up(tmp_path, monkeypatch, no_pyav):
    false = shutil.which("false")
    if false is None:
        pytest.skip("no `false` executable")
    monkeypatch.setattr(video, "_ffmpeg_with", lambda encoder: false)
    out = tmp_path / "a.mp4"
    out.write_bytes(b"old")
    with pytest.raises(CharanimError, match=r"a\.mp4: ffmpeg \(libx264\) failed with exit code 1"):
        write_video(out, clip(64, 64, 40), fps=24)
    assert out.read_bytes() == b"old" and leftovers(tmp_path) == []
