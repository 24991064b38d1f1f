"""``_fs.sweep_partials``: what a killed writer left beside an output goes, what a live one
is writing stays unless the caller knows every writer has ended, and nothing else is touched."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from charanim._fs import sweep_partials


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _layout(tmp_path: Path, dead: int) -> dict[str, Path]:
    final = tmp_path / "walk.mp4"
    live = tmp_path / f".walk.mp4.partial-{os.getpid()}.mp4"
    gone = tmp_path / f".walk.partial-{dead}.mp4"
    frames = tmp_path / f".walk.mp4.partial-{dead}"
    frames.mkdir()
    (frames / "frame_000000.png").write_bytes(b"png")
    other = tmp_path / f".run.mp4.partial-{dead}.mp4"  # another output's temporary
    mine = tmp_path / "walk.partial-notes.txt"  # a user's file, not hidden
    for p in (final, live, gone, other, mine):
        p.write_bytes(b"x")
    return {
        "final": final,
        "live": live,
        "gone": gone,
        "frames": frames,
        "other": other,
        "mine": mine,
    }


def test_a_dead_writers_temporaries_go_a_live_ones_stay(tmp_path: Path) -> None:
    f = _layout(tmp_path, _dead_pid())
    removed = sweep_partials(f["final"])
    assert sorted(removed) == sorted([f["gone"], f["frames"]])
    assert f["live"].exists() and f["final"].exists()
    assert f["other"].exists() and f["mine"].exists()


def test_writers_ended_sweeps_every_temporary_of_that_output_only(tmp_path: Path) -> None:
    f = _layout(tmp_path, _dead_pid())
    removed = sweep_partials(f["final"], writers_ended=True)
    assert sorted(removed) == sorted([f["live"], f["gone"], f["frames"]])
    assert f["final"].read_bytes() == b"x"
    assert f["other"].exists() and f["mine"].exists()


def test_a_folder_holding_a_subfolder_is_left(tmp_path: Path) -> None:
    final = tmp_path / "frames"
    odd = tmp_path / f".frames.partial-{_dead_pid()}"
    (odd / "sub").mkdir(parents=True)
    assert sweep_partials(final, writers_ended=True) == []
    assert odd.is_dir()
