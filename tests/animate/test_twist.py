"""Twisted perspective (issue 17, "Facing"): arms that reach in depth, swung out sideways."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from synth import clip, strip_figure

import charanim
from charanim.animate import DEFAULT_PROJECTION, animate
from charanim.animate.twist import LIMB_GROUPS, twisted_poses
from charanim.cli import main
from charanim.errors import InputError
from charanim.skeleton import INDEX, JOINTS

ARM = [INDEX[j] for j in ("l_shoulder", "l_elbow", "l_wrist")]
FPS = 30.0


def _reaching_clip(figure, n=60):
    """The figure's start pose with its left arm held straight towards the camera,
    horizontal, bobbing +-30 degrees up and down once a second."""
    X_o = np.asarray(figure.start_pose, dtype=np.float64)
    toward = -np.asarray(figure.R, dtype=np.float64)[2]
    toward[1] = 0.0
    toward /= np.linalg.norm(toward)
    up = np.array([0.0, 1.0, 0.0])
    upper = np.linalg.norm(X_o[ARM[1]] - X_o[ARM[0]])
    fore = np.linalg.norm(X_o[ARM[2]] - X_o[ARM[1]])
    a = np.radians(30.0) * np.sin(2 * np.pi * np.arange(n) / FPS)
    u = np.cos(a)[:, None] * toward + np.sin(a)[:, None] * up  # (n, 3)
    X = np.repeat(X_o[None], n, axis=0)
    X[:, ARM[1]] = X[:, ARM[0]] + upper * u
    X[:, ARM[2]] = X[:, ARM[1]] + fore * u
    return X


@pytest.fixture(scope="module")
def figure():
    return strip_figure(clip("walk_cmu131_01"), 0)


def test_an_arm_reaching_towards_the_camera_is_turned_sideways(figure):
    """Plainly projected, an arm held towards the camera is a stub at the shoulder (its
    projection under 60 % of its length in the picture in most frames, under 20 % where it
    points at the camera); twisted, it is drawn at full
    length out to the character's own side (the picture's right for a figure facing the
    camera), and its bob up and down is seen as the wrist's travel."""
    X = _reaching_clip(figure)
    motion = dataclasses.replace(clip("walk_cmu131_01"), positions=X, frame_time=1.0 / FPS)
    x_o = np.asarray(figure.start_vertices, dtype=np.float64)[figure.joint_vertex][ARM]
    length = np.linalg.norm(np.diff(x_o, axis=0), axis=-1).sum()
    out = {}
    for projection in ("plain", "twisted"):
        anim = animate(figure, motion, fps="clip", align=False, projection=projection)
        assert np.isfinite(anim.meshes().vertices).all()
        x = anim.meshes().joints[:, ARM]
        out[projection] = (x, np.linalg.norm(np.diff(x, axis=1), axis=-1).sum(axis=1) / length)
    (_, lp), (xt, lt) = out["plain"], out["twisted"]
    assert np.median(lp) < 0.6 and lp.min() < 0.2, lp
    assert lt.min() > 0.9, lt.min()
    # Outward: the wrist on the far side of the shoulder from the body's centre line.
    assert ((xt[:, 2, 0] - xt[:, 0, 0]) > 0.75 * length).all()
    # The bob reads as the wrist moving up and down by about 2 sin 30 deg of the arm.
    assert np.ptp(xt[:, 2, 1]) > 0.8 * length, np.ptp(xt[:, 2, 1]) / length


def test_twisting_is_a_rotation_of_the_limbs_only():
    """Bone lengths stay, the trunk, the limbs' roots and (by default) the legs do not move;
    a clip whose arms move more sideways than in depth is returned as it is."""
    zombie = clip("zombie_walk_fair")
    X = np.asarray(zombie.positions[::4], dtype=np.float64)
    fps = zombie.fps / 4
    T, turned = twisted_poses(X, fps)
    assert turned == ("arms",)
    arms = {INDEX[j] for limb in LIMB_GROUPS["arms"] for j in limb.joints}
    still = [j for j in range(len(JOINTS)) if j not in arms]
    np.testing.assert_array_equal(T[:, still], X[:, still])
    for limb in LIMB_GROUPS["arms"]:
        chain = [INDEX[limb.root], *(INDEX[j] for j in limb.joints)]
        np.testing.assert_allclose(
            np.linalg.norm(np.diff(T[:, chain], axis=1), axis=-1),
            np.linalg.norm(np.diff(X[:, chain], axis=1), axis=-1),
            rtol=1e-12,
        )
        # Turned about the vertical: each joint keeps its height.
        np.testing.assert_allclose(T[:, chain, 1], X[:, chain, 1], rtol=0, atol=1e-9)
    # The arms moved, and continuously: no frame-to-frame jump beyond the clip's own.
    assert np.abs(T - X).max() > 0.2 * zombie.height()
    step_t = np.linalg.norm(np.diff(T[:, list(arms)], axis=0), axis=-1).max()
    step_x = np.linalg.norm(np.diff(X[:, list(arms)], axis=0), axis=-1).max()
    assert step_t < 2.0 * step_x, (step_t, step_x)
    jacks = clip("jumping_jacks_cmu14")  # arms swing sideways
    J = np.asarray(jacks.positions[::4], dtype=np.float64)
    same, none = twisted_poses(J, jacks.fps / 4)
    assert none == ()
    np.testing.assert_array_equal(same, J)


