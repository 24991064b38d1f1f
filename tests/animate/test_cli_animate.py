"""``charanim animate`` on a saved synthetic character: outputs and pinned errors."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from synth import clip, strip_figure

from charanim.animate import animate
from charanim.cli import main
from charanim.image import read_image


@pytest.fixture(scope="module")
def character_dir(tmp_path_factory):
    char = strip_figure(clip("walk_cmu131_01"), 0, size=(120, 160))
    folder = tmp_path_factory.mktemp("char") / "figure"
    char.save(folder)
    return folder, char


def run(args, capsys):
    code = main([str(a) for a in args])
    return code, capsys.readouterr()


def test_png_folder_holds_exactly_the_selected_clip_frames(character_dir, tmp_path, capsys):
    folder, char = character_dir
    out = tmp_path / "frames"
    code, io = run(
        [
            "animate",
            folder,
            "--motion",
            "walk_cmu131_01",
            "-o",
            f"{out}/",
            "--frames",
            "10:50:5",
            "--backend",
            "cpu",
            "--no-anchor",
            "-q",
        ],
        capsys,
    )
    assert code == 0, io.err
    files = sorted(out.glob("*.png"))
    assert len(files) == 8
    want = list(
        animate(
            char, clip("walk_cmu131_01"), frames="10:50:5", fps="clip", anchor=False, backend="cpu"
        )
    )
    for f, w in zip(files, want, strict=True):
        np.testing.assert_array_equal(read_image(f)[..., :3], w[..., :3])


def test_gif_rig_and_sheet(character_dir, tmp_path, capsys):
    folder, _ = character_dir
    gif, rig = tmp_path / "a.gif", tmp_path / "a.json"
    code, io = run(
        [
            "animate",
            folder,
            "--motion",
            "jump_fair",
            "-o",
            gif,
            "--frames",
            "0:60",
            "--fps",
            "10",
            "--size",
            "0.5",
            "--export-rig",
            rig,
            "--blend-in",
            "0.2",
            "--in-place",
            "--keep-heading",
            "--transparent",
        ],
        capsys,
    )
    assert code == 0, io.err
    assert gif.is_file() and "frames" in io.out
    doc = json.loads(rig.read_text())
    assert doc["format"] == "charanim.rig/1" and doc["fps"] == pytest.approx(10.0)
    assert len(doc["frames"]) == 5  # 60 frames of a 120-fps clip = 0.5 s at 10 fps
    sheet = tmp_path / "sheet.png"
    code, io = run(
        [
            "animate",
            folder,
            "--motion",
            "wave_hello_fair",
            "-o",
            sheet,
            "--frames",
            "0:8",
            "--fps",
            "30",
            "--sprite-sheet",
            "4x2",
            "-q",
        ],
        capsys,
    )
    assert code == 0, io.err
    assert read_image(sheet).shape[:2] == (2 * 160, 4 * 120)


NO_LEGS = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.033333
0 0 0 0 0 0 0 0 0
0 0 0 0 0 0 0 0 0
"""


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--frames", "a:b"], r"frames 'a:b' is not START:STOP\[:STEP\]"),
        (["--frames", "30:10"], r"frames 30:10 select no frame"),
        (["--fps", "0"], r"--fps must be positive, got 0"),
        (["--size", "big"], r"size 'big' is neither WIDTHxHEIGHT"),
        (["--size", "0x100"], r"size must be positive, got 0x100"),
        (["--blend-in", "-2"], r"--blend-in must be zero or more seconds"),
        (["--sprite-sheet", "4x2"], r"--sprite-sheet needs an -o OUT.png"),
    ],
)
def test_bad_flags(character_dir, tmp_path, capsys, extra, message):
    folder, _ = character_dir
    code, io = run(
        ["animate", folder, "--motion", "walk_cmu131_01", "-o", tmp_path / "o.mp4", *extra],
        capsys,
    )
    assert code == 2
    assert io.err.startswith("charanim: error: ")
    assert re.search(message, io.err), io.err


def test_clip_without_a_needed_joint(character_dir, tmp_path, capsys):
    folder, _ = character_dir
    bvh = tmp_path / "no_legs.bvh"
    bvh.write_text(NO_LEGS)
    code, io = run(["animate", folder, "--motion", bvh, "-o", tmp_path / "o.gif"], capsys)
    assert code == 2
    assert io.err.startswith("charanim: error: no_legs.bvh: cannot map canonical joint(s) ")
    assert "l_knee" in io.err and "pass a mapping file" in io.err


def test_nothing_to_write_and_missing_character(tmp_path, capsys):
    code, io = run(["animate", tmp_path / "nope.png", "--motion", "walk_cmu131_01"], capsys)
    assert code == 2 and "nothing to write" in io.err
    code, io = run(
        ["animate", tmp_path / "nope.png", "--motion", "walk_cmu131_01", "-o", "x.gif"], capsys
    )
    assert code == 2 and "no character or picture at" in io.err
    code, io = run(["animate", tmp_path, "--motion", "walk_cmu131_01", "-o", "x.gif"], capsys)
    assert code == 2 and "neither a saved character" in io.err


