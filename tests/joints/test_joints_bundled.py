"""The joints.json bundled with each character: loadable, consistent with its picture."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from charanim.joints import read_joints
from charanim.skeleton import JOINTS

CHARACTERS = Path(__file__).parents[2] / "python" / "charanim" / "data" / "characters"
PICTURES = {
    "ad_char1": "texture.png",
    "ad_char2": "texture.png",
    "ad_char4": "texture.png",
    "photo_skier_coco785": "000000000785.jpg",
    "photo_street_man_usgov": "17790319373_bd19b24cfc_k.jpg",
}
COCO_785 = Path(__file__).parent / "data" / "coco_000000000785.json"


def test_every_character_has_a_joints_file() -> None:
    assert sorted(p.parent.name for p in CHARACTERS.glob("*/joints.json")) == sorted(PICTURES)


@pytest.mark.parametrize("name", sorted(PICTURES))
def test_bundled_joints_fit_their_picture(name: str) -> None:
    joints = read_joints(CHARACTERS / name / "joints.json")
    with Image.open(CHARACTERS / name / PICTURES[name]) as im:
        assert (joints.width, joints.height) == im.size
    assert set(JOINTS) <= set(joints.joints)
    assert joints.active_mask().all()
    xy = joints.to_array(list(joints.joints))
    assert (xy >= 0).all() and (xy[:, 0] < joints.width).all() and (xy[:, 1] < joints.height).all()
    j = joints.joints
    # Upright, facing the camera: head above pelvis above ankles, left on the picture's right.
    assert j["head"][1] < j["neck"][1] < j["pelvis"][1] < j["l_knee"][1] < j["l_ankle"][1]
    assert j["l_shoulder"][0] > j["r_shoulder"][0] and j["l_hip"][0] > j["r_hip"][0]


@pytest.mark.parametrize("name", ["ad_char1", "ad_char2", "ad_char4"])
def test_drawings_joints_are_the_readers_output(name: str) -> None:
    assert read_joints(CHARACTERS / name / "joints.json") == read_joints(
        CHARACTERS / name / "char_cfg.yaml"
    )


def test_skier_joints_are_the_coco_annotation() -> None:
    assert read_joints(CHARACTERS / "photo_skier_coco785" / "joints.json") == read_joints(
        COCO_785, person=442619
    )


def test_street_man_is_the_left_figure() -> None:
    joints = read_joints(CHARACTERS / "photo_street_man_usgov" / "joints.json")
    xy = joints.to_array(list(joints.joints))
    assert (xy[:, 0] > 185).all() and (xy[:, 0] < 280).all()
    assert (xy[:, 1] > 185).all() and (xy[:, 1] < 450).all()
    assert {"head_top", "l_hand", "r_hand"} <= set(joints.joints)
    assert np.allclose(
        joints.joints["spine"], np.mean([joints.joints["pelvis"], joints.joints["neck"]], axis=0)
    )