def test_projection_in_animate(figure):
    """``projection="twisted"`` turns the zombie's reaching arms with a note, nothing else;
    ``None`` is the default projection of a front character and plain for a side one;
    unknown values and a twisted side character are refused by name."""
    zombie = clip("zombie_walk_fair")
    kw = dict(frames="::10", fps="clip", in_place=True)
    plain = animate(figure, zombie, **kw, projection="plain")
    twisted = animate(figure, zombie, **kw, projection="twisted")
    assert (plain.projection, twisted.projection) == ("plain", "twisted")
    assert any("twisted perspective" in n for n in twisted.notes), twisted.notes
    assert not any("twisted perspective" in n for n in plain.notes)
    arms = [INDEX[j] for limb in LIMB_GROUPS["arms"] for j in limb.joints]
    rest = [j for j in range(len(JOINTS)) if j not in arms]
    np.testing.assert_array_equal(plain.poses[:, rest], twisted.poses[:, rest])
    assert not np.allclose(plain.poses[:, arms], twisted.poses[:, arms])
    default = animate(figure, zombie, **kw)
    assert default.projection == DEFAULT_PROJECTION == "twisted"
    np.testing.assert_array_equal(default.poses, twisted.poses)
    side = dataclasses.replace(figure, template="side")
    assert animate(side, zombie, **kw).projection == "plain"
    with pytest.raises(InputError, match=r"projection 'twisted' needs a front-template"):
        animate(side, zombie, **kw, projection="twisted")
    with pytest.raises(InputError, match=r"projection must be one of plain, twisted, got 'x'"):
        animate(figure, zombie, **kw, projection="x")
    api = charanim.api.animate(figure, "zombie_walk_fair", **kw, projection="twisted")
    np.testing.assert_array_equal(api.poses, twisted.poses)
    np.testing.assert_array_equal(
        figure.animate(zombie, **kw, projection="twisted").poses, twisted.poses
    )


def test_projection_flag(figure, tmp_path, capsys):
    folder = tmp_path / "figure"
    figure.save(folder)
    base = ["animate", str(folder), "--motion", "zombie_walk_fair", "--frames", "0:400:40"]
    base += ["--in-place", "--size", "0.5"]
    frames = {}
    for projection in ("plain", "twisted"):
        out = tmp_path / projection
        code = main([*base, "--projection", projection, "-o", str(out)])
        err = capsys.readouterr().err
        assert code == 0, err
        assert ("twisted perspective" in err) == (projection == "twisted"), err
        frames[projection] = sorted(out.glob("*.png"))
    assert len(frames["plain"]) == len(frames["twisted"]) == 10
    assert any(
        a.read_bytes() != b.read_bytes()
        for a, b in zip(frames["plain"], frames["twisted"], strict=True)
    )
    with pytest.raises(SystemExit) as exc:
        main([*base, "--projection", "sideways", "-o", str(tmp_path / "x.mp4")])
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert re.search(r"--projection: invalid choice: 'sideways'", err), err


def _forearm_to_head(joints, start):
    """(F,) nearest distance of either projected forearm to the head joint, over the
    picture's head-to-neck distance (the head disc's radius of benches/bench_twist.py)."""
    head = joints[:, INDEX["head"]][:, None]
    a = joints[:, [INDEX["l_elbow"], INDEX["r_elbow"]]]
    b = joints[:, [INDEX["l_wrist"], INDEX["r_wrist"]]]
    ab = b - a
    t = np.clip(((head - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    d = np.linalg.norm(a + t[..., None] * ab - head, axis=-1).min(axis=1)
    return d / np.linalg.norm(start[INDEX["head"]] - start[INDEX["neck"]])


def test_the_zombie_walk_keeps_its_arms_off_ad_char1s_face():
    """The issue's pair (``charanim animate ad_char1 --motion zombie_walk_fair``): plainly,
    a forearm of the deformed mesh crosses the head disc in most frames (measured 61.5 % of
    all 779); by default (twisted) in none, and the arms keep at least 90 % of their
    length in the picture in nine frames out of ten (plainly: 54 %)."""
    zombie = clip("zombie_walk_fair")
    character = charanim.prepare("ad_char1", motion=zombie)
    assert character.template == "front"
    start = np.asarray(character.start_vertices)[character.joint_vertex]
    arm = [INDEX[j] for j in ("l_shoulder", "l_elbow", "l_wrist")]
    length = np.linalg.norm(np.diff(start[arm], axis=0), axis=-1).sum()
    share, reach = {}, {}
    for projection in ("plain", None):
        joints = animate(character, zombie, projection=projection).meshes().joints
        share[projection] = (_forearm_to_head(joints, start) < 1.0).mean()
        reach[projection] = np.percentile(
            np.linalg.norm(np.diff(joints[:, arm], axis=1), axis=-1).sum(axis=1) / length, 10
        )
    assert share["plain"] > 0.4, share
    assert share[None] == 0.0, share
    assert reach[None] > 0.9 > 0.7 > reach["plain"], reach
