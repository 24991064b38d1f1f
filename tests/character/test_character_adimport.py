"""AnimatedDrawings character folders: recognised, read, and refused when incomplete."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from charanim import data
from charanim.adimport import AD_FILES, is_ad_folder, read_ad_folder
from charanim.errors import InputError, JointsError
from charanim.joints import read_joints


@pytest.fixture
def drawing(tmp_path: Path) -> Path:
    folder = tmp_path / "drawing"
    folder.mkdir()
    for name in AD_FILES:
        shutil.copy(data.character_dir("ad_char1") / name, folder / name)
    return folder


@pytest.mark.parametrize("name", data.characters())
def test_bundled_folders(name: str) -> None:
    folder = data.character_dir(name)
    assert is_ad_folder(folder) == name.startswith("ad_")
    if name.startswith("ad_"):
        ad = read_ad_folder(folder)
        # The char_cfg.yaml skeleton maps onto the same joints as the curated joints.json.
        assert ad.joints.joints == read_joints(folder / "joints.json").joints
        assert ad.picture.name == "texture.png" and ad.mask.name == "mask.png"


def test_a_copy_is_recognised(drawing: Path) -> None:
    assert is_ad_folder(drawing) and not is_ad_folder(drawing / "texture.png")
    assert read_ad_folder(drawing).joints.width == 508


@pytest.mark.parametrize("missing", AD_FILES)
def test_incomplete_folder(drawing: Path, missing: str) -> None:
    (drawing / missing).unlink()
    assert not is_ad_folder(drawing)
    with pytest.raises(
        InputError,
        match=rf"not an AnimatedDrawings character folder \(missing "
        rf"{missing.replace('.', '[.]')}; it needs texture\.png, mask\.png, "
        r"char_cfg\.yaml\)",
    ):
        read_ad_folder(drawing)


def test_no_such_folder(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nothing: no such folder"):
        read_ad_folder(tmp_path / "nothing")


def test_picture_of_another_size_than_the_skeleton(drawing: Path) -> None:
    Image.fromarray(np.zeros((100, 80, 4), np.uint8)).save(drawing / "texture.png")
    with pytest.raises(
        InputError,
        match=r"char_cfg\.yaml: the skeleton was placed on a 508x602 picture but .*texture\.png "
        r"is 80x100",
    ):
        read_ad_folder(drawing)


def test_malformed_char_cfg(drawing: Path) -> None:
    (drawing / "char_cfg.yaml").write_text("skeleton: [1, 2\n")
    with pytest.raises(JointsError, match=r"char_cfg\.yaml: not valid JSON or YAML"):
        read_ad_folder(drawing)
