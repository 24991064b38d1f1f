"""The cache of prepared characters: a bare picture animated twice is prepared once."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

import charanim.prepare
from charanim import data
from charanim.cache import cache_root, character_key, code_digest
from charanim.cli import main
from charanim.image import read_image
from charanim.joints import Joints2D, read_joints

SKIER = "photo_skier_coco785"
CLIP = "wave_hello_fair"


def test_cache_root_follows_xdg_and_home(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.delenv("CHARANIM_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_root() == tmp_path / "xdg" / "charanim" / "characters"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/ignored")  # the spec: only absolute paths
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_root() == tmp_path / "home" / ".cache" / "charanim" / "characters"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_root() == tmp_path / "home" / ".cache" / "charanim" / "characters"


def test_the_key_covers_picture_joints_clip_mask_and_options(tmp_path: Path) -> None:
    picture = tmp_path / "p.png"
    shutil.copy(data.character_picture(SKIER), picture)
    clip = data.motion_path(CLIP)
    joints = read_joints(data.character_joints(SKIER))
    base = character_key(picture, joints, clip, options={"template": None})
    assert base == character_key(picture, joints, clip, options={"template": None})
    moved = dict(joints.joints)
    x, y = moved["l_wrist"]
    moved["l_wrist"] = (x + 0.5, y)
    other_joints = Joints2D(joints.width, joints.height, moved)
    mask = np.zeros((joints.height, joints.width), np.uint8)
    changed = [
        character_key(picture, other_joints, clip, options={"template": None}),
        character_key(
            picture, joints, data.motion_path("zombie_walk_fair"), options={"template": None}
        ),
        character_key(picture, joints, clip, mask=mask, options={"template": None}),
        character_key(picture, joints, clip, options={"template": "front"}),
    ]
    picture.write_bytes(picture.read_bytes() + b"\0")  # one more byte: another picture
    changed.append(character_key(picture, joints, clip, options={"template": None}))
    assert len({base, *changed}) == 1 + len(changed)


def test_the_code_digest_changes_with_the_code(tmp_path: Path) -> None:
    """A character prepared by other code is not taken from the cache: the key's code part
    follows every module's path, size and modification time, and nothing else."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "b.py").write_text("y = 2\n")
    (pkg / "notes.txt").write_text("not code")
    first = code_digest(pkg)
    assert code_digest(pkg) == first and len(first) == 64
    (pkg / "notes.txt").write_text("still not code")
    assert code_digest(pkg) == first
    st = (pkg / "sub" / "b.py").stat()
    (pkg / "sub" / "b.py").write_text("y = 3\n")  # same size, later
    os.utime(pkg / "sub" / "b.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    edited = code_digest(pkg)
    (pkg / "c.py").write_text("")
    assert len({first, edited, code_digest(pkg)}) == 3
    assert code_digest() == code_digest()  # the installed package's, computed once


@pytest.fixture
def bare(tmp_path: Path) -> Path:
    out = tmp_path / "skier.jpg"
    shutil.copy(data.character_picture(SKIER), out)
    return out


def _animate(bare: Path, out: Path, *extra: str) -> None:
    argv = ["animate", str(bare), "--motion", CLIP, "--frames", "0:40:20", "-o", f"{out}/"]
    assert main([*argv, *extra]) == 0


def _frames(folder: Path) -> list[np.ndarray]:
    return [read_image(p) for p in sorted(folder.glob("*.png"))]


class _Prepared(Exception):
    pass


def _forbid_prepare(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    def refuse(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise _Prepared

    monkeypatch.setattr(charanim.prepare, "prepare_character", refuse)


@pytest.mark.slow
def test_a_second_animate_takes_the_cached_character(
    bare: Path, tmp_path: Path, capsys, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    _animate(bare, tmp_path / "first")
    err = capsys.readouterr().err
    assert "joints: detected by the photo path" in err
    assert f"prepared character cached in {cache_root()}" in err
    entries = list(cache_root().iterdir())
    assert len(entries) == 1

    _forbid_prepare(monkeypatch)  # the second run must not prepare (nor detect: joints found)
    _animate(bare, tmp_path / "second")
    err = capsys.readouterr().err
    assert f"prepared character from the cache {entries[0]}" in err and "detected" not in err
    first, second = _frames(tmp_path / "first"), _frames(tmp_path / "second")
    assert len(first) == len(second) == 2
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)

    # A changed option that changes the character misses the cache; --no-cache skips it.
    with pytest.raises(_Prepared):
        _animate(bare, tmp_path / "third", "--up-axis", "z")
    with pytest.raises(_Prepared):
        _animate(bare, tmp_path / "fourth", "--no-cache")
    # ... while one that only changes the rendering keeps it.
    _animate(bare, tmp_path / "fifth", "--size", "0.5")
    assert "from the cache" in capsys.readouterr().err


@pytest.mark.slow
def test_a_corrupt_cache_entry_is_prepared_again(bare: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    _animate(bare, tmp_path / "first")
    (entry,) = list(cache_root().iterdir())
    (entry / "mesh.npz").write_bytes(b"not an npz")
    capsys.readouterr()
    _animate(bare, tmp_path / "second")
    err = capsys.readouterr().err
    assert f"the cached character {entry} is unreadable" in err
    assert f"prepared character cached in {entry}" in err
    for a, b in zip(_frames(tmp_path / "first"), _frames(tmp_path / "second"), strict=True):
        np.testing.assert_array_equal(a, b)
    # A cache entry that is a stray file, not a folder, is replaced too.
    shutil.rmtree(entry)
    entry.write_text("junk")
    _animate(bare, tmp_path / "third")
    assert (entry / "manifest.json").is_file()


@pytest.mark.slow
def test_prepare_shares_the_cache_and_no_cache_skips_it(
    bare: Path, tmp_path: Path, capsys, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    _animate(bare, tmp_path / "frames")
    capsys.readouterr()
    _forbid_prepare(monkeypatch)
    argv = ["prepare", str(bare), "--motion", CLIP, "--no-progress", "-o"]
    assert main([*argv, str(tmp_path / "c")]) == 0
    captured = capsys.readouterr()
    assert (
        "from the cache" in captured.err and f"character saved to {tmp_path / 'c'}" in captured.out
    )
    with pytest.raises(_Prepared):
        main([*argv, str(tmp_path / "d"), "--no-cache"])


def test_a_missing_mask_is_reported_not_hashed(bare: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    argv = ["animate", str(bare), "--motion", CLIP, "--mask", str(tmp_path / "none.png")]
    assert main([*argv, "-o", str(tmp_path / "out.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == err.count("charanim: ") and "none.png" in err
    assert not (tmp_path / "out.mp4").exists()
