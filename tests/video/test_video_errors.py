"""Bad input raises InputError naming it, and no failure leaves a file under the final name."""

from __future__ import annotations

import gc
import os

import numpy as np
import pytest
from video_clips import clip, leftovers

from charanim.errors import CharanimError, InputError
from charanim.video import open_writer, write_video

FORMATS = ["clip.mp4", "clip.webm", "clip.gif", "frames", "sheet.png"]
OLD = b"an older output that must survive"


def options(name: str) -> dict:
    return {"sprite_sheet": (4, 4)} if name.endswith(".png") else {}


def put_old(path):
    """A pre-existing output at the final name: a file, or a folder of old frames."""
    if path.suffix:
        path.write_bytes(OLD)
    else:
        path.mkdir()
        (path / "frame_000000.png").write_bytes(OLD)


def assert_old(path):
    target = path if path.suffix else path / "frame_000000.png"
    assert target.read_bytes() == OLD
    if not path.suffix:
        assert os.listdir(path) == ["frame_000000.png"]


@pytest.mark.parametrize(
    ("fps", "match"),
    [
        (0, r"fps must be a finite number > 0, got 0"),
        (-24, r"fps must be a finite number > 0, got -24"),
        (float("nan"), r"fps must be a finite number > 0, got nan"),
        (float("inf"), r"fps must be a finite number > 0, got inf"),
        (5000, r"fps must be at most 1000, got 5000"),
        ("24", r"fps must be a number, got str '24'"),
        (True, r"fps must be a number, got bool True"),
    ],
)
def test_bad_fps(tmp_path, fps, match):
    with pytest.raises(InputError, match=match):
        write_video(tmp_path / "a.mp4", clip(4, 4, 1), fps=fps)
    assert os.listdir(tmp_path) == []


def test_unknown_suffix_lists_the_supported_ones(tmp_path):
    match = (
        r"a\.avi: unknown output suffix '\.avi'; supported: \.mp4 \(H\.264 video\), "
        r"\.webm \(VP9 video, with alpha when transparent\), \.gif \(looping GIF\), "
        r"\.png \(sprite sheet .*\), folder \(PNG frames .*\)"
    )
    with pytest.raises(InputError, match=match):
        open_writer(tmp_path / "a.avi", fps=24)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"size": (0, 5)}, r"size must be at least 1x1 pixels, got 0x5"),
        ({"size": (9000, 5)}, r"size 9000x5 is over the limit of 8192 pixels a side"),
        ({"size": "big"}, r"size must be \(width, height\) integers, got 'big'"),
        ({"background": (0, 0, 300)}, r"background must be an \(r, g, b\) of integers 0-255"),
        ({"background": "white"}, r"background must be an \(r, g, b\) of integers 0-255"),
        ({"sprite_sheet": (2, 2)}, r"clip\.mp4: sprite_sheet needs a \.png output, not \.mp4"),
        ({"transparent": True}, r"H\.264 \(\.mp4\) has no alpha channel; write \.webm, \.gif or"),
    ],
)
def test_bad_options(tmp_path, kwargs, match):
    with pytest.raises(InputError, match=match):
        open_writer(tmp_path / "clip.mp4", fps=24, **kwargs)
    assert os.listdir(tmp_path) == []


def test_png_needs_a_grid_and_a_sane_one(tmp_path):
    with pytest.raises(InputError, match=r"a \.png output is a sprite sheet; pass sprite_sheet="):
        open_writer(tmp_path / "s.png", fps=24)
    with pytest.raises(InputError, match=r"sprite_sheet must be \(cols, rows\) integers"):
        open_writer(tmp_path / "s.png", fps=24, sprite_sheet=3)
    with pytest.raises(InputError, match=r"at least one column and row, got \(0, 2\)"):
        open_writer(tmp_path / "s.png", fps=24, sprite_sheet=(0, 2))
    with pytest.raises(InputError, match=r"is 20000x100 pixels, over the limit of 16384"):
        open_writer(tmp_path / "s.png", fps=24, sprite_sheet=(4, 1), size=(5000, 100))
    assert os.listdir(tmp_path) == []


def test_gif_rate_limit(tmp_path):
    with pytest.raises(InputError, match=r"a GIF cannot play faster than 50 fps .* got fps=60"):
        open_writer(tmp_path / "a.gif", fps=60)


