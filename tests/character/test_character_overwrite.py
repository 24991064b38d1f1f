"""Replacing a saved character (``prepare --overwrite``) replaces only charanim's own files:
what the user kept in the folder survives, a file that a new character could be saved under
is refused, and the temporaries of a killed save are swept by the next one."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from character_synth import make_character

from charanim.character import character_files, load_character, save_character
from charanim.errors import InputError


@pytest.fixture
def saved(tmp_path: Path) -> Path:
    folder = tmp_path / "hero"
    save_character(make_character(seed=1), folder)
    return folder


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_overwrite_keeps_the_users_files(saved: Path) -> None:
    (saved / "notes.txt").write_text("my notes")
    (saved / "renders").mkdir()
    (saved / "renders" / "walk.gif").write_bytes(b"GIF89a")
    other = make_character(seed=5)
    save_character(other, saved, overwrite=True)
    assert (saved / "notes.txt").read_text() == "my notes"
    assert (saved / "renders" / "walk.gif").read_bytes() == b"GIF89a"
    assert np.array_equal(load_character(saved).textures[0], other.textures[0])
    # Nothing is left beside the folder (no hidden old copy, no temporary).
    assert sorted(p.name for p in saved.parent.iterdir()) == ["hero"]


def test_overwrite_refuses_a_foreign_file_under_a_name_charanim_writes(saved: Path) -> None:
    (saved / "layer_7.png").write_bytes(b"mine")  # the manifest names layers 0 and 1 only
    before = {p.name: p.read_bytes() for p in saved.iterdir()}
    with pytest.raises(InputError, match=r"layer_7.png: the saved character does not use it"):
        save_character(make_character(seed=5), saved, overwrite=True)
    assert {p.name: p.read_bytes() for p in saved.iterdir()} == before


def test_character_files_are_the_manifest_and_what_it_names(saved: Path) -> None:
    (saved / "notes.txt").write_text("x")
    names = [p.name for p in character_files(saved)]
    assert names == ["background.png", "layer_0.png", "layer_1.png", "manifest.json", "mesh.npz"]
    doc = json.loads((saved / "manifest.json").read_text())
    doc["layers"][1]["texture"] = "arm.png"
    (saved / "manifest.json").write_text(json.dumps(doc))
    (saved / "arm.png").write_bytes(b"x")
    assert "arm.png" in [p.name for p in character_files(saved)]
    # Unreadable manifest: every file under a name charanim writes.
    for broken in ("{broken", "[" * 100_000, '{"layers": 3}', '{"layers": {"a": 1}}'):
        (saved / "manifest.json").write_text(broken)
        assert [p.name for p in character_files(saved)] == names, broken[:20]


def test_a_killed_saves_temporary_is_swept(saved: Path) -> None:
    pid = _dead_pid()
    stale = saved.parent / f".hero.partial-{pid}.k2j3.tmp"
    stale.mkdir()
    (stale / "layer_0.png").write_bytes(b"half")
    alive = saved.parent / ".hero.partial-1.x.tmp"  # pid 1 runs: not ours to remove
    alive.mkdir()
    save_character(make_character(seed=5), saved, overwrite=True)
    assert not stale.exists()
    assert alive.is_dir()
