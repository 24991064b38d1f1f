"""The layered front template end to end (issue 18): a picture with its arms across the
trunk prepares and animates, the depth order flips when an arm goes behind the back, a
raised arm leaves none of its pixels on the trunk, and the folder format is unchanged."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from shape_pictures import make_synthetic
from test_limb_layers import POSE_CROSSED

from charanim import data
from charanim.animate import animate
from charanim.animate.frames import Animation
from charanim.animate.order import layer_offset
from charanim.character import load_character, save_character
from charanim.image import read_image
from charanim.joints import read_joints
from charanim.motion import load_motion
from charanim.prepare import prepare_character
from charanim.skeleton import INDEX

CLIP = "jumping_jacks_cmu14"
#: Thickness of the red stripe painted down each arm, pixels (the arms are 12-14 px wide).
STRIPE = 9


@pytest.fixture(scope="module")
def crossed():
    """The crossed-arms synthetic picture prepared with the front template."""
    s = make_synthetic(0, pose=POSE_CROSSED)
    motion = load_motion(data.motion_path(CLIP))
    c = prepare_character(
        s.picture[..., :3], s.joints, motion, mask=s.silhouette, template="front", progress=False
    )
    return c, motion


def test_crossed_arms_prepare_and_animate(crossed, tmp_path):
    c, motion = crossed
    assert c.template == "front"
    assert {"l_arm", "r_arm"} <= set(c.layer_names) and "body" in c.layer_names
    frames = list(animate(c, motion, frames="0:40:8", backend="cpu"))
    assert len(frames) == 5
    for f in frames:
        assert f.shape == (c.height, c.width, 4)
        assert (f[..., 3] == 255).all()  # the completed background is opaque
    # The character folder keeps its format: saved, loaded, it animates the same.
    save_character(c, tmp_path / "char")
    back = load_character(tmp_path / "char")
    assert back.layer_names == c.layer_names
    again = list(animate(back, motion, frames="0:40:8", backend="cpu"))
    diff = [np.abs(a.astype(int) - b.astype(int)).max() for a, b in zip(frames, again, strict=True)]
    assert max(diff) <= 1


def test_depth_order_flips_when_an_arm_goes_behind_the_back(crossed):
    c, _ = crossed
    X = np.asarray(c.start_pose, dtype=np.float64)
    away = np.asarray(c.R, dtype=np.float64)[2]  # the camera's viewing direction (depth)
    margin = layer_offset(c)[c.layer_names.index("body")]  # the trunk's half-thickness
    side = X[INDEX["l_hip"]] - X[INDEX["pelvis"]]
    behind, beside, front = X.copy(), X.copy(), X.copy()
    for j, base in (("l_elbow", "spine"), ("l_wrist", "pelvis")):
        # Behind the back: elbow and wrist twice the trunk's half-thickness behind the spine.
        behind[INDEX[j]] = X[INDEX[base]] + 2.0 * margin * away + 0.3 * side
        # Beside the trunk, a little behind it: the picture's order (arm in front) is kept.
        beside[INDEX[j]] = X[INDEX[base]] + 0.3 * margin * away + 2.0 * side
        # Across the front of the trunk.
        front[INDEX[j]] = X[INDEX[base]] - 2.0 * margin * away + 0.3 * side
    poses = np.stack([front, behind, beside])
    anim = Animation(c, poses, 30.0, (c.width, c.height), backend="cpu")
    order = anim.meshes().layer_order.tolist()
    arm, body = c.layer_names.index("l_arm"), c.layer_names.index("body")

    def arm_in_front(o):
        return o.index(arm) > o.index(body)  # drawn later

    assert arm_in_front(order[0])
    assert not arm_in_front(order[1])
    assert arm_in_front(order[2])
    # Only the layered front template's body is pushed back.
    offset = layer_offset(c)
    assert offset[body] > 0 and np.count_nonzero(offset) == 1


def _street_man_painted():
    """The street man's photo with a red stripe down the middle of each arm."""
    folder = data.character_dir("photo_street_man_usgov")
    pic = read_image(data.character_picture("photo_street_man_usgov"))[..., :3].copy()
    joints = read_joints(folder / "joints.json")
    j = np.array([joints.joints[n] for n in ("l_shoulder", "l_elbow", "l_wrist")])
    k = np.array([joints.joints[n] for n in ("r_shoulder", "r_elbow", "r_wrist")])
    for arm in (j, k):
        # Below the shoulder, 4 px thick: well inside the sleeve and forearm (10-12 px wide).
        start = arm[0] + 0.3 * (arm[1] - arm[0])
        pts = np.round(np.vstack([start, arm[1:]])).astype(np.int32)
        cv2.polylines(pic, [pts], False, (255, 0, 0), STRIPE)
    return pic, joints


def _red_on_trunk(c, motion) -> tuple[int, int]:
    """Red pixels on the trunk (jumping jacks, arms out and up, and down) and the trunk's
    pixel count: a band of 26 px either side of the animated pelvis-spine-neck (the shirt
    is about 50 px wide), less 12 px around the animated arm bones."""
    anim = animate(c, motion, frames="30:61:15", backend="cpu")
    meshes = anim.meshes()
    red = total = 0
    for frame, joints in zip(anim, meshes.joints, strict=True):
        h, w = frame.shape[:2]
        band = np.zeros((h, w), np.uint8)
        chain = joints[[INDEX["pelvis"], INDEX["spine"], INDEX["neck"]]]
        cv2.polylines(band, [np.round(chain).astype(np.int32)], False, 1, 2 * 26)
        arms = np.zeros((h, w), np.uint8)
        for k in "lr":
            pts = joints[[INDEX[f"{k}_shoulder"], INDEX[f"{k}_elbow"], INDEX[f"{k}_wrist"]]]
            cv2.polylines(arms, [np.round(pts).astype(np.int32)], False, 1, 2 * 12)
        trunk = (band > 0) & (arms == 0)
        rgb = frame[..., :3].astype(int)
        is_red = (rgb[..., 0] > 150) & (rgb[..., 1] < 100) & (rgb[..., 2] < 100)
        red += int((is_red & trunk).sum())
        total += int(trunk.sum())
    return red, total


def test_raised_arms_leave_no_arm_pixels_on_the_trunk():
    pic, joints = _street_man_painted()
    motion = load_motion(data.motion_path(CLIP))
    layered = prepare_character(pic, joints, motion, template="front", progress=False)
    assert {"l_arm", "r_arm"} <= set(layered.layer_names)
    red, total = _red_on_trunk(layered, motion)
    assert total > 500
    assert red <= 0.002 * total, (red, total)
    # The oracle can fail: the paper's one layer leaves the arms' stripes on the trunk.
    single = prepare_character(
        pic, joints, motion, template="front", limb_layers="none", progress=False
    )
    red_single, total_single = _red_on_trunk(single, motion)
    assert red_single > 0.02 * total_single, (red_single, total_single)
