"""Each output format, written from a synthetic clip and decoded back."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from PIL import Image
from video_clips import (
    BG,
    SQUARE,
    box_order,
    clip,
    decode,
    frame_pix_fmt,
    gif_frames,
    inner,
    leftovers,
    probe,
    square_box,
)

from charanim.video import open_writer, write_video

SIZES = [(64, 48), (333, 392)]


def near(a: np.ndarray, b: tuple[int, ...], tol: float) -> bool:
    return bool(np.abs(a.reshape(-1, a.shape[-1]).mean(axis=0) - np.array(b)).max() <= tol)


@pytest.mark.parametrize(("w", "h"), [*SIZES, (64, 49)])
def test_mp4_h264_yuv420p_even_faststart(tmp_path, w, h):
    out = tmp_path / "clip.mp4"
    report = write_video(out, iter(clip(w, h)), fps=24)
    ew, eh = w + w % 2, h + h % 2
    assert report.size == (ew, eh) and report.input_size == (w, h)
    assert report.codec == "h264" and report.n_frames == 12 and report.seconds == 0.5
    padded = f"padded: {w}x{h} padded to {ew}x{eh} (one pixel of background on the right/bottom)"
    assert any(n.startswith(padded) for n in report.notes) == bool(w % 2 or h % 2)
    info = probe(out)
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p"
    assert (info["width"], info["height"]) == (ew, eh)
    assert info["average_rate"] == 24
    # +faststart: the index (moov) comes before the media data, so browsers can start early.
    boxes = box_order(out)
    assert boxes.index(b"moov") < boxes.index(b"mdat")
    frames = decode(out)
    assert len(frames) == 12
    for i, f in enumerate(frames):
        assert f.shape == (eh, ew, 3)
        assert near(f[inner(i, w, h)], SQUARE, 6), i
        assert near(f[: h // 4 - 3, :], BG, 6), i  # above the square: background
    if h % 2:
        assert near(frames[0][-1], (0, 0, 0), 15)  # the padding row
    if w % 2:
        # The padding column is black, give or take the chroma it shares with its neighbour.
        assert near(frames[0][:, -1], (0, 0, 0), 15)
    assert leftovers(tmp_path) == []


def test_mp4_fractional_fps_and_background_padding(tmp_path):
    out = tmp_path / "ntsc.mp4"
    report = write_video(
        out, clip(33, 20, 5), fps=Fraction(30000, 1001), background=(255, 255, 255)
    )
    assert report.fps == pytest.approx(29.97003)
    assert probe(out)["average_rate"] == Fraction(30000, 1001)
    assert near(decode(out)[0][:, -1], (255, 255, 255), 15)  # chroma shared with column 32


@pytest.mark.parametrize(("w", "h"), [(33, 20), (64, 49)])
@pytest.mark.parametrize("background", [(0, 0, 0), (255, 255, 255), (0, 200, 0)])
def test_mp4_odd_size_rgba_same_as_rgb(tmp_path, w, h, background):
    # Opaque RGBA of an odd size is padded as RGBA (the fast colour conversion); the same
    # frames given as RGB take the RGB padding: both must decode to the same pixels.
    frames = clip(w, h, 4)
    assert all(f.shape[2] == 4 and f[..., 3].min() == 255 for f in frames)
    rgba, rgb = tmp_path / "rgba.mp4", tmp_path / "rgb.mp4"
    write_video(rgba, frames, fps=10, background=background)
    write_video(
        rgb, [np.ascontiguousarray(f[..., :3]) for f in frames], fps=10, background=background
    )
    got, want = decode(rgba), decode(rgb)
    assert len(got) == len(want) == 4
    for g, x in zip(got, want, strict=True):
        assert g.shape == (h + h % 2, w + w % 2, 3)
        assert np.array_equal(g, x)
    if h % 2:
        # The padding row has the background's luma (its chroma is shared with the row above).
        luma = np.array([0.2126, 0.7152, 0.0722])
        assert abs(got[0][-1].astype(float).mean(axis=0) @ luma - luma @ background) < 6


def test_mp4_flattens_alpha_onto_background(tmp_path):
    frames = clip(64, 48, 3, transparent=True)  # the square over nothing
    report = write_video(tmp_path / "flat.mp4", frames, fps=10, background=(0, 200, 0))
    assert any(n.startswith("flattened:") for n in report.notes)
    got = decode(tmp_path / "flat.mp4")[1]
    assert near(got[inner(1, 64, 48)], SQUARE, 6)
    assert near(got[:8], (0, 200, 0), 6)


@pytest.mark.parametrize(("w", "h"), SIZES)
def test_webm_vp9_opaque(tmp_path, w, h):
    out = tmp_path / "clip.webm"
    report = write_video(out, clip(w, h), fps=24)
    assert report.codec == "vp9" and report.size == (w, h) and report.notes == ()
    info = probe(out)
    assert info["codec"] == "vp9" and (info["width"], info["height"]) == (w, h)
    assert info["average_rate"] == 24
    assert "alpha_mode" not in info["metadata"]
    assert frame_pix_fmt(out, "libvpx-vp9") == {"yuv420p"}
    frames = decode(out)
    assert len(frames) == 12
    for i, f in enumerate(frames):
        assert near(f[inner(i, w, h)], SQUARE, 8), i


@pytest.mark.parametrize(("w", "h"), SIZES)
def test_webm_vp9_keeps_alpha(tmp_path, w, h):
    out = tmp_path / "alpha.webm"
    report = write_video(out, clip(w, h, transparent=True), fps=24, transparent=True)
    assert report.transparent and report.size == (w, h)
    info = probe(out)
    assert info["codec"] == "vp9"
    assert info["metadata"].get("alpha_mode") == "1"  # what browsers look for
    # FFmpeg's native vp9 decoder drops the alpha plane; libvpx-vp9 decodes it.
    assert frame_pix_fmt(out, "libvpx-vp9") == {"yuva420p"}
    frames = decode(out, decoder="libvpx-vp9", fmt="rgba")
    assert len(frames) == 12
    for i, f in enumerate(frames):
        rows, cols = inner(i, w, h)
        assert f[rows, cols, 3].min() >= 240, i
        assert near(f[rows, cols, :3], SQUARE, 8), i
        y0 = square_box(i, w, h)[1]
        assert f[: y0 - 3, :, 3].max() <= 15, i  # above the square: transparent


@pytest.mark.parametrize(("w", "h"), SIZES)
def test_gif_opaque_loops_with_exact_durations(tmp_path, w, h):
    out = tmp_path / "clip.gif"
    report = write_video(out, clip(w, h), fps=24)
    assert report.codec == "gif"
    frames, durations, info = gif_frames(out)
    assert len(frames) == 12 and frames[0].shape == (h, w, 4)
    assert info["loop"] == 0  # forever
    # 24 fps in centiseconds: 4.1666 cs a frame, rounded on the running clock.
    assert durations == [40, 40, 40, 50, 40, 40, 40, 40, 50, 40, 40, 40]
    assert sum(durations) == 500
    for i, f in enumerate(frames):
        expect = np.array(clip(w, h)[i])
        assert np.abs(f.astype(int) - expect).max() <= 2, i  # two colours: near exact


def test_gif_durations_at_30_fps(tmp_path):
    write_video(tmp_path / "c.gif", clip(16, 16, 30), fps=30)
    _, durations, _ = gif_frames(tmp_path / "c.gif")
    assert len(durations) == 30 and sum(durations) == 1000
    assert set(durations) == {30, 40}


@pytest.mark.parametrize(("w", "h"), SIZES)
def test_gif_transparent_and_cleared_between_frames(tmp_path, w, h):
    out = tmp_path / "alpha.gif"
    src = clip(w, h, transparent=True)
    write_video(out, src, fps=12, transparent=True)
    frames, durations, info = gif_frames(out)
    assert len(frames) == 12 and durations == [80, 90, 80, 80, 90, 80] * 2
    assert info["transparency"] == 255
    for i, f in enumerate(frames):
        # One-bit alpha; frame i shows only its own square (the previous one was cleared).
        assert np.array_equal(f[..., 3], src[i][..., 3]), i
        assert np.abs(f[f[..., 3] == 255][:, :3].astype(int) - SQUARE).max() <= 2


def test_gif_palette_keeps_gradients_close(tmp_path):
    h, w = 392, 333
    y, x = np.mgrid[0:h, 0:w]
    f = np.stack([255 * x / w, 255 * y / h, 128 + 0 * x, 255 + 0 * x], -1).astype(np.uint8)
    write_video(tmp_path / "g.gif", [f], fps=1)
    got = gif_frames(tmp_path / "g.gif")[0][0]
    assert np.abs(got[..., :3].astype(int) - f[..., :3]).mean() < 3


def test_gif_alpha_threshold_is_128(tmp_path):
    f = np.zeros((4, 4, 4), np.uint8)
    f[..., :3] = 200
    f[:, :2, 3] = 127
    f[:, 2:, 3] = 128
    write_video(tmp_path / "t.gif", [f], fps=1, transparent=True)
    got = gif_frames(tmp_path / "t.gif")[0][0]
    assert (got[:, :2, 3] == 0).all() and (got[:, 2:, 3] == 255).all()


@pytest.mark.parametrize(("w", "h"), SIZES)
@pytest.mark.parametrize("transparent", [False, True])
def test_png_folder(tmp_path, w, h, transparent):
    out = tmp_path / "frames"
    src = clip(w, h, 5, transparent=transparent)
    report = write_video(out, src, fps=24, transparent=transparent)
    assert report.path == out and report.codec == "png"
    names = sorted(p.name for p in out.iterdir())
    assert names == [f"frame_{i:06d}.png" for i in range(5)]
    for i, name in enumerate(names):
        with Image.open(out / name) as im:
            assert im.mode == ("RGBA" if transparent else "RGB")
            got = np.asarray(im)
        assert np.array_equal(got, src[i] if transparent else src[i][..., :3])
    assert leftovers(tmp_path) == []


def test_png_folder_trailing_slash_and_flattening(tmp_path):
    src = clip(8, 8, 2, transparent=True)
    report = write_video(f"{tmp_path}/out/", src, fps=5, background=(9, 8, 7))
    assert report.path == tmp_path / "out"
    got = np.asarray(Image.open(tmp_path / "out" / "frame_000001.png"))
    expect = np.where(src[1][..., 3:] == 255, src[1][..., :3], np.array([9, 8, 7], np.uint8))
    assert np.array_equal(got, expect)


def test_png_folder_replaces_an_older_run(tmp_path):
    out = tmp_path / "frames"
    write_video(out, clip(8, 8, 6), fps=5)
    write_video(out, clip(8, 8, 2), fps=5)
    assert sorted(p.name for p in out.iterdir()) == ["frame_000000.png", "frame_000001.png"]
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("transparent", [False, True])
def test_sprite_sheet_layout_exact(tmp_path, transparent):
    w, h = 10, 6
    src = clip(w, h, 7, transparent=transparent)
    out = tmp_path / "sheet.png"
    report = write_video(out, src, fps=12, sprite_sheet=(3, 3), transparent=transparent)
    assert report.n_frames == 7 and report.size == (w, h)
    assert "grid: 3x3 cells of 10x6, row-major from the top left" in report.notes
    with Image.open(out) as im:
        assert im.mode == ("RGBA" if transparent else "RGB") and im.size == (30, 18)
        sheet = np.asarray(im)
    c = 4 if transparent else 3
    for i in range(9):
        r, col = divmod(i, 3)
        cell = sheet[r * h : (r + 1) * h, col * w : (col + 1) * w]
        if i < 7:
            assert np.array_equal(cell, src[i][..., :c]), i
        else:  # unused cells: transparent, or the background colour (black by default)
            assert (cell == 0).all(), i


def test_sprite_sheet_rows_none_grows(tmp_path):
    src = clip(4, 4, 5)
    write_video(tmp_path / "s.png", src, fps=12, sprite_sheet=(2, None))
    with Image.open(tmp_path / "s.png") as im:
        assert im.size == (8, 12)
        sheet = np.asarray(im)
    assert np.array_equal(sheet[8:12, 0:4], src[4][..., :3])


def test_open_writer_context_manager_and_report(tmp_path):
    with open_writer(tmp_path / "a.webm", fps=8, size=(16, 8)) as w:
        for f in clip(16, 8, 3):
            w.write(f)
        assert not (tmp_path / "a.webm").exists()  # nothing under the final name yet
        assert len(leftovers(tmp_path)) == 1
    assert w.report is not None and w.report.n_frames == 3 and w.report.fps == 8.0
    assert w.close() is w.report  # closing twice returns the same report
    assert leftovers(tmp_path) == []


def test_progress_callback_and_bar(tmp_path, capsys):
    seen = []
    write_video(tmp_path / "p", clip(4, 4, 3), fps=1, progress=seen.append)
    assert seen == [1, 2, 3]
    write_video(tmp_path / "q", clip(4, 4, 3), fps=1, progress=True)
    assert "3/3" in capsys.readouterr().err


def test_fps_types(tmp_path):
    assert write_video(tmp_path / "a.gif", clip(4, 4, 2), fps=np.float32(12)).fps == 12.0
    assert write_video(tmp_path / "b", clip(4, 4, 2), fps=np.int64(5)).seconds == 0.4
    write_video(tmp_path / "c.webm", clip(16, 16, 3), fps=23.976)
    assert probe(tmp_path / "c.webm")["average_rate"] == Fraction(2997, 125)


def test_encoders_print_nothing(tmp_path, capfd):
    # libx264 and libvpx log stats through FFmpeg's logger; PyAV keeps it quiet by default.
    write_video(tmp_path / "a.mp4", clip(64, 48), fps=24)
    write_video(tmp_path / "a.webm", clip(64, 48, transparent=True), fps=24, transparent=True)
    assert capfd.readouterr() == ("", "")


def test_mp4_presets_trade_bytes_for_speed_at_the_same_quality(tmp_path):
    """The x264 preset is passed through: every preset decodes to the same picture (within
    the tolerance of the default), and the slowest makes a smaller file than the fastest on
    a textured clip (``ultrafast`` has no CABAC, no B-frames)."""
    rng = np.random.default_rng(3)
    texture = rng.integers(0, 256, (96, 128, 3), dtype=np.uint8)
    frames = []
    for i in range(24):
        f = np.full((96, 128, 4), 255, np.uint8)
        f[..., :3] = np.roll(texture, 2 * i, axis=1)
        f[20:60, 30 + i : 70 + i, :3] = SQUARE
        frames.append(f)
    sizes = {}
    for preset in ("ultrafast", "veryslow"):
        out = tmp_path / f"{preset}.mp4"
        write_video(out, iter(frames), fps=24, preset=preset)
        decoded = decode(out)
        assert len(decoded) == 24
        assert near(decoded[5][25:55, 40:70], SQUARE, 8)
        sizes[preset] = out.stat().st_size
    assert sizes["veryslow"] < 0.9 * sizes["ultrafast"], sizes


def test_a_preset_is_checked(tmp_path):
    from charanim.errors import InputError

    with pytest.raises(InputError, match=r"unknown H\.264 preset 'quick'"):
        open_writer(tmp_path / "a.mp4", fps=24, preset="quick")
    with pytest.raises(InputError, match=r"needs \.mp4"):
        open_writer(tmp_path / "a.webm", fps=24, preset="fast")
    assert list(tmp_path.iterdir()) == []
