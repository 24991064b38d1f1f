"""``charanim prepare``: arguments, AnimatedDrawings folders, bundled names, safe output."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from character_synth import make_character
from PIL import Image

from charanim import data
from charanim.character import is_character_folder, load_character
from charanim.cli import build_parser, main
from charanim.commands.prepare import resolve_inputs, timings_table

CLIP = "walk_cmu131_01"


@pytest.fixture
def fake_prepare(monkeypatch):
    """Replace the pipeline by one returning a synthetic character; records the calls."""
    import charanim.prepare

    calls = []

    def fake(picture, joints, motion, **options):
        calls.append((picture, joints, motion, options))
        return make_character()

    monkeypatch.setattr(charanim.prepare, "prepare_character", fake)
    return calls


@pytest.fixture
def drawing(tmp_path: Path) -> Path:
    """A copy of a bundled AnimatedDrawings folder (only its three files)."""
    folder = tmp_path / "drawing"
    folder.mkdir()
    for name in ("texture.png", "mask.png", "char_cfg.yaml"):
        shutil.copy(data.character_dir("ad_char2") / name, folder / name)
    return folder


def test_prepare_an_animated_drawings_folder_end_to_end(tmp_path, drawing, capsys) -> None:
    out = tmp_path / "out"
    out.mkdir()
    before = sorted(p.name for p in tmp_path.iterdir())
    rc = main(
        ["prepare", str(drawing), "--motion", CLIP, "-o", str(out / "hero"), "-v", "--no-progress"]
    )
    assert rc == 0
    printed = capsys.readouterr().out
    assert f"character saved to {out / 'hero'}" in printed
    assert "time per step:" in printed and "total" in printed
    assert all(f"  {step} " in printed for step in ("read", "camera", "shape", "textures", "save"))
    c = load_character(out / "hero")
    assert (c.width, c.height) == (333, 392)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert [p.name for p in out.iterdir()] == ["hero"]
    assert sorted(p.name for p in drawing.iterdir()) == ["char_cfg.yaml", "mask.png", "texture.png"]


def test_folder_inputs(drawing) -> None:
    inputs = resolve_inputs(str(drawing), None, None)
    assert inputs.source == "animated-drawings"
    assert inputs.picture == drawing / "texture.png" and inputs.mask == drawing / "mask.png"
    assert (inputs.joints.width, inputs.joints.height) == (333, 392)


def test_bundled_names(fake_prepare) -> None:
    ad = resolve_inputs("ad_char1", None, None)
    assert ad.source == "animated-drawings" and ad.mask is not None
    photo = resolve_inputs("photo_skier_coco785", None, None)
    assert photo.source == "bundled" and photo.mask is None
    assert photo.picture == data.character_picture("photo_skier_coco785")
    assert (photo.joints.width, photo.joints.height) == (640, 425)


def test_a_picture_with_joints_beside_it(tmp_path) -> None:
    src = data.character_dir("photo_skier_coco785")
    shutil.copy(data.character_picture("photo_skier_coco785"), tmp_path / "skier.jpg")
    shutil.copy(src / "joints.json", tmp_path / "skier.joints.json")
    inputs = resolve_inputs(str(tmp_path / "skier.jpg"), None, str(tmp_path / "m.png"))
    assert inputs.source == "picture" and inputs.mask == tmp_path / "m.png"
    assert inputs.joints.width == 640


def test_options_reach_the_pipeline(tmp_path, fake_prepare, capsys) -> None:
    rc = main(
        [
            "prepare",
            "ad_char1",
            "--motion",
            CLIP,
            "--template",
            "side",
            "--fov",
            "30",
            "--limb-layers",
            "none",
            "--mask",
            str(tmp_path / "m.png"),
            "--debug",
            str(tmp_path / "dbg"),
            "--no-progress",
            "-o",
            str(tmp_path / "c"),
        ]
    )
    assert rc == 0
    [(picture, joints, motion, options)] = fake_prepare
    assert picture.name == "texture.png" and motion.name == CLIP and joints.width == 508
    assert options == {
        "mask": tmp_path / "m.png",
        "template": "side",
        "fov_deg": 30.0,
        "limb_layers": "none",
        "progress": False,
        "debug_dir": str(tmp_path / "dbg"),
    }
    assert is_character_folder(tmp_path / "c")
    assert "time per step" not in capsys.readouterr().out


def test_existing_output_is_refused_before_the_slow_steps(tmp_path, fake_prepare, capsys) -> None:
    args = ["prepare", "ad_char1", "--motion", CLIP, "-o", str(tmp_path / "c")]
    assert main(args) == 0
    before = (tmp_path / "c" / "layer_0.png").read_bytes()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "charanim: error:" in err and "a character is already saved there" in err
    assert len(fake_prepare) == 1  # the second run stopped before preparing
    assert (tmp_path / "c" / "layer_0.png").read_bytes() == before
    assert main([*args, "--overwrite"]) == 0
    assert len(fake_prepare) == 1  # the first run's character, from the cache
    assert main([*args, "--overwrite", "--no-cache"]) == 0
    assert len(fake_prepare) == 2


def test_output_folder_that_is_not_a_character(tmp_path, fake_prepare, capsys) -> None:
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "thesis.tex").write_text("keep")
    rc = main(
        ["prepare", "ad_char1", "--motion", CLIP, "-o", str(tmp_path / "docs"), "--overwrite"]
    )
    assert rc == 2 and "is not a charanim character folder" in capsys.readouterr().err
    assert (tmp_path / "docs" / "thesis.tex").read_text() == "keep" and not fake_prepare


@pytest.mark.parametrize(
    "argv, message",
    [
        (["nothing.png"], r"nothing\.png: no such picture file"),
        (["ad_char1", "--joints", "nothing.json"], r"nothing\.json: cannot read"),
        (["ad_char1", "--motion", "nothing.bvh"], r"nothing\.bvh"),
    ],
)
def test_errors_are_messages(tmp_path, fake_prepare, capsys, argv, message) -> None:
    import re

    if "--motion" not in argv:
        argv = [*argv, "--motion", CLIP]
    rc = main(["prepare", *argv, "-o", str(tmp_path / "c")])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("charanim: error: ") and re.search(message, err)
    assert not fake_prepare and not (tmp_path / "c").exists()


def test_a_picture_without_joints(tmp_path, fake_prepare, capsys) -> None:
    Image.fromarray(np.zeros((20, 30, 3), np.uint8)).save(tmp_path / "p.png")
    rc = main(["prepare", str(tmp_path / "p.png"), "--motion", CLIP, "-o", str(tmp_path / "c")])
    err = capsys.readouterr().err
    assert rc == 2 and "no joints given for" in err and "--joints FILE" in err


def test_a_folder_that_is_not_an_animated_drawing(tmp_path, drawing, capsys) -> None:
    (drawing / "mask.png").unlink()
    rc = main(["prepare", str(drawing), "--motion", CLIP, "-o", str(tmp_path / "c")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "not an AnimatedDrawings character folder (missing mask.png; it needs" in err


def test_a_mask_of_another_size_is_an_error(tmp_path, drawing, capsys) -> None:
    Image.fromarray(np.zeros((10, 10), np.uint8)).save(tmp_path / "m.png")
    args = ["prepare", str(drawing), "--motion", CLIP, "--mask", str(tmp_path / "m.png")]
    assert main([*args, "-o", str(tmp_path / "c")]) == 2
    assert "mask is 10x10 but the picture is 333x392" in capsys.readouterr().err


@pytest.mark.parametrize("missing", ["--motion", "-o"])
def test_required_arguments(tmp_path, missing, capsys) -> None:
    argv = {"--motion": CLIP, "-o": str(tmp_path / "c")}
    argv.pop(missing)
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["prepare", "ad_char1", *[x for kv in argv.items() for x in kv]])
    assert exc.value.code == 2
    assert "the following arguments are required" in capsys.readouterr().err


def test_template_choices(capsys) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["prepare", "x", "--motion", CLIP, "-o", "c", "--template", "q"])
    assert "invalid choice: 'q'" in capsys.readouterr().err


def test_timings_table() -> None:
    text = timings_table({"read": 0.25, "shape": 1.5})
    assert text.splitlines() == [
        "time per step:",
        "  read      0.250 s",
        "  shape     1.500 s",
        "  total     1.750 s",
    ]


def test_pipeline_warnings_read_as_the_commands(tmp_path, monkeypatch, capsys) -> None:
    import logging

    import charanim.prepare

    def warn(*args, **kwargs):
        logging.getLogger("charanim.prepare").warning("the camera fit did not converge")
        return make_character()

    monkeypatch.setattr(charanim.prepare, "prepare_character", warn)
    assert main(["prepare", "ad_char1", "--motion", CLIP, "-o", str(tmp_path / "c")]) == 0
    err = capsys.readouterr().err
    assert "charanim: warning: the camera fit did not converge" in err
    assert not logging.getLogger("charanim.prepare").handlers
