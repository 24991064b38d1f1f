"""The editing session without the server: where joints are read from and saved to, the
starting skeleton, and the checks on what the page sends."""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest
from edit_helpers import copy_character

from charanim import data
from charanim.camera import fit_camera
from charanim.edit import initial_joints, open_session
from charanim.edit.initial import figure_box
from charanim.edit.session import parse_state, resolve_joints_paths
from charanim.errors import InputError, JointsError
from charanim.image import read_mask
from charanim.joints import read_joints
from charanim.motion import load_motion
from charanim.skeleton import JOINTS, mirror_name

# -- the starting skeleton ---------------------------------------------------------------


@pytest.mark.parametrize(("width", "height"), [(508, 602), (1920, 1080), (200, 900), (64, 64)])
def test_initial_skeleton_stands_in_the_picture(width, height):
    j = initial_joints(width, height)
    pts = j.to_array()
    assert set(j.joints) == set(JOINTS) and not j.inactive
    assert np.all(pts >= 0) and np.all(pts[:, 0] <= width - 1) and np.all(pts[:, 1] <= height - 1)
    # Upright: head over neck over spine over pelvis over knees over ankles.
    y = {n: j.joints[n][1] for n in JOINTS}
    assert y["head"] < y["neck"] < y["spine"] < y["pelvis"] < y["l_knee"] < y["l_ankle"]
    # Facing the viewer: the character's left is on the picture's right, mirror-symmetric.
    for name in JOINTS:
        if name.startswith("l_"):
            (lx, ly), (rx, ry) = j.joints[name], j.joints[mirror_name(name)]
            assert lx > rx and ly == ry
            assert lx - width / 2 == pytest.approx(width / 2 - rx, abs=1.0)
    # Scaled to the picture: the figure is most of its height, or of its width when narrow.
    extent = pts.max(axis=0) - pts.min(axis=0)
    assert extent[1] > 0.6 * height or extent[0] > 0.6 * width


def test_initial_skeleton_follows_the_mask():
    mask = read_mask(data.character_dir("ad_char1") / "mask.png")
    h, w = mask.shape
    x0, y0, x1, y1 = figure_box(w, h, mask)
    rows, cols = np.flatnonzero(mask.max(axis=1) > 0), np.flatnonzero(mask.max(axis=0) > 0)
    assert (x0, y0, x1, y1) == (cols[0], rows[0], cols[-1], rows[-1])
    pts = initial_joints(w, h, mask).to_array()
    assert pts[:, 0].min() >= x0 and pts[:, 0].max() <= x1
    assert pts[:, 1].min() >= y0 and pts[:, 1].max() <= y1
    # A mask that covers everything or nothing says nothing: the picture's margin is used.
    assert figure_box(w, h, np.ones_like(mask)) == figure_box(w, h, np.zeros_like(mask))
    with pytest.raises(ValueError, match=r"coverage is \(10, 10\), the picture 508x602"):
        figure_box(508, 602, np.ones((10, 10)))


def test_initial_skeleton_can_be_fitted():
    joints = initial_joints(640, 480)
    motion = load_motion(data.motion_path("walk_cmu131_01"))
    fit = fit_camera(joints, motion, (640, 480))
    assert np.isfinite(fit.rms_px) and fit.rms_px < 0.1 * 480


# -- where joints come from and go to ---------------------------------------------------------


def test_paths_of_a_picture_with_joints_beside_it(tmp_path):
    picture, joints, _ = copy_character(tmp_path)
    paths = resolve_joints_paths(str(picture), picture, None)
    assert paths.read_from == joints and paths.save_to == joints
    joints.rename(tmp_path / "joints.json")
    paths = resolve_joints_paths(str(picture), picture, None)
    assert paths.read_from == tmp_path / "joints.json"
    assert paths.save_to == tmp_path / "joints.json"
    (tmp_path / "joints.json").unlink()
    paths = resolve_joints_paths(str(picture), picture, None)
    assert paths.read_from is None and paths.save_to == tmp_path / "drawing.joints.json"


def test_paths_of_a_bundled_character(tmp_path):
    picture = data.character_picture("ad_char1")
    paths = resolve_joints_paths("ad_char1", picture, None, cwd=tmp_path)
    assert paths.read_from == data.character_joints("ad_char1")
    assert paths.save_to == tmp_path / "ad_char1.joints.json"
    shutil.copy(data.character_joints("ad_char1"), tmp_path / "ad_char1.joints.json")
    paths = resolve_joints_paths("ad_char1", picture, None, cwd=tmp_path)
    assert paths.read_from == paths.save_to == tmp_path / "ad_char1.joints.json"


