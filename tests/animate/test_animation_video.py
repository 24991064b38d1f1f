"""An animation written to video through its yuv420p frames (the renderer converts, the
encoder takes the planes as they are) against the RGBA path: same pictures, used only
where it applies, and the frames themselves against the floating-point oracle."""

from __future__ import annotations

import numpy as np
import pytest

from charanim import video
from charanim.animate import animate
from charanim.errors import InputError
from yuvcheck import yuv420p_reference


def decode(path):
    import av

    with av.open(str(path)) as c:
        return [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]


def test_yuv420p_frames_are_the_rgba_frames_converted(walk, figure):
    anim = animate(figure, walk, frames="0:40:10", fps="clip")
    rgba = list(anim)
    planes = list(anim.yuv420p_frames())
    assert len(planes) == len(rgba) == 4
    for p, f in zip(planes, rgba, strict=True):
        assert np.abs(p - yuv420p_reference(f)).max() <= 0.51


@pytest.mark.parametrize("suffix", [".mp4", ".webm"])
def test_video_through_planes_equals_video_through_rgba(
    tmp_path, walk, figure, suffix, monkeypatch
):
    anim = animate(figure, walk, frames="0:60:6", fps="clip")
    source = np.stack(list(anim))[..., :3].astype(int)
    through_rgba = video.write_video(tmp_path / f"rgba{suffix}", list(anim), fps=anim.fps)

    calls = {"rgba": 0}
    real_write = video.FrameWriter.write

    def counting(self, frame):
        calls["rgba"] += 1
        return real_write(self, frame)

    monkeypatch.setattr(video.FrameWriter, "write", counting)
    through_planes = video.write_video(tmp_path / f"planes{suffix}", anim, fps=anim.fps)
    assert calls["rgba"] == 0, "an opaque, even-sized animation goes through its yuv420p frames"
    assert through_planes.n_frames == through_rgba.n_frames == 10
    assert through_planes.size == through_rgba.size == anim.size
    a, b = np.stack(decode(through_planes.path)), np.stack(decode(through_rgba.path))
    assert a.shape == b.shape == source.shape
    # Both decode to the frames that were drawn, the renderer's conversion at least as
    # closely as FFmpeg's (swscale) does, and with the same colour balance (mean signed
    # error per channel: what is left is the decoder's own conversion back to RGB).
    err_planes, err_rgba = np.abs(a - source).mean(), np.abs(b - source).mean()
    assert err_planes < 3.0 and err_planes <= err_rgba * 1.1 + 0.05, (err_planes, err_rgba)
    shift_planes, shift_rgba = (a - source).mean(axis=(0, 1, 2)), (b - source).mean(axis=(0, 1, 2))
    assert np.abs(shift_planes - shift_rgba).max() < 0.25, (shift_planes, shift_rgba)


def test_odd_sizes_and_transparency_take_the_rgba_path(tmp_path, walk, figure, monkeypatch):
    def refuse(self, planes):
        raise AssertionError("yuv420p planes were written")

    monkeypatch.setattr(video.FrameWriter, "write_yuv420p", refuse)
    odd = animate(figure, walk, frames="0:20:10", fps="clip", size=(121, 161))
    report = video.write_video(tmp_path / "odd.mp4", odd, fps=odd.fps)
    assert report.size == (122, 162) and report.n_frames == 2
    clear = animate(figure, walk, frames="0:20:10", fps="clip", transparent=True)
    report = video.write_video(tmp_path / "clear.webm", clear, fps=clear.fps, transparent=True)
    assert report.transparent and report.n_frames == 2
    with pytest.raises(InputError, match="transparent animation has no yuv420p frames"):
        next(clear.yuv420p_frames())
    with pytest.raises(InputError, match="even width and height, not 121x161"):
        next(odd.yuv420p_frames())
