"""write_joints interrupted: Ctrl-C or an error mid-write leaves the old file and no
temporary; a writer killed outright (SIGKILL) leaves its ``.NAME.partial-PID.tmp``, which the
next write of the same file removes, touching nothing else."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import charanim
from charanim.joints import Joints2D, read_joints, write_joints

OLD = Joints2D(100, 80, {"pelvis": (50.0, 40.0), "head": (50.0, 10.0)})
NEW = OLD.with_joint("head", (55.0, 12.0))

# A writer that stops for good once its temporary holds the whole document (before the
# rename), so that the test can kill it there.
_KILLED_WRITER = """
import os, sys, time
from charanim.joints import Joints2D, write_joints
def stall(fd):
    print("written", flush=True)
    time.sleep(600)
os.fsync = stall
write_joints(sys.argv[1], Joints2D(100, 80, {"pelvis": (1.0, 2.0)}), overwrite=True)
"""


def _dead_pid() -> int:
    """The id of a process that has ended."""
    proc = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    return int(proc.stdout)


def _names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.skipif(os.name != "posix", reason="SIGKILL and process ids are POSIX")
def test_a_killed_writers_temporary_is_swept_by_the_next_write(tmp_path: Path) -> None:
    path = write_joints(tmp_path / "j.json", OLD)
    (tmp_path / "notes.txt").write_text("keep me")
    env = {**os.environ, "PYTHONPATH": str(Path(charanim.__file__).parents[1])}
    with subprocess.Popen(
        [sys.executable, "-c", _KILLED_WRITER, str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    ) as proc:
        line = proc.stdout.readline()
        if line != "written\n":
            proc.kill()
            pytest.fail(f"the writer did not get to the rename: {proc.communicate()[1]}")
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    left = f".j.json.partial-{proc.pid}.tmp"
    assert _names(tmp_path) == sorted([left, "j.json", "notes.txt"])
    assert read_joints(path) == OLD  # the rename never happened: the old file is whole

    write_joints(path, NEW, overwrite=True)
    assert _names(tmp_path) == ["j.json", "notes.txt"]
    assert read_joints(path) == NEW
    assert (tmp_path / "notes.txt").read_text() == "keep me"


def test_ctrl_c_mid_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch) -> None:
    path = write_joints(tmp_path / "j.json", OLD)

    def interrupted(fd: int) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_joints(path, NEW, overwrite=True)
    assert _names(tmp_path) == ["j.json"]
    assert read_joints(path) == OLD


@pytest.mark.skipif(os.name != "posix", reason="process ids are POSIX")
def test_the_sweep_removes_only_dead_writers_temporaries_of_that_file(tmp_path: Path) -> None:
    dead, alive = _dead_pid(), os.getppid()
    keep = [
        f".j.json.partial-{alive}.tmp",  # a writer that still runs
        f".other.json.partial-{dead}.tmp",  # another file's
        f".j.json.partial-x{dead}.tmp",
        "j.json.bak",
    ]
    gone = [f".j.json.partial-{dead}.tmp", f".j.json.partial-{dead}-3.tmp"]
    for name in keep + gone:
        (tmp_path / name).write_text("x")
    # A folder that holds a folder is no temporary of a writer.
    (tmp_path / f".j.json.partial-{dead}-4.tmp" / "mine").mkdir(parents=True)
    keep.append(f".j.json.partial-{dead}-4.tmp")
    write_joints(tmp_path / "j.json", NEW)
    assert _names(tmp_path) == sorted([*keep, "j.json"])
    assert read_joints(tmp_path / "j.json") == NEW


def test_a_leftover_of_this_process_does_not_block_the_write(tmp_path: Path) -> None:
    (tmp_path / f".j.json.partial-{os.getpid()}.tmp").write_text("x")
    write_joints(tmp_path / "j.json", NEW)
    assert read_joints(tmp_path / "j.json") == NEW
    assert _names(tmp_path) == sorted([f".j.json.partial-{os.getpid()}.tmp", "j.json"])