@pytest.mark.parametrize("name", FORMATS)
def test_zero_frames_leave_nothing_and_keep_the_old_file(tmp_path, name):
    path = tmp_path / name
    put_old(path)
    with pytest.raises(InputError, match=r"no frames were written; nothing was saved"):
        write_video(path, [], fps=24, **options(name))
    assert_old(path)
    assert leftovers(tmp_path) == []
    (tmp_path / "new").mkdir()
    with pytest.raises(InputError, match=r"no frames were written"):
        write_video(tmp_path / "new" / name, iter([]), fps=24, **options(name))
    assert os.listdir(tmp_path / "new") == []


BAD_FRAMES = [
    (np.zeros((4, 4, 4), np.float32), r"frame 1: expected dtype uint8, got float32"),
    (
        np.zeros((4, 4), np.uint8),
        r"frame 1: expected shape \(H, W, 4\) or \(H, W, 3\), got \(4, 4\)",
    ),
    (np.zeros((4, 4, 2), np.uint8), r"frame 1: expected shape .* got \(4, 4, 2\)"),
    (np.zeros((4, 6, 4), np.uint8), r"frame 1: shape \(4, 6, 4\) differs from the first frame's"),
    (np.zeros((4, 4, 3), np.uint8), r"frame 1: shape \(4, 4, 3\) differs from the first frame's"),
    ([[0]], r"frame 1: expected a numpy array, got list"),
]


@pytest.mark.parametrize("name", FORMATS)
@pytest.mark.parametrize(("bad", "match"), BAD_FRAMES)
def test_inconsistent_frames(tmp_path, name, bad, match):
    path = tmp_path / name
    put_old(path)
    with pytest.raises(InputError, match=match):
        write_video(path, [clip(4, 4, 1)[0], bad], fps=24, **options(name))
    assert_old(path)
    assert leftovers(tmp_path) == []


def test_frame_size_and_channels_checked_against_the_options(tmp_path):
    with pytest.raises(InputError, match=r"frame 0: is 4x4 but the writer was opened for 8x4"):
        write_video(tmp_path / "a.webm", clip(4, 4, 1), fps=24, size=(8, 4))
    rgb = [np.zeros((4, 4, 3), np.uint8)]
    with pytest.raises(InputError, match=r"frame 0: transparent output needs \(H, W, 4\) RGBA"):
        write_video(tmp_path / "a.webm", rgb, fps=24, transparent=True)
    big = [np.zeros((8200, 1, 4), np.uint8)]
    with pytest.raises(InputError, match=r"frame 0 size 1x8200 is over the limit of 8192"):
        write_video(tmp_path / "a.gif", big, fps=24)
    assert os.listdir(tmp_path) == []


def test_sprite_sheet_overflow_writes_nothing(tmp_path):
    path = tmp_path / "sheet.png"
    put_old(path)
    with pytest.raises(InputError, match=r"the 2x2 sprite sheet is full; frame 4 does not fit"):
        write_video(path, clip(4, 4, 5), fps=24, sprite_sheet=(2, 2))
    assert_old(path)
    assert leftovers(tmp_path) == []


def broken(n: int, exc: BaseException):
    yield from clip(6, 4, n)
    raise exc


@pytest.mark.parametrize("name", FORMATS)
@pytest.mark.parametrize("exc", [RuntimeError("renderer died"), KeyboardInterrupt()])
def test_exception_mid_write_keeps_the_old_file(tmp_path, name, exc):
    path = tmp_path / name
    put_old(path)
    with pytest.raises(type(exc)):
        write_video(path, broken(3, exc), fps=24, **options(name))
    assert_old(path)
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("name", FORMATS)
def test_exception_mid_write_into_a_new_name_leaves_nothing(tmp_path, name):
    with pytest.raises(RuntimeError, match="renderer died"):
        write_video(
            tmp_path / name, broken(3, RuntimeError("renderer died")), fps=24, **options(name)
        )
    assert os.listdir(tmp_path) == []


def test_dropped_writer_removes_its_temporary(tmp_path):
    w = open_writer(tmp_path / "a.mp4", fps=24)
    w.write(clip(6, 4, 1)[0])
    assert len(leftovers(tmp_path)) == 1
    del w
    gc.collect()
    assert os.listdir(tmp_path) == []