def test_paths_keep_a_file_of_another_format(tmp_path):
    picture, _, _ = copy_character(tmp_path)
    cfg = tmp_path / "char_cfg.yaml"
    shutil.copy(data.character_dir("ad_char1") / "char_cfg.yaml", cfg)
    paths = resolve_joints_paths(str(picture), picture, str(cfg))
    assert paths.read_from == cfg and paths.save_to == tmp_path / "char_cfg.joints.json"
    new = tmp_path / "new.json"
    paths = resolve_joints_paths(str(picture), picture, str(new))
    assert paths.read_from is None and paths.save_to == new


def test_paths_that_would_overwrite_the_picture_or_the_bundled_data_are_refused(tmp_path):
    picture, _, _ = copy_character(tmp_path)
    with pytest.raises(InputError, match=r"drawing.png: is the picture itself, not a joints"):
        resolve_joints_paths(str(picture), picture, str(picture))
    # ... also by another name for the same file.
    link = tmp_path / "link.joints.json"
    link.symlink_to(picture)
    with pytest.raises(InputError, match=r"link.joints.json: is the picture itself"):
        resolve_joints_paths(str(picture), picture, str(link))
    with pytest.raises(InputError, match="is a folder, not a joints file"):
        resolve_joints_paths(str(picture), picture, str(tmp_path))
    bundled = data.character_joints("ad_char2")
    with pytest.raises(InputError, match="is inside charanim's bundled data; pass --joints"):
        resolve_joints_paths("ad_char2", data.character_picture("ad_char2"), str(bundled))
    with pytest.raises(InputError, match="is the picture itself"):
        open_session(str(picture), joints=str(picture))
    assert picture.read_bytes() == data.character_picture("ad_char1").read_bytes()


# -- opening a session ---------------------------------------------------------------------------


def test_a_session_without_joints_starts_from_the_standing_skeleton(tmp_path):
    picture, joints, mask = copy_character(tmp_path)
    joints.unlink()
    session = open_session(str(picture), mask=str(mask), detect=False)
    try:
        snap = session.snapshot()
        assert snap["read_from"] is None and snap["saved"] is False
        assert snap["joints_file"] == str(tmp_path / "drawing.joints.json")
        assert snap["state"]["joints"] == snap["initial"]
        assert snap["state"]["motion"] == data.DEFAULT_MOTION
        expected = initial_joints(508, 602, read_mask(mask))
        assert snap["state"]["joints"] == {k: list(v) for k, v in expected.joints.items()}
    finally:
        session.close()


def test_missing_joints_start_on_the_skeleton_and_inactive(tmp_path):
    picture, joints, _ = copy_character(tmp_path)
    doc = json.loads(joints.read_text())
    del doc["joints"]["l_wrist"], doc["joints"]["r_knee"]
    joints.write_text(json.dumps(doc))
    session = open_session(str(picture))
    try:
        snap = session.snapshot()
        assert snap["notice"] == (
            "drawing.joints.json has no l_wrist, r_knee: they start on a standing skeleton, "
            "marked inactive"
        )
        assert snap["state"]["inactive"] == ["l_wrist", "r_knee"]
        assert snap["state"]["joints"]["l_wrist"] == snap["initial"]["l_wrist"]
    finally:
        session.close()


def test_joints_of_another_picture_and_bad_arguments_are_refused(tmp_path):
    picture, joints, _ = copy_character(tmp_path)
    doc = json.loads(joints.read_text())
    doc["image"] = {"width": 500, "height": 600}
    joints.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"placed on a 500x600 picture but .* is 508x602"):
        open_session(str(picture))
    joints.write_text("{not json")
    with pytest.raises(JointsError, match="not valid JSON"):
        open_session(str(picture))
    with pytest.raises(InputError, match=r"nope.png: no such picture"):
        open_session(str(tmp_path / "nope.png"))
    with pytest.raises(InputError, match=r"--motion x.bvh: no such BVH file nor bundled clip"):
        open_session("ad_char1", motion="x.bvh", cwd=tmp_path)
    with pytest.raises(InputError, match=r"--fov must be 1..170 degrees, got 0"):
        open_session("ad_char1", fov_deg=0.0, cwd=tmp_path)
    with pytest.raises(InputError, match=r"--mask .*m.png: no such file"):
        open_session("ad_char1", mask=str(tmp_path / "m.png"), cwd=tmp_path)


def test_a_bundled_character_gets_its_mask_and_a_clip_file_is_offered(tmp_path):
    clip = tmp_path / "walk.bvh"
    shutil.copy(data.motion_path("walk_cmu131_01"), clip)
    session = open_session("ad_char1", motion=str(clip), cwd=tmp_path)
    try:
        assert session.mask == data.character_dir("ad_char1") / "mask.png"
        snap = session.snapshot()
        assert snap["state"]["motion"] == str(clip.resolve())
        keys = [m["key"] for m in snap["motions"]]
        assert keys[: len(data.motions())] == data.motions() and keys[-1] == str(clip.resolve())
    finally:
        session.close()
    assert not (tmp_path / "ad_char1.joints.json").exists()  # nothing written unasked
    assert os.listdir(tmp_path) == ["walk.bvh"]


