"""Stopping ``charanim animate`` mid-run: Ctrl-C (SIGINT) and SIGTERM print one line, exit
with 130 / 143 and leave no partial output or temporary folder; the temporaries of a run that
was killed outright are swept by the next run of the same output."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from synth import clip, strip_figure

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")


@pytest.fixture(scope="module")
def character_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("char") / "figure"
    strip_figure(clip("walk_cmu131_01"), 0, size=(120, 160)).save(folder)
    return folder


def _env(tmp: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["TMPDIR"] = str(tmp)  # every temporary folder of the run lands here
    env.pop("XDG_RUNTIME_DIR", None)  # so that the renderer makes its own, too
    return env


def _start(character: Path, out: Path, tmp: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "charanim", "animate", str(character)]
    cmd += ["--motion", "walk_cmu131_01", "--in-place", "--keep-heading", "-q"]
    cmd += ["-o", str(out), *extra]
    return subprocess.Popen(
        cmd, env=_env(tmp), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _wait_for_partial(proc: subprocess.Popen, folder: Path, prefix: str) -> Path:
    """The run's hidden temporary, once it holds something (the run is then mid-write)."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        found = [p for p in folder.iterdir() if p.name.startswith(prefix)]
        if found and (found[0].is_file() or any(found[0].iterdir())):
            return found[0]
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the run ended before it could be stopped: {proc.returncode} {err}")
        time.sleep(0.005)
    proc.kill()
    pytest.fail("no partial output appeared")


@pytest.mark.parametrize(
    ("sig", "status", "line", "output"),
    [
        (signal.SIGTERM, 143, "charanim: stopped by SIGTERM", "frames"),
        (signal.SIGINT, 130, "charanim: interrupted", "frames"),
        (signal.SIGTERM, 143, "charanim: stopped by SIGTERM", "walk.gif"),
        (signal.SIGINT, 130, "charanim: interrupted", "walk.gif"),
        (signal.SIGTERM, 143, "charanim: stopped by SIGTERM", "walk.mp4"),
    ],
)
def test_a_stopped_run_leaves_nothing_behind(character_dir, tmp_path, sig, status, line, output):
    work, tmp = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    out = work / output
    proc = _start(character_dir, out, tmp)
    partial = _wait_for_partial(proc, work, f".{out.stem}.partial-{proc.pid}")
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    assert err.strip().splitlines() == [line]
    assert not partial.exists()
    assert list(work.iterdir()) == []  # no output, no temporary beside it
    assert list(tmp.iterdir()) == []  # no temporary folder


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_the_next_run_sweeps_what_a_killed_run_left(character_dir, tmp_path):
    work, tmp = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    dead = _dead_pid()
    stale_gif = work / f".walk.partial-{dead}.gif"
    stale_gif.write_bytes(b"GIF89a half")
    stale_frames = work / f".frames.partial-{dead}"
    stale_frames.mkdir()
    (stale_frames / "frame_000000.png").write_bytes(b"half")
    stale_rig = work / f".rig.json.partial-{dead}"
    stale_rig.write_text('{"format"')
    # A run that still goes on (this test's own process) keeps its temporary.
    alive = work / f".walk.partial-{os.getpid()}.gif"
    alive.write_bytes(b"in use")
    other = work / f".notes.partial-{dead}.txt"  # not a temporary of these outputs
    other.write_text("x")
    for output, extra in (("walk.gif", ["--export-rig", str(work / "rig.json")]), ("frames", [])):
        proc = _start(character_dir, work / output, tmp, "--frames", "0:3", *extra)
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    assert not stale_gif.exists() and not stale_frames.exists() and not stale_rig.exists()
    assert alive.read_bytes() == b"in use" and other.exists()
    assert (work / "walk.gif").is_file() and len(list((work / "frames").iterdir())) == 3
