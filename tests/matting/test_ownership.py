"""Pixels of a limb layer that show the trunk's colours go to the trunk (issue 18): the
layered front template's arms over the trunk of the fidelity benchmark's label picture
(the jumping jacks from the front, arms hanging against the trunk) no longer carry a rim of
trunk and thigh when they rise."""

from __future__ import annotations

import numpy as np
import pytest

from charanim import textures
from charanim.data import motion_path
from charanim.fidelity.metrics import LABEL_COLOURS, label_picture
from charanim.fidelity.runner import POSED_INACTIVE, part_cases, write_inputs
from charanim.fidelity.scene import make_scene
from charanim.image import write_png
from charanim.motion import load_motion
from charanim.prepare import prepare_character

ARM_LABELS = ("l_upper_arm", "r_upper_arm", "l_lower_arm", "r_lower_arm")


@pytest.fixture(scope="module")
def label_case(tmp_path_factory):
    """The part-label case's label picture, joints and mask on disk, and its clip."""
    case = next(c for c in part_cases() if c.clip == "jumping_jacks_cmu14")
    motion = load_motion(motion_path(case.clip))
    scene = make_scene(motion, case.frames(motion), case.view, picture_pose=case.picture_pose)
    folder = tmp_path_factory.mktemp("labels")
    _, mask, joints = write_inputs(scene, folder, scene.joints, POSED_INACTIVE)
    picture = folder / "parts.png"
    write_png(picture, label_picture(scene.labels[0], scene.part_names, scene.picture))
    return picture, joints, mask, motion


def _foreign_share(c) -> float:
    """The share of the arm layers' opaque pixels whose nearest label colour is not an arm's."""
    colours = np.array(list(LABEL_COLOURS.values()), dtype=float)
    arm = [list(LABEL_COLOURS).index(n) for n in ARM_LABELS]
    foreign = total = 0
    for name, tex in zip(c.layer_names, c.textures, strict=True):
        if name == "body":
            continue
        t = np.asarray(tex)
        rgb = t[..., :3][t[..., 3] > 127].astype(float)
        label = np.argmin(((rgb[:, None] - colours[None]) ** 2).sum(axis=2), axis=1)
        foreign += int((~np.isin(label, arm)).sum())
        total += len(label)
    return foreign / total


def test_arm_layers_give_the_trunks_pixels_back(label_case, monkeypatch):
    """Measured: 5 % of the arm layers' pixels are not the arms' (the shoulders' trunk
    under the arm's root); depth peeling alone gave them 24 % (the trunk and the thigh beside
    the arm, inside its generous outline)."""
    picture, joints, mask, motion = label_case
    kw = {"mask": mask, "progress": False}
    c = prepare_character(picture, joints, motion, **kw)
    assert {"l_arm", "r_arm"} <= set(c.layer_names)
    share = _foreign_share(c)
    assert share < 0.08, share
    # The oracle can fail: without it a quarter of the arms' pixels are the trunk's.
    monkeypatch.setattr(textures, "give_back_by_colour", lambda rgb, owner, *a: owner)
    former = _foreign_share(prepare_character(picture, joints, motion, **kw))
    assert former > 0.15, former


def _hand_pixels(c, joints) -> dict[str, int]:
    """Opaque pixels of each arm layer within half a forearm of its wrist."""
    out = {}
    for k in "lr":
        alpha = np.asarray(c.textures[c.layer_names.index(f"{k}_arm")])[..., 3] > 127
        w, e = (np.array(joints.joints[f"{k}_{n}"]) for n in ("wrist", "elbow"))
        yy, xx = np.mgrid[: alpha.shape[0], : alpha.shape[1]]
        out[k] = int((alpha & (np.hypot(xx - w[0], yy - w[1]) <= 0.5 * np.hypot(*(w - e)))).sum())
    return out


def test_a_photos_hands_stay_with_their_arms(monkeypatch):
    """The street man's hands (skin, a small share of the arms' cores, beside his trousers
    and belt): measured 285 and 276 of the 297 and 284 pixels the arm layers hold at the
    wrists without the colour ownership (from the whole arm's core colours alone: 153 of the
    left hand's)."""
    from charanim import data
    from charanim.image import read_image
    from charanim.joints import read_joints

    pic = read_image(data.character_picture("photo_street_man_usgov"))[..., :3]
    joints = read_joints(data.character_dir("photo_street_man_usgov") / "joints.json")
    motion = load_motion(motion_path("jumping_jacks_cmu14"))
    c = prepare_character(pic, joints, motion, template="front", progress=False)
    assert {"l_arm", "r_arm"} <= set(c.layer_names)
    kept = _hand_pixels(c, joints)
    monkeypatch.setattr(textures, "give_back_by_colour", lambda rgb, owner, *a: owner)
    whole = _hand_pixels(
        prepare_character(pic, joints, motion, template="front", progress=False), joints
    )
    for k in "lr":
        assert whole[k] > 150 and kept[k] >= 0.9 * whole[k], (kept, whole)
