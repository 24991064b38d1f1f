"""``charanim detect`` and the commands that detect joints when a picture has none."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from charanim import data
from charanim.cli import main
from charanim.joints import read_joints

SKIER = "photo_skier_coco785"


@pytest.fixture
def bare(tmp_path: Path) -> Path:
    """The skier photo alone in a folder: no joints file beside it."""
    path = tmp_path / "skier.jpg"
    shutil.copy(data.character_picture(SKIER), path)
    return path


def test_detect_writes_the_joints_beside_the_picture(bare: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    overlay, mask = bare.with_name("o.png"), bare.with_name("m.png")
    rc = main(["detect", str(bare), "--overlay", str(overlay), "--mask-out", str(mask)])
    out = capsys.readouterr().out
    assert rc == 0
    assert out.startswith("photo path: the pose detector finds an upright person")
    target = bare.with_suffix(".joints.json")
    assert f"joints written to {target}" in out and "charanim edit" in out
    j = read_joints(target)
    assert (j.width, j.height) == (640, 425) and len(j.joints) == 16 and j.confidence
    m = np.asarray(Image.open(mask))
    assert m.shape == (425, 640, 3) and 0.01 < (m[..., 0] > 127).mean() < 0.5
    assert np.asarray(Image.open(overlay)).shape == (425, 640, 3)
    # A second run refuses to replace the file unless asked.
    assert main(["detect", str(bare)]) == 2
    assert "exists: pass --overwrite" in capsys.readouterr().err
    assert main(["detect", str(bare), "--overwrite"]) == 0


def test_detect_json(bare: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out_file = bare.with_name("elsewhere.json")
    assert main(["detect", str(bare), "-o", str(out_file), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["source"] == "photo" and doc["joints_file"] == str(out_file)
    assert doc["person"] == 0 and len(doc["people"]) == 1 and len(doc["box"]) == 4
    assert set(doc["joints"]) == set(doc["confidence"]) and doc["inactive"] == []
    assert not bare.with_suffix(".joints.json").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--box", "1,2,3"], r"--box '1,2,3' is not X0,Y0,X1,Y1"),
        (["--box", "1,2,nan,4"], "the numbers must be finite"),
        (["--person", "-1"], "--person must be 0 or more"),
        (["--person", "3"], r"--person 3: the picture has 1 person\(s\) found"),
    ],
)
def test_detect_bad_arguments(bare: Path, capsys, argv, message) -> None:  # type: ignore[no-untyped-def]
    import re

    assert main(["detect", str(bare), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("charanim: error: ") and re.search(message, err)


def test_detect_no_person_names_the_editor(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "sky.png"
    Image.fromarray(np.full((200, 300, 3), (120, 170, 230), np.uint8)).save(path)
    assert main(["detect", str(path), "--source", "photo"]) == 2
    err = capsys.readouterr().err
    assert f"no person found in {path}" in err and f"`charanim edit {path}`" in err
    assert not path.with_suffix(".joints.json").exists()


def test_animate_of_a_picture_with_nobody_names_the_editor(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    from charanim.cache import cache_root

    path = tmp_path / "sky.png"
    Image.fromarray(np.full((200, 300, 3), (120, 170, 230), np.uint8)).save(path)
    out = tmp_path / "out.mp4"
    assert main(["animate", str(path), "--motion", "wave_hello_fair", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("charanim: error: no joints given for") and "no person found" in err
    assert f"`charanim edit {path}`" in err
    assert not out.exists() and not path.with_suffix(".joints.json").exists()
    assert not cache_root().exists()


def test_fit_detects_the_joints_of_a_bare_photo(bare: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["fit", str(bare), "--motion", "wave_hello_fair", "--json"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)  # stdout stays one JSON object
    # The wave's poses fit the skier only so well: 16.3 px RMS from the hand joints.
    assert doc["rms_px"] < 1.5 * 16.3
    assert "joints: detected by the photo path" in captured.err
    written = bare.with_suffix(".joints.json")
    assert f"written to {written}" in captured.err
    # The second run finds the file and says nothing about detection; --joints still wins.
    assert main(["fit", str(bare), "--motion", "wave_hello_fair", "--json"]) == 0
    assert "detected" not in capsys.readouterr().err
    hand = data.character_joints(SKIER)
    assert main(["fit", str(bare), "--joints", str(hand), "--motion", "wave_hello_fair"]) == 0
    assert "detected" not in capsys.readouterr().err


def test_an_existing_user_file_is_never_replaced(bare: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    # joints.json beside the picture is found (and used), so nothing is detected or written.
    user = bare.with_name("joints.json")
    shutil.copy(data.character_joints(SKIER), user)
    before = user.read_bytes()
    assert main(["fit", str(bare), "--motion", "wave_hello_fair"]) == 0
    assert user.read_bytes() == before and not bare.with_suffix(".joints.json").exists()
