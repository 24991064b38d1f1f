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


def decode(path, pix_fmt="rgb24"):
    import av

    with av.open(str(path)) as c:
        return [f.to_ndarray(format=pix_fmt) for f in c.decode(video=0)]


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


@pytest.mark.parametrize("size", [(121, 161), (120, 161), (121, 160)])
def test_padded_planes_are_the_padded_rgba_frames_converted(walk, figure, size):
    # The renderer paints an odd frame's padding (one column right, one row below) in the
    # padding colour over everything, and nothing else: the planes are the RGBA frame,
    # padded with that colour, converted (the floating-point oracle, as for even sizes).
    colour = (200, 30, 60)
    anim = animate(figure, walk, frames="0:40:10", fps="clip", size=size)
    w, h = size
    rgba = list(anim)
    planes = list(anim.yuv420p_frames(padding=colour))
    assert len(planes) == len(rgba) == 4
    for p, f in zip(planes, rgba, strict=True):
        assert f.shape == (h, w, 4)
        full = np.empty((h + h % 2, w + w % 2, 3), np.uint8)
        full[...] = colour
        full[:h, :w] = f[..., :3]
        assert p.shape == (3 * full.shape[0] // 2, full.shape[1])
        assert np.abs(p - yuv420p_reference(full)).max() <= 0.51


def test_an_odd_sized_mp4_goes_through_padded_planes(tmp_path, walk, figure, monkeypatch):
    odd = animate(figure, walk, frames="0:60:6", fps="clip", size=(121, 161))
    source = np.stack(list(odd))[..., :3].astype(int)
    colour = (200, 30, 60)
    through_rgba = video.write_video(
        tmp_path / "rgba.mp4", list(odd), fps=odd.fps, background=colour
    )

    def refuse(self, frame):
        raise AssertionError("an RGBA frame was written")

    monkeypatch.setattr(video.FrameWriter, "write", refuse)
    report = video.write_video(tmp_path / "planes.mp4", odd, fps=odd.fps, background=colour)
    assert report.size == through_rgba.size == (122, 162) and report.n_frames == 10
    assert report.input_size == (121, 161)
    assert report.notes == through_rgba.notes and report.notes[0].startswith("padded: 121x161")
    a, b = np.stack(decode(report.path)).astype(int), np.stack(decode(through_rgba.path))
    # The picture as close to what was drawn as the RGBA path's, the padding as the RGBA
    # path's (4:2:0 shares its chroma with the row or column beside it, so a one-pixel
    # padding does not decode to its own colour either way).
    err_planes = np.abs(a[:, :161, :121] - source).mean()
    err_rgba = np.abs(b[:, :161, :121] - source).mean()
    # (a small frame at crf 18: ~3.6 levels on average either way)
    assert err_planes < 5.0 and err_planes <= err_rgba * 1.1 + 0.05, (err_planes, err_rgba)
    for got, want in ((a[:, 161, :121], b[:, 161, :121]), (a[:, :161, 121], b[:, :161, 121])):
        assert np.abs(got - want.astype(int)).mean() < 4.0
    # Luma is not shared: the padding's luma is the colour's (BT.709, limited range).
    want_y = 16 + 219 / 255 * np.dot(colour, [0.2126, 0.7152, 0.0722])
    for path in (report.path, through_rgba.path):
        y = np.stack(decode(path, "yuv420p"))[:, :162].astype(float)
        assert np.abs(y[:, 161, :121] - want_y).mean() < 2.0
        assert np.abs(y[:, :161, 121] - want_y).mean() < 2.0


def test_odd_webm_and_transparency_take_the_rgba_path(tmp_path, walk, figure, monkeypatch):
    def refuse(self, planes, size=None):
        raise AssertionError("yuv420p planes were written")

    monkeypatch.setattr(video.FrameWriter, "write_yuv420p", refuse)
    odd = animate(figure, walk, frames="0:20:10", fps="clip", size=(121, 161))
    report = video.write_video(tmp_path / "odd.webm", odd, fps=odd.fps)
    assert report.size == (121, 161) and report.n_frames == 2
    clear = animate(figure, walk, frames="0:20:10", fps="clip", transparent=True)
    report = video.write_video(tmp_path / "clear.webm", clear, fps=clear.fps, transparent=True)
    assert report.transparent and report.n_frames == 2
    with pytest.raises(InputError, match="transparent animation has no yuv420p frames"):
        next(clear.yuv420p_frames())
    with pytest.raises(InputError, match="even width and height, not 121x161"):
        next(odd.yuv420p_frames())
    with pytest.raises(InputError, match=r"padding must be an \(r, g, b\) colour"):
        next(odd.yuv420p_frames(padding=(0, 300, 0)))