def test_write_after_close_or_abort(tmp_path):
    w = open_writer(tmp_path / "a.gif", fps=24)
    w.write(clip(6, 4, 1)[0])
    w.close()
    with pytest.raises(InputError, match=r"a\.gif: the writer is closed"):
        w.write(clip(6, 4, 1)[0])
    w2 = open_writer(tmp_path / "b.gif", fps=24)
    w2.abort()
    with pytest.raises(InputError, match=r"b\.gif: the writer was aborted; nothing was written"):
        w2.close()
    assert sorted(os.listdir(tmp_path)) == ["a.gif"]


def test_missing_or_unusable_output_folder(tmp_path):
    with pytest.raises(InputError, match=r"the output folder .*nowhere does not exist"):
        open_writer(tmp_path / "nowhere" / "a.mp4", fps=24)
    (tmp_path / "file").write_bytes(b"")
    with pytest.raises(InputError, match=r"file is not a folder"):
        open_writer(tmp_path / "file" / "a.webm", fps=24)
    (tmp_path / "dir.mp4").mkdir()
    with pytest.raises(InputError, match=r"dir\.mp4: is a folder; give a file name ending in"):
        open_writer(tmp_path / "dir.mp4", fps=24)
    with pytest.raises(InputError, match=r"file: exists and is not a folder"):
        open_writer(tmp_path / "file", fps=24)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(InputError, match=r"cannot write in .*ro: permission denied"):
            open_writer(ro / "a.mp4", fps=24)
    finally:
        ro.chmod(0o700)


def test_overwrite_false(tmp_path):
    path = tmp_path / "a.webm"
    put_old(path)
    with pytest.raises(InputError, match=r"a\.webm: already exists \(pass overwrite=True"):
        open_writer(path, fps=24, overwrite=False)
    w = open_writer(tmp_path / "b.webm", fps=24, overwrite=False)
    w.write(clip(6, 4, 1)[0])
    (tmp_path / "b.webm").write_bytes(OLD)  # appears while encoding
    with pytest.raises(InputError, match=r"b\.webm: already exists"):
        w.close()
    assert_old(tmp_path / "b.webm")
    assert leftovers(tmp_path) == []


def test_png_folder_with_foreign_files_is_refused_and_untouched(tmp_path):
    out = tmp_path / "shots"
    out.mkdir()
    (out / "holiday.jpg").write_bytes(OLD)
    (out / "frame_000000.png").write_bytes(OLD)
    with pytest.raises(InputError, match=r"holds files that are not charanim frames \(holiday"):
        write_video(out, clip(4, 4, 2), fps=24)
    assert sorted(os.listdir(out)) == ["frame_000000.png", "holiday.jpg"]
    assert leftovers(tmp_path) == []


def test_png_folder_overwrite_false(tmp_path):
    out = tmp_path / "frames"
    put_old(out)
    with pytest.raises(InputError, match=r"already holds frames \(pass overwrite=True"):
        open_writer(out, fps=24, overwrite=False)
    assert_old(out)


def test_errors_are_one_family():
    assert issubclass(InputError, CharanimError)


@pytest.mark.parametrize("prefetch", [0, 1, 4])
def test_prefetch_writes_the_same_frames_in_order(tmp_path, prefetch):
    frames = clip(10, 8, 9)
    report = write_video(tmp_path / f"f{prefetch}", iter(frames), fps=24, prefetch=prefetch)
    assert report.n_frames == 9
    from charanim.image import read_image

    for i, frame in enumerate(frames):
        got = read_image(tmp_path / f"f{prefetch}" / f"frame_{i:06d}.png")
        np.testing.assert_array_equal(got[..., :3], frame[..., :3])


def test_prefetch_worker_stops_when_the_writer_fails(tmp_path):
    made = []

    def endless():
        for frame in clip(10, 8, 1000):
            made.append(1)
            yield frame

    def mixed():
        yield clip(10, 8, 1)[0]
        yield np.zeros((3, 3, 4), np.uint8)  # a frame of the wrong size stops the writer
        yield from endless()

    with pytest.raises(InputError, match="frame 1"):
        write_video(tmp_path / "x.gif", mixed(), fps=24, prefetch=4)
    count = len(made)
    assert count < 1000, "the worker must stop rather than render the whole clip"
    assert leftovers(tmp_path) == []
