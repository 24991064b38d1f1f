"""The part-label measure (issue 18) against oracles: the label picture animated by nobody
scores 1, a known share of repainted pixels scores exactly that much less, and the arms-in
picture pose keeps the bones and puts the arms over the trunk."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.data import motion_path
from charanim.errors import InputError
from charanim.fidelity.body import CAPSULES, TRUNK, body_from_pose
from charanim.fidelity.metrics import (
    LABEL_COLOURS,
    PART_LABELS,
    label_index,
    label_picture,
    part_accuracy,
)
from charanim.fidelity.runner import Case, arms_down_start, part_cases
from charanim.fidelity.scene import ARM_POSES, View, arms_against_body, make_scene, pose_arms
from charanim.motion import load_motion
from charanim.skeleton import BONES, INDEX


@pytest.fixture(scope="module")
def scene():
    jacks = load_motion(motion_path("jumping_jacks_cmu14"))
    return make_scene(jacks, [0, 30], View(size=(160, 200)), picture_pose="arms_in")


def test_every_body_part_has_one_label():
    body = body_from_pose(np.asarray(load_motion(motion_path("dab_fair")).positions[0]), 1.7)
    names = set(body.names)
    assert names <= set(CAPSULES) | set(TRUNK) | {"head"}
    labelled = [n for parts in PART_LABELS.values() for n in parts]
    assert len(labelled) == len(set(labelled))  # no part in two labels
    assert names - {n for n in names if n.endswith("_foot")} <= set(labelled)
    colours = np.array(list(LABEL_COLOURS.values()), dtype=float)
    gaps = np.linalg.norm(colours[:, None] - colours[None], axis=2)
    assert gaps[~np.eye(len(colours), dtype=bool)].min() >= 120


def _as_frames(picture, labels):
    rgba = np.dstack([picture, np.where(labels >= 0, 255, 0).astype(np.uint8)])
    return rgba[None]


def test_the_label_picture_itself_scores_one(scene):
    pic = label_picture(scene.labels[0], scene.part_names, scene.picture)
    acc = part_accuracy(_as_frames(pic, scene.labels[0]), scene.labels[:1], scene.part_names)
    assert acc[0] == 1.0
    # Every labelled pixel holds its label's colour, the rest the scene's picture.
    idx = label_index(scene.labels[0], scene.part_names)
    np.testing.assert_array_equal(pic[idx < 0], scene.picture[idx < 0])


def test_repainted_pixels_lower_the_score_by_their_share(scene):
    pic = label_picture(scene.labels[0], scene.part_names, scene.picture)
    idx = label_index(scene.labels[0], scene.part_names)
    trunk = list(PART_LABELS).index("trunk")
    ys, xs = np.nonzero(idx == trunk)
    k = len(ys) // 5  # a fifth of the trunk painted with the left forearm's colour (a ghost)
    pic[ys[:k], xs[:k]] = LABEL_COLOURS["l_lower_arm"]
    # Slightly off colours still go to the nearest label.
    pic[ys[k:], xs[k:]] = np.array(LABEL_COLOURS["trunk"]) - 20
    frames = _as_frames(pic, scene.labels[0])
    acc = part_accuracy(frames, scene.labels[:1], scene.part_names)
    assert acc[0] == pytest.approx(1.0 - k / (idx >= 0).sum(), abs=1e-12)
    # Pixels the rendering leaves transparent are the IoU's business, not this measure's.
    frames[0, ys[:k], xs[:k], 3] = 0
    acc = part_accuracy(frames, scene.labels[:1], scene.part_names)
    assert acc[0] == pytest.approx(1.0, abs=1e-12)
    empty = np.zeros_like(frames)
    assert np.isnan(part_accuracy(empty, scene.labels[:1], scene.part_names)[0])
    with pytest.raises(InputError, match="do not match"):
        part_accuracy(frames[..., :3], scene.labels[:1], scene.part_names)


def test_arms_in_keeps_the_bones_and_lays_the_arms_over_the_trunk(scene):
    jacks = scene.motion
    X = np.asarray(jacks.positions[0], dtype=np.float64)
    Y = arms_against_body(X)
    child, parent = [INDEX[c] for _, c in BONES], [INDEX[p] for p, _ in BONES]
    np.testing.assert_allclose(
        np.linalg.norm(Y[child] - Y[parent], axis=1),
        np.linalg.norm(X[child] - X[parent], axis=1),
        rtol=1e-12,
    )
    moved = {n for n in INDEX if not np.allclose(X[INDEX[n]], Y[INDEX[n]])}
    assert moved == {"l_elbow", "l_wrist", "r_elbow", "r_wrist"}
    # In the picture (front view) the arms hang inside the shoulders' width, each forearm
    # against the trunk: no background between their labels.
    from scipy.ndimage import binary_dilation

    idx = label_index(scene.labels[0], scene.part_names)
    j = scene.joints
    half = abs(j[INDEX["l_shoulder"], 0] - j[INDEX["r_shoulder"], 0]) / 2
    for k in "lr":
        assert abs(j[INDEX[f"{k}_wrist"], 0] - j[INDEX["pelvis"], 0]) < half
        fore = idx == list(PART_LABELS).index(f"{k}_lower_arm")
        trunk = idx == list(PART_LABELS).index("trunk")
        assert (binary_dilation(fore, iterations=2) & trunk).sum() > 5
    with pytest.raises(InputError, match="picture_pose"):
        make_scene(jacks, [0, 30], View(size=(160, 200)), picture_pose="arms_up")


def test_the_part_cases_are_front_views_from_arms_down():
    cases = part_cases()
    assert {c.clip for c in cases} == {"jumping_jacks_cmu14", "wave_hello_fair", "dab_fair"}
    assert {c.limb_layers for c in cases} == {"auto", "none"}
    assert all(c.view.yaw_deg == 0.0 and c.picture_pose == "arms_in" for c in cases)
    # The start found raises the arms within the case's frames.
    jacks = load_motion(motion_path("jumping_jacks_cmu14"))
    case = Case("jumping_jacks_cmu14", start=arms_down_start("jumping_jacks_cmu14"))
    X = jacks.positions[case.frames(jacks)]
    wrist_up = X[:, INDEX["l_wrist"], 1] - X[:, INDEX["neck"], 1]
    assert wrist_up[0] < 0 < wrist_up.max()
    assert "arms_in" in cases[0].label and "layers=none" in cases[1].label


@pytest.mark.parametrize("name", ["arms_crossed", "hands_on_hips"])
def test_posed_arms_keep_the_bones_and_cross_the_trunk(name):
    jacks = load_motion(motion_path("jumping_jacks_cmu14"))
    X = np.asarray(jacks.positions[0], dtype=np.float64)
    Y = pose_arms(X, name)
    child, parent = [INDEX[c] for _, c in BONES], [INDEX[p] for p, _ in BONES]
    np.testing.assert_allclose(
        np.linalg.norm(Y[child] - Y[parent], axis=1),
        np.linalg.norm(X[child] - X[parent], axis=1),
        rtol=1e-12,
    )
    sc = make_scene(jacks, [0, 30], View(size=(160, 200)), picture_pose=name)
    j = sc.joints
    mid = j[INDEX["pelvis"], 0]
    half = abs(j[INDEX["l_shoulder"], 0] - j[INDEX["r_shoulder"], 0]) / 2
    reach = half / 2 if name == "arms_crossed" else half  # past the midline / on the hip
    for k in "lr":
        # The elbow beside the trunk, the wrist over it: the forearm crosses the trunk.
        assert abs(j[INDEX[f"{k}_elbow"], 0] - mid) > 0.8 * half
        assert abs(j[INDEX[f"{k}_wrist"], 0] - mid) < reach
    idx = label_index(sc.labels[0], sc.part_names)
    trunk = list(PART_LABELS).index("trunk")
    fore = [list(PART_LABELS).index(f"{k}_lower_arm") for k in "lr"]
    from scipy.ndimage import binary_dilation

    body = np.isin(
        idx, [list(PART_LABELS).index(n) for n in ("trunk", "l_upper_leg", "r_upper_leg")]
    )
    for f in fore:  # each forearm seen, against the trunk or the hips
        assert (idx == f).sum() > 20
        assert (binary_dilation(idx == f, iterations=2) & body).sum() > 5
    if name == "arms_crossed":  # the forearms hide part of the trunk
        plain = make_scene(jacks, [0, 30], View(size=(160, 200)))
        plain_idx = label_index(plain.labels[0], plain.part_names)
        assert (idx == trunk).sum() < 0.95 * (plain_idx == trunk).sum()
    with pytest.raises(InputError, match="arm pose must be one of"):
        pose_arms(X, "arms_up")
    assert set(ARM_POSES) == {"arms_in", "arms_crossed", "hands_on_hips"}


def test_the_grid_shows_every_clip_from_the_front_with_posed_arms():
    from charanim.fidelity.report import _is_main
    from charanim.fidelity.runner import GRID_CLIPS, grid

    posed = [c for c in grid() if c.picture_pose != "clip"]
    assert {(c.clip, c.picture_pose) for c in posed} == {
        (clip, p) for clip in GRID_CLIPS for p in ARM_POSES
    }
    assert all(c.view.yaw_deg == 0.0 and c.limb_layers == "auto" for c in posed)
    assert len({c.label for c in grid()}) == len(grid())  # every case has its own name
    # Posed pictures stay out of the main tables, and their arm joints are inactive.
    from charanim.fidelity.runner import POSED_INACTIVE, CaseResult

    r = CaseResult(posed[0], np.arange(2), {}, {}, None, 0.0)
    assert not _is_main(r)
    assert set(POSED_INACTIVE) == {"l_elbow", "l_wrist", "r_elbow", "r_wrist"}


def test_posed_pictures_mark_their_arm_joints_inactive(scene, tmp_path):
    from charanim.fidelity.runner import POSED_INACTIVE, write_inputs
    from charanim.joints import read_joints

    _, _, jfile = write_inputs(scene, tmp_path, scene.joints, POSED_INACTIVE)
    j = read_joints(jfile)
    assert j.inactive == frozenset(POSED_INACTIVE)
    # Placed all the same: the shape keeps the picture's arms.
    assert set(POSED_INACTIVE) <= set(j.joints)
    (tmp_path / "plain").mkdir()
    _, _, plain = write_inputs(scene, tmp_path / "plain", scene.joints)
    assert read_joints(plain).inactive == frozenset()