def test_demo_end_to_end(tmp_path, capsys):
    """The README's first command: the bundled character prepared in memory, then animated."""
    out = tmp_path / "demo.gif"
    code, io = run(["demo", "-o", out, "--frames", "0:6", "--size", "0.25"], capsys)
    assert code == 0, io.err
    assert out.is_file() and "6 frames" in io.out


def test_animate_a_bundled_picture(tmp_path, capsys):
    out = tmp_path / "frames"
    code, io = run(
        [
            "animate",
            "ad_char2",
            "--motion",
            "wave_hello_fair",
            "-o",
            f"{out}/",
            "--frames",
            "0:40:20",
            "-q",
        ],
        capsys,
    )
    assert code == 0, io.err
    assert len(list(out.glob("*.png"))) == 2


def test_preset_and_no_untangle_reach_the_writer_and_the_deformer(character_dir, tmp_path, capsys):
    folder, _ = character_dir
    out = tmp_path / "o.mp4"
    args = ["animate", folder, "--motion", "walk_cmu131_01", "--frames", "0:8", "-q"]
    code, io = run([*args, "--preset", "ultrafast", "--no-untangle", "-o", out], capsys)
    assert code == 0, io.err
    import av

    with av.open(str(out)) as c:
        assert sum(1 for _ in c.decode(video=0)) > 0
    with pytest.raises(SystemExit) as exit_info:
        run([*args, "--preset", "quick", "-o", out], capsys)
    assert exit_info.value.code == 2 and "invalid choice: 'quick'" in capsys.readouterr().err
    code, io = run([*args, "--preset", "fast", "-o", tmp_path / "o.webm"], capsys)
    assert code == 2 and "needs .mp4" in io.err


def test_mp4_takes_the_renderers_planes_and_the_bar_counts_every_frame(
    character_dir, tmp_path, capsys, monkeypatch
):
    import tqdm

    import charanim.commands.animate as command
    from charanim import video

    def refuse(self, frame):
        raise AssertionError("an opaque MP4 of even size was sent RGBA frames")

    counts = []

    class Bar(tqdm.tqdm):
        def close(self):
            counts.append((self.n, self.total))
            super().close()

    monkeypatch.setattr(video.FrameWriter, "write", refuse)
    monkeypatch.setattr(command, "_show_progress", lambda quiet: True)
    monkeypatch.setattr(tqdm, "tqdm", Bar)
    folder, _ = character_dir
    out = tmp_path / "o.mp4"
    args = ["animate", folder, "--motion", "walk_cmu131_01", "--frames", "0:48", "-o", out]
    code, io = run(args, capsys)
    assert code == 0, io.err
    assert counts and set(counts) == {(12, 12)}  # 48 clip frames at 120 fps are 12 at 30
    assert "12 frames, 120x160" in io.out


def test_feet_flag_reaches_the_targets(character_dir, tmp_path, capsys):
    """``--feet`` turns the foot frames on: on the walk, which turns, the frames drawn with
    it differ from ``--no-feet``'s, the start frame does not (a foot frame starts as the
    shin's), and the pixels that change lie in the lower part of the figure (the feet, and the
    legs the least-squares fit pulls along). This figure has the front template: by default
    its feet ride the shins."""
    folder, _ = character_dir
    base = ["animate", folder, "--motion", "walk_cmu131_01", "--frames", "0:601:300", "-q"]
    base += ["--transparent", "--framing", "picture"]  # one window for both
    frames = {}
    for tag, extra in (("shins", ["--no-feet"]), ("feet", ["--feet"]), ("default", [])):
        out = tmp_path / tag
        code, io = run([*base, *extra, "-o", out], capsys)
        assert code == 0, io.err
        frames[tag] = [read_image(p) for p in sorted(out.glob("*.png"))]
    shins, feet = frames["shins"], frames["feet"]
    assert len(shins) == len(feet) == 3
    for a, b in zip(frames["default"], shins, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(shins[0], feet[0])
    diff = np.abs(shins[-1].astype(int) - feet[-1].astype(int)).max(axis=-1) > 0
    assert diff.any()
    rows = np.flatnonzero(diff.any(axis=1))
    ys = np.flatnonzero((shins[-1][..., 3] > 0).any(axis=1))
    assert rows.mean() > ys.min() + 0.5 * (ys.max() - ys.min()), (rows, ys)


def test_no_bar_and_no_tqdm_without_a_terminal(character_dir, tmp_path):
    # stderr is not a terminal here: no bar is drawn, and tqdm is not even imported.
    import subprocess
    import sys

    folder, _ = character_dir
    out = tmp_path / "o.mp4"
    code = (
        "import sys; from charanim.cli import main; "
        f"rc = main(['animate', {str(folder)!r}, '--motion', 'walk_cmu131_01', "
        f"'--frames', '0:24', '-o', {str(out)!r}]); "
        "print('tqdm' in sys.modules, rc)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split()[-2:] == ["False", "0"], done.stdout
    assert "frame/s" not in done.stderr and "%|" not in done.stderr, done.stderr
    assert out.is_file()
