"""``charanim.prepare``: the same character as ``charanim prepare``, every kind of argument,
and the command's errors for the same mistakes."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest
from PIL import Image

import charanim
from charanim import data
from charanim.character import Character, load_character
from charanim.cli import main
from charanim.errors import ImageError, InputError, JointsError
from charanim.image import read_image
from charanim.joints import read_joints

CLIP = "wave_hello_fair"


def cli_error(argv, capsys) -> str:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("charanim: error: ")
    return err.removeprefix("charanim: error: ").strip()


def test_prepare_save_load_animate_gives_the_frames_of_the_cli(tmp_path, capsys):
    """The whole round trip against the commands, pixel for pixel."""
    ours = charanim.prepare("ad_char2", motion=CLIP, progress=False)
    assert isinstance(ours, Character)
    ours.save(tmp_path / "api")
    loaded = Character.load(tmp_path / "api")
    frames = list(loaded.animate(CLIP, frames="0:90:30", fps="clip", backend="cpu"))

    assert main(["prepare", "ad_char2", "--motion", CLIP, "-o", str(tmp_path / "cli")]) == 0
    out = tmp_path / "frames"
    argv = ["animate", tmp_path / "cli", "--motion", CLIP, "--frames", "0:90:30"]
    assert main([str(a) for a in [*argv, "--backend", "cpu", "-q", "-o", f"{out}/"]]) == 0
    capsys.readouterr()
    theirs = load_character(tmp_path / "cli")
    for name in ("rest_vertices", "start_vertices", "triangles", "K", "R", "C", "start_pose"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(theirs, name), err_msg=name)
    files = sorted(out.glob("frame_*.png"))
    assert len(files) == len(frames) == 3
    for f, frame in zip(files, frames, strict=True):
        assert frame.shape == (392, 333, 4) and frame.dtype == np.uint8
        np.testing.assert_array_equal(read_image(f)[..., :3], frame[..., :3])


@pytest.fixture
def fake_prepare(monkeypatch):
    """Record what reaches the pipeline instead of running it."""
    from character_synth import make_character

    import charanim.prepare

    calls = []

    def fake(picture, joints, motion, **options):
        calls.append({"picture": picture, "joints": joints, "motion": motion, **options})
        return make_character()

    monkeypatch.setattr(charanim.prepare, "prepare_character", fake)
    return calls


@pytest.fixture(scope="module")
def drawing():
    d = data.character_dir("ad_char2")
    return {
        "pixels": read_image(d / "texture.png"),
        "joints": read_joints(d / "char_cfg.yaml"),
        "mask": d / "mask.png",
    }


def test_pixels_pil_images_and_joint_dicts_reach_the_pipeline(fake_prepare, drawing):
    pixels, joints = drawing["pixels"], drawing["joints"]
    charanim.prepare(pixels[..., :3], joints, mask=drawing["mask"])
    charanim.prepare(Image.fromarray(pixels), dict(joints.joints), mask=Image.open(drawing["mask"]))
    a, b = fake_prepare
    for call in (a, b):
        np.testing.assert_array_equal(call["picture"][..., :3], pixels[..., :3])
        assert call["picture"].shape == (*pixels.shape[:2], 4)
        assert call["motion"].name == data.DEFAULT_MOTION
    assert a["joints"] is joints and b["joints"] == joints
    assert isinstance(b["mask"], np.ndarray) and b["mask"].shape == pixels.shape[:2]


def test_paths_folders_and_names_find_their_joints_and_mask(fake_prepare, tmp_path, drawing):
    folder = tmp_path / "drawing"
    folder.mkdir()
    for name in ("texture.png", "mask.png", "char_cfg.yaml"):
        shutil.copy(data.character_dir("ad_char2") / name, folder / name)
    charanim.prepare(folder, motion="jump_fair", template="side", fov=30.0)
    charanim.prepare("ad_char2")
    photo = tmp_path / "me.png"
    shutil.copy(folder / "texture.png", photo)
    (tmp_path / "me.joints.json").write_text(drawing["joints"].to_json())
    charanim.prepare(photo)
    first, bundled, beside = fake_prepare
    assert first["picture"] == folder / "texture.png" and first["mask"] == folder / "mask.png"
    assert first["motion"].name == "jump_fair"
    assert (first["template"], first["fov_deg"]) == ("side", 30.0)
    assert bundled["joints"] == first["joints"] == drawing["joints"]
    assert beside["picture"] == photo and beside["joints"] == drawing["joints"]
    assert beside["mask"] is None


@pytest.mark.parametrize(
    ("picture", "error", "message"),
    [
        (3, InputError, r"picture must be a file, a folder, .* got int"),
        (np.zeros((8, 8, 3)), ImageError, r"expected an \(H, W, 3\|4\) uint8 array, got float64"),
        (np.zeros((8, 8), np.uint8), ImageError, r"got uint8 \(8, 8\)"),
        (np.zeros((8, 8, 2), np.uint8), ImageError, r"got uint8 \(8, 8, 2\)"),
        ("nowhere.png", InputError, r"no picture at nowhere.png"),
    ],
)
def test_bad_pictures(picture, error, message, fake_prepare):
    with pytest.raises(error, match=message):
        charanim.prepare(picture)
    assert not fake_prepare


def test_no_joints_are_detected_and_written_beside_the_picture(tmp_path, drawing, fake_prepare):
    photo = tmp_path / "me.png"
    Image.fromarray(drawing["pixels"]).save(photo)
    charanim.prepare(photo)
    charanim.prepare(drawing["pixels"])  # pixels: detected, nothing written
    from_file, from_pixels = fake_prepare
    written = read_joints(tmp_path / "me.joints.json")
    assert written.confidence and from_file["joints"].joints == written.joints
    assert from_pixels["joints"].joints == written.joints  # the same detection
    for call in (from_file, from_pixels):  # the detected silhouette seeds the mask
        assert call["mask"].shape == drawing["pixels"].shape[:2] and call["mask"].any()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["me.joints.json", "me.png"]


def test_nobody_found_names_the_editor(tmp_path, fake_prepare):
    blank = np.full((240, 180, 3), 255, np.uint8)
    photo = tmp_path / "blank.png"
    Image.fromarray(blank).save(photo)
    with pytest.raises(
        InputError, match=rf"no joints given for {re.escape(str(photo))} .*charanim edit"
    ):
        charanim.prepare(photo)
    with pytest.raises(InputError, match=r"no joints given for the picture array .*charanim edit"):
        charanim.prepare(blank)
    assert not fake_prepare
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blank.png"]


def test_bad_joints_masks_and_motions(drawing, fake_prepare, figure_dir, figure, capsys):
    pixels = drawing["pixels"]
    with pytest.raises(InputError, match=r"joints must be a file, a dict .* got int"):
        charanim.prepare(pixels, 7)
    with pytest.raises(JointsError, match=r"Joints2D: .*elbw"):
        charanim.prepare(pixels, {"l_elbw": (3.0, 4.0)})
    with pytest.raises(InputError, match=r"mask must be a file, a PIL image or an \(H, W\) array"):
        charanim.prepare(pixels, drawing["joints"], mask=1.5)
    with pytest.raises(InputError, match=r"is a prepared character: load it with"):
        charanim.prepare(figure_dir)
    with pytest.raises(InputError, match=r"already a prepared Character"):
        charanim.prepare(figure)
    # An unknown clip: the message of the command, word for word.
    said = cli_error(["prepare", "ad_char2", "--motion", "nosuch", "-o", "x"], capsys)
    assert said.startswith("motion 'nosuch' is neither a BVH file nor a bundled clip")
    with pytest.raises(InputError, match=f"^{re.escape(said)}$"):
        charanim.prepare("ad_char2", motion="nosuch")
    with pytest.raises(InputError, match=r"motion must be a bundled clip's name, .* got float"):
        charanim.prepare("ad_char2", motion=1.0)
    assert not fake_prepare


def test_the_module_and_the_function_are_one_name():
    """``charanim.prepare`` is the pipeline's module and, called, the API's function."""
    import inspect

    import charanim.prepare as module

    assert module is charanim.prepare
    assert callable(charanim.prepare) and module.prepare_character and module.STEPS
    assert "joints" in inspect.signature(charanim.prepare).parameters
    assert set(charanim.__all__) <= set(dir(charanim))
