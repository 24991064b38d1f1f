"""Every script of examples/ runs, on small frame ranges, and writes what it says."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import av
import numpy as np
import pytest
from PIL import Image

from charanim import data
from charanim.image import read_image
from charanim.rig import read_rig

EXAMPLES = Path(__file__).parents[2] / "examples"


def example(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def frames_of(path: Path) -> list[np.ndarray]:
    with av.open(str(path)) as container:
        return [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]


def test_every_example_is_tested():
    tested = {"photo_two_clips", "scene_three_characters", "sprite_sheet", "every_picture"}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    """ad_char2 and ad_char4 prepared once and saved (the examples take saved folders)."""
    import charanim

    root = tmp_path_factory.mktemp("prepared")
    for name in ("ad_char2", "ad_char4"):
        charanim.prepare(name, motion="walk_cmu131_01", progress=False).save(root / name)
    return root


def test_a_photo_with_two_clips(tmp_path, capsys):
    out = tmp_path / "out"
    written = example("photo_two_clips").main(
        ["-o", str(out), "--frames", "0:16:4", "--size", "0.25", "--backend", "cpu"]
    )
    assert [p.name for p in written] == ["walk_cmu131_01.mp4", "wave_hello_fair.mp4"]
    assert (out / "person" / "manifest.json").is_file()
    for path in written:
        frames = frames_of(path)
        assert len(frames) == 4 and frames[0].shape[2] == 3
    assert capsys.readouterr().out.count(" -> ") == 2


def test_three_characters_in_one_scene(tmp_path, prepared):
    out = tmp_path / "scene.gif"
    cast = [str(prepared / n) for n in ("ad_char4", "ad_char2", "ad_char4")]
    anim = example("scene_three_characters").main(
        ["-o", str(out), "--duration", "0.2", "--scale", "0.4", "--backend", "cpu", "--cast", *cast]
    )
    assert len(anim.animations) == 3 and anim.size == (384, 216)
    frames = frames_of(out)
    assert len(frames) == len(anim) == 6
    sky = frames[0][2, 2].astype(int)
    assert abs(sky - [120, 170, 230]).max() < 12  # the painted background shows
    assert anim.depth_order(0)[-1] == 2  # ad_char4, lowest in the frame, is drawn last


def test_a_sprite_sheet_for_a_game_engine(tmp_path, prepared):
    out = tmp_path / "sprites"
    args = [
        str(prepared / "ad_char4"),
        "-o",
        str(out),
        "--frames",
        "0:40:8",
        "--columns",
        "3",
        "--size",
        "0.25",
    ]
    atlas = example("sprite_sheet").main([*args, "--backend", "cpu"])
    assert atlas == json.loads((out / "walk.atlas.json").read_text())
    sheet = read_image(out / "walk.png")
    cells = atlas["frames"]
    assert len(cells) == 5
    w, h = cells[0]["w"], cells[0]["h"]
    assert sheet.shape == (2 * h, 3 * w, 4)
    last = cells[-1]
    cell = sheet[last["y"] : last["y"] + h, last["x"] : last["x"] + w]
    assert (cell[..., 3] == 255).any() and (cell[..., 3] == 0).any()  # transparent around
    drawn = read_image(prepared / "ad_char4" / "layer_0.png")  # the picture's size
    assert (w, h) == (round(0.25 * drawn.shape[1]), round(0.25 * drawn.shape[0]))
    assert (sheet[h:, 2 * w :, 3] == 0).all()  # the unused cell is empty
    assert len(read_rig(out / "walk.rig.json")["frames"]) == 5


def test_every_picture_of_a_folder(tmp_path, capsys):
    folder = tmp_path / "drawings"
    folder.mkdir()
    d = data.character_dir("ad_char2")
    shutil.copy(d / "texture.png", folder / "ad_char2.png")
    shutil.copy(d / "joints.json", folder / "ad_char2.joints.json")
    # nobody in it: no joints to detect either
    Image.fromarray(np.full((240, 180, 3), 255, np.uint8)).save(folder / "no_joints.png")
    results = example("every_picture").main(
        [str(folder), "-o", str(tmp_path / "out"), "--frames", "0:24:8", "--backend", "cpu"]
    )
    assert sorted(results) == ["ad_char2.png", "no_joints.png"]
    assert results["no_joints.png"].startswith("skipped: no joints given for ")
    assert "charanim edit" in capsys.readouterr().err
    assert len(frames_of(Path(results["ad_char2.png"]))) == 3
    assert (tmp_path / "out" / "ad_char2" / "manifest.json").is_file()


@pytest.mark.parametrize("script", sorted(p.name for p in EXAMPLES.glob("*.py")))
def test_examples_say_how_to_run_them(script):
    text = (EXAMPLES / script).read_text()
    assert f"python examples/{script}" in text and 'if __name__ == "__main__":' in text
