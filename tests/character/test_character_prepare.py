"""The preparation pipeline: bad inputs are refused up front, the bundled characters prepare
end to end, and a saved character loads back without any of the slow steps."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from charanim import data
from charanim.adimport import is_ad_folder, prepare_ad_character, read_ad_folder
from charanim.character import TEMPLATES, load_character, save_character
from charanim.errors import ImageError, InputError
from charanim.image import image_size
from charanim.joints import Joints2D, read_joints
from charanim.motion import load_motion
from charanim.prepare import STEPS, complete_joints, over_checkerboard, prepare_character
from charanim.skeleton import JOINTS
from meshcheck import signed_areas
from pictures import png_with_header

CLIP = "walk_cmu131_01"


@pytest.fixture(scope="module")
def motion():
    return load_motion(data.motion_path(CLIP))


@pytest.fixture(scope="module")
def ad1():
    return read_ad_folder(data.character_dir("ad_char1"))


@pytest.fixture
def no_slow_steps(monkeypatch):
    """Make every slow step raise, to prove a code path never reaches one."""
    import charanim.camera
    import charanim.completion
    import charanim.matting
    import charanim.shapes
    import charanim.textures

    def forbidden(*args, **kwargs):
        raise AssertionError("a slow preparation step was called")

    monkeypatch.setattr(charanim.camera, "fit_camera", forbidden)
    monkeypatch.setattr(charanim.shapes, "fit_shape", forbidden)
    monkeypatch.setattr(charanim.textures, "cut_layers", forbidden)
    monkeypatch.setattr(charanim.completion, "complete", forbidden)
    for name in dir(charanim.matting):
        if not name.startswith("_") and callable(getattr(charanim.matting, name)):
            monkeypatch.setattr(charanim.matting, name, forbidden)


# -- bad pictures and masks are refused before anything slow runs --------------------------


def test_missing_picture(tmp_path, ad1, motion, no_slow_steps) -> None:
    with pytest.raises(ImageError, match=r"nothing\.png: no such picture file"):
        prepare_character(tmp_path / "nothing.png", ad1.joints, motion)


def test_empty_picture(tmp_path, ad1, motion, no_slow_steps) -> None:
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(ImageError, match=r"empty\.png: the file is empty"):
        prepare_character(tmp_path / "empty.png", ad1.joints, motion)


def test_corrupt_picture(tmp_path, ad1, motion, no_slow_steps) -> None:
    (tmp_path / "bad.png").write_bytes(b"this is not a picture at all")
    with pytest.raises(ImageError, match=r"bad\.png: not a picture in a known format"):
        prepare_character(tmp_path / "bad.png", ad1.joints, motion)


def test_truncated_picture(tmp_path, ad1, motion, no_slow_steps) -> None:
    raw = ad1.picture.read_bytes()
    (tmp_path / "cut.png").write_bytes(raw[: len(raw) // 3])
    with pytest.raises(ImageError, match=r"cut\.png: the picture data is corrupt or truncated"):
        prepare_character(tmp_path / "cut.png", ad1.joints, motion)


def test_huge_picture_refused_unread(tmp_path, ad1, motion, no_slow_steps) -> None:
    p = png_with_header(tmp_path / "huge.png", 100_000, 100_000)
    with pytest.raises(ImageError, match=r"huge\.png: the picture is over the limit of 64000000"):
        prepare_character(p, ad1.joints, motion)


def test_picture_of_another_size_than_the_joints(tmp_path, ad1, motion, no_slow_steps) -> None:
    Image.fromarray(np.zeros((100, 120, 3), np.uint8)).save(tmp_path / "small.png")
    with pytest.raises(
        InputError,
        match=r"the joints were placed on a 508x602 picture but .*small\.png is 120x100",
    ):
        prepare_character(tmp_path / "small.png", ad1.joints, motion)


def test_mask_of_another_size(tmp_path, ad1, motion, no_slow_steps) -> None:
    Image.fromarray(np.zeros((600, 508), np.uint8)).save(tmp_path / "mask.png")
    with pytest.raises(ImageError, match=r"mask\.png: mask is 508x600 but the picture is 508x602"):
        prepare_character(ad1.picture, ad1.joints, motion, mask=tmp_path / "mask.png")


def test_corrupt_mask(tmp_path, ad1, motion, no_slow_steps) -> None:
    (tmp_path / "mask.png").write_bytes(b"\x89PNG\r\n\x1a\nnope")
    with pytest.raises(ImageError, match=r"mask\.png: (not a picture|cannot be read|the mask)"):
        prepare_character(ad1.picture, ad1.joints, motion, mask=tmp_path / "mask.png")


def test_empty_mask_file(tmp_path, ad1, motion, no_slow_steps) -> None:
    (tmp_path / "mask.png").write_bytes(b"")
    with pytest.raises(ImageError, match=r"mask\.png: the file is empty"):
        prepare_character(ad1.picture, ad1.joints, motion, mask=tmp_path / "mask.png")


def test_huge_mask_refused_unread(tmp_path, ad1, motion, no_slow_steps) -> None:
    p = png_with_header(tmp_path / "mask.png", 100_000, 100_000)
    with pytest.raises(ImageError, match=r"mask\.png: the picture is over the limit"):
        prepare_character(ad1.picture, ad1.joints, motion, mask=p)


def test_mask_array_of_another_size(ad1, motion, no_slow_steps) -> None:
    with pytest.raises(ImageError, match=r"mask: is 10x10 but the picture is 508x602"):
        prepare_character(ad1.picture, ad1.joints, motion, mask=np.ones((10, 10), bool))


def test_mask_array_out_of_range(ad1, motion, no_slow_steps) -> None:
    with pytest.raises(ImageError, match=r"mask: a float mask must hold finite values in"):
        prepare_character(ad1.picture, ad1.joints, motion, mask=np.full((602, 508), 2.0))


def test_picture_array_of_the_wrong_type(ad1, motion, no_slow_steps) -> None:
    with pytest.raises(ImageError, match=r"picture: expected an \(H, W, 3\|4\) uint8 array"):
        prepare_character(np.zeros((602, 508), np.float32), ad1.joints, motion)


def test_unknown_template(ad1, motion, no_slow_steps) -> None:
    with pytest.raises(InputError, match=r"template must be one of front, half, side"):
        prepare_character(ad1.picture, ad1.joints, motion, template="back")


def test_debug_dir_that_is_a_file(tmp_path, ad1, motion, no_slow_steps) -> None:
    (tmp_path / "dbg").write_text("x")
    with pytest.raises(InputError, match=r"dbg: the debug folder is a file"):
        prepare_character(ad1.picture, ad1.joints, motion, debug_dir=tmp_path / "dbg")


# -- helpers --------------------------------------------------------------------------------


def test_complete_joints_fills_only_missing_ones(ad1) -> None:
    partial = ad1.joints.with_joint("l_wrist", None).with_joint("r_knee", None)
    reproj = {n: (1.0, 2.0) for n in ad1.joints.joints}
    full = complete_joints(partial, reproj)
    assert full.joints["l_wrist"] == (1.0, 2.0) and full.joints["r_knee"] == (1.0, 2.0)
    assert full.joints["pelvis"] == ad1.joints.joints["pelvis"]


def test_complete_joints_pulls_far_points_in() -> None:
    j = Joints2D(100, 50, {"pelvis": (10.0, 10.0)})
    reproj = dict.fromkeys(("spine", "neck", "head"), (1e6, -1e6))
    reproj.update({n: (5.0, 5.0) for n in JOINTS if n not in reproj})
    full = complete_joints(j, reproj)
    assert full.joints["head"] == (150.0, -25.0)


def test_over_checkerboard_keeps_opaque_pixels() -> None:
    rgba = np.zeros((20, 20, 4), np.uint8)
    rgba[:10, :, :3] = 77
    rgba[:10, :, 3] = 255
    out = over_checkerboard(rgba)
    assert (out[:10] == 77).all() and set(np.unique(out[10:])) <= {200, 235}


# -- end to end -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def prepared(tmp_path_factory, motion):
    """Every bundled character prepared once (the drawings with their masks, the photos
    with GrabCut) and saved."""
    out = {}
    root = tmp_path_factory.mktemp("prepared")
    for name in data.characters():
        folder = data.character_dir(name)
        if is_ad_folder(folder):
            c = prepare_ad_character(folder, motion, progress=False)
        else:
            picture = data.character_picture(name)
            c = prepare_character(picture, read_joints(folder / "joints.json"), motion)
        out[name] = (c, save_character(c, root / name))
    return out


@pytest.mark.parametrize("name", data.characters())
def test_bundled_character_prepares_and_loads_back(prepared, name) -> None:
    c, folder = prepared[name]
    back = load_character(folder)
    assert back.template in TEMPLATES and back.n_layers == len(back.textures) >= 1
    assert (back.width, back.height) == image_size(data.character_picture(name))
    assert np.array_equal(back.rest_vertices, c.rest_vertices)
    assert np.array_equal(back.triangles, c.triangles)
    for a, b in zip(back.textures, c.textures, strict=True):
        assert np.array_equal(a, b)
    assert signed_areas(back.rest_vertices, back.triangles).min() > 0  # counter-clockwise
    assert back.motion_name == CLIP and back.start_frame >= 0
    assert tuple(back.timings) == STEPS
    # Every layer carries some of the picture; the background is opaque.
    assert all((t[..., 3] > 0).any() for t in back.textures)
    assert (back.background[..., 3] == 255).all()


def test_photos_have_no_mask_so_grabcut_cuts_them(prepared) -> None:
    for name in ("photo_skier_coco785", "photo_street_man_usgov"):
        c, _ = prepared[name]
        # Every layer together (a front photo's arms may have layers of their own).
        alpha = np.max([t[..., 3] for t in c.textures], axis=0)
        # Much less than the whole picture is the character.
        assert 0.01 < (alpha > 127).mean() < 0.5, name


def test_loading_needs_none_of_the_slow_steps(prepared, no_slow_steps) -> None:
    for _, folder in prepared.values():
        assert load_character(folder).n_layers >= 1


def test_debug_pictures(tmp_path, ad1, motion) -> None:
    c = prepare_character(
        ad1.picture, ad1.joints, motion, mask=ad1.mask, progress=False, debug_dir=tmp_path / "d"
    )
    names = sorted(p.name for p in (tmp_path / "d").iterdir())
    layers = [f"layer_{i}.png" for i in range(c.n_layers)]
    assert names == sorted(
        [
            "background.png",
            "coverage.png",
            "fit.png",
            "mesh.png",
            "silhouette.png",
            "start_mesh.png",
            *layers,
        ]
    )
    assert tuple(c.timings) == (*STEPS, "debug")


def test_picture_as_an_array(ad1, motion) -> None:
    from charanim.image import read_image, read_mask

    rgb = read_image(ad1.picture)[..., :3]
    mask = read_mask(ad1.mask) > 0.5
    c = prepare_character(rgb, ad1.joints, motion, mask=mask, template="front", progress=False)
    # The drawing's arms overlap its trunk: each gets a layer over the body (issue 18).
    assert c.template == "front" and c.n_layers == len(c.layer_names) >= 1
    assert "body" in c.layer_names


def test_progress_bar_follows_the_steps(capsys) -> None:
    from charanim.prepare import _Steps

    steps = _Steps(True, 2)
    with steps.step("read"):
        pass
    with steps.step("camera"):
        pass
    steps.close()
    err = capsys.readouterr().err
    assert "preparing: 0/2, read" in err and "preparing: 1/2, camera" in err
    assert set(steps.timings) == {"read", "camera"}


def test_no_progress_bar_when_disabled(capsys) -> None:
    from charanim.prepare import _Steps

    steps = _Steps(False, 1)
    with steps.step("read"):
        pass
    steps.close()
    assert capsys.readouterr().err == ""


def test_loading_imports_none_of_the_slow_modules(prepared) -> None:
    """In a fresh interpreter, load_character pulls in no fitting, matting or completion code
    (beyond whatever ``import charanim`` itself imports)."""
    import subprocess
    import sys

    _, folder = prepared["ad_char1"]
    code = (
        "import sys, charanim\n"
        "before = set(sys.modules)\n"
        "from charanim.character import load_character\n"
        f"load_character({str(folder)!r})\n"
        "print(' '.join(sorted(set(sys.modules) - before)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    slow = ("charanim.shapes", "charanim.textures", "charanim.matting", "charanim.completion")
    assert not [m for m in out if m.startswith(slow) or m in ("charanim.prepare", "cv2")]