def test_parse_state_checks_every_field():
    good = {"joints": {"pelvis": [1, 2]}, "inactive": [], "motion": "m"}
    joints, motion, fov = parse_state(good, 100, 100)
    assert joints.joints == {"pelvis": (1.0, 2.0)} and motion == "m" and fov is None
    assert parse_state({**good, "fov_deg": 30}, 100, 100)[2] == 30.0
    for doc, message in [
        (None, "must be a JSON object"),
        ({**good, "motion": 3}, "'motion' must be a clip's name, got 3"),
        ({**good, "motion": ""}, "'motion' must be a clip's name"),
        ({**good, "fov_deg": True}, "'fov_deg' must be null or 1..170 degrees, got True"),
        ({**good, "fov_deg": 171}, "'fov_deg' must be null or 1..170 degrees"),
        ({**good, "inactive": ["pelvis", "pelvis"]}, "inactive joint 'pelvis' is listed twice"),
        ({**good, "inactive": "pelvis"}, "'inactive' must be a list of joint names"),
        ({k: v for k, v in good.items() if k != "inactive"}, "the edit state has no 'inactive'"),
    ]:
        with pytest.raises(InputError, match=message):
            parse_state(doc, 100, 100)


def test_a_transparent_picture_sizes_the_skeleton_by_its_alpha(tmp_path):
    from charanim.image import write_png

    rgba = np.zeros((300, 400, 4), dtype=np.uint8)
    rgba[40:260, 250:330] = (200, 100, 50, 255)  # the figure: opaque, right of centre
    picture = tmp_path / "cutout.png"
    write_png(picture, rgba)
    session = open_session(str(picture))
    try:
        pts = session.initial.to_array()
    finally:
        session.close()
    assert pts[:, 0].min() >= 250 and pts[:, 0].max() <= 329
    assert pts[:, 1].min() >= 40 and pts[:, 1].max() <= 259
    assert np.ptp(pts[:, 0]) > 0.6 * 79  # as wide as the box lets it be (the arms)


def test_a_photo_without_joints_starts_on_its_detected_joints(tmp_path):
    picture = tmp_path / "skier.jpg"
    shutil.copy(data.character_picture("photo_skier_coco785"), picture)
    session = open_session(str(picture))
    try:
        snap = session.snapshot()
        assert snap["read_from"] is None and snap["saved"] is False
        assert snap["notice"] == "joints detected by the photo path: check them, then save"
        hand = read_joints(data.character_joints("photo_skier_coco785"))
        state = snap["state"]["joints"]
        assert state != snap["initial"]  # the Reset button still gives the standing skeleton
        torso = np.subtract(hand.joints["neck"], hand.joints["pelvis"])
        err = [np.hypot(*np.subtract(state[n], hand.joints[n])) for n in JOINTS]
        assert np.median(err) < 0.1 * np.hypot(*torso)
        # The Detect button's request: the same joints, for the page to apply as an edit.
        again = session.detect({})
        assert again["joints"] == state and again["inactive"] == []
        with pytest.raises(InputError, match=r"'box' must be \[x0, y0, x1, y1\]"):
            session.detect({"box": [1, 2]})
    finally:
        session.close()


def test_a_picture_without_anybody_says_so_and_starts_standing(tmp_path):
    from PIL import Image

    picture = tmp_path / "sky.png"
    Image.fromarray(np.full((200, 300, 3), (120, 170, 230), np.uint8)).save(picture)
    session = open_session(str(picture))
    try:
        snap = session.snapshot()
        assert snap["state"]["joints"] == snap["initial"]
        assert "no person found" in snap["notice"]
        assert snap["notice"].endswith("starting from a standing skeleton")
    finally:
        session.close()


def test_alt_click_detects_the_person_at_the_point(tmp_path):
    from PIL import Image

    skier = np.array(Image.open(data.character_picture("photo_skier_coco785")).convert("RGB"))
    w = skier.shape[1]
    picture = tmp_path / "two.png"
    Image.fromarray(np.concatenate([skier, skier[:, ::-1]], axis=1)).save(picture)
    session = open_session(str(picture))
    try:
        hand = read_joints(data.character_joints("photo_skier_coco785")).joints["pelvis"]
        for x, expect in ((hand[0], hand[0]), (2 * w - 1 - hand[0], 2 * w - 1 - hand[0])):
            got = session.detect({"point": [x, hand[1]]})["joints"]["pelvis"]
            assert abs(got[0] - expect) < 15, (x, got)
        with pytest.raises(InputError, match=r"nobody found at \(3, 3\); the people found: \("):
            session.detect({"point": [3, 3]})
        with pytest.raises(InputError, match=r"'point' must be \[x, y\]"):
            session.detect({"point": [1, "a"]})
    finally:
        session.close()
