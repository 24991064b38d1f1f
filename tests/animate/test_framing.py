"""Root motion and framing (charanim.animate.framing): each mode does what it says, a clip
that walks out of the picture stays in view by default, and clips written in other
conventions (Z-up, metres, far from the origin) animate like their originals."""

from __future__ import annotations

import argparse
import re

import numpy as np
import pytest
from bvh_twins import Y_TO_Z_UP, make_twin
from synth import clip

from charanim.animate import animate
from charanim.animate.framing import (
    MAX_ZOOM,
    background_views,
    choose_root_motion,
    follow_offsets,
    shown_share,
)
from charanim.data import motion_path
from charanim.errors import InputError
from charanim.motion import load_motion
from charanim.skeleton import INDEX

PELVIS = INDEX["pelvis"]


def _coverage(anim) -> np.ndarray:
    """(F,) opaque pixels of each rendered frame."""
    return np.array([int((f[..., 3] >= 128).sum()) for f in anim])


def test_follow_offsets_follow_a_steady_walk_exactly_and_keep_the_sway():
    """A pelvis walking steadily along x with a 2 Hz sideways sway: the running mean (odd
    window, track continued point-symmetrically) takes out the walk exactly, to the last
    frame, leaves the sway (its mean over the 1 s window is zero), and is zero at frame 0."""
    fps, n = 30.0, 120
    t = np.arange(n) / fps
    poses = np.zeros((n, len(INDEX), 3))
    sway = 2.0 * np.sin(2 * np.pi * 2.0 * t)
    poses[:, :, 0] = 50.0 * t[:, None]
    poses[:, :, 2] = sway[:, None]
    poses[:, :, 1] = 90.0
    d = follow_offsets(poses, fps)
    np.testing.assert_array_equal(d[0], 0.0)
    np.testing.assert_allclose(d[:, 0], 50.0 * t, atol=1e-9)  # the walk, to the end
    np.testing.assert_array_equal(d[:, 1], 0.0)  # heights are kept
    # In the middle the 31-frame mean of the 2 Hz sway is 1/31 of one sample: the sway stays.
    left = poses[:, PELVIS, 2] - d[:, 2]
    np.testing.assert_allclose(left[15:-15], sway[15:-15] - sway[0], atol=0.1)
    assert np.ptp(left) > 3.5
    with pytest.raises(InputError, match="fps must be positive"):
        follow_offsets(poses, 0.0)


def test_background_views_against_the_pinhole():
    """The view of the background plane from a camera moved by d: a sideways move at the
    plane's depth pans by f dx / z; a move away magnifies by the depth ratio about the
    figure's place; frame 0 is the identity; the zoom is held within MAX_ZOOM."""
    K = np.array([[500.0, 0, 160], [0, 500.0, 120], [0, 0, 1]])
    R, C = np.eye(3), np.zeros(3)
    p0 = np.array([0.0, 0.0, 100.0])
    d = np.array([[0, 0, 0], [10.0, 0, 0], [0, 0, 50.0], [0, 0, -99.0], [0, 0, 1000.0]])
    M = background_views(p0, d, K, R, C)
    np.testing.assert_allclose(M[0], [[1, 0, 0], [0, 1, 0]], atol=1e-12)
    # The figure would be 50 px right of (160, 120): that background point is brought back.
    a = np.array([160.0 + 500 * 10 / 100, 120.0])
    np.testing.assert_allclose(M[1, :, :2] @ a + M[1, :, 2], [160, 120])
    np.testing.assert_allclose(M[1, :, :2], np.eye(2))
    np.testing.assert_allclose(M[2, :, :2], 1.5 * np.eye(2))
    np.testing.assert_allclose(M[2, :, :2] @ [160, 120] + M[2, :, 2], [160, 120])
    np.testing.assert_allclose(M[3, 0, 0], 1 / MAX_ZOOM)
    np.testing.assert_allclose(M[4, 0, 0], MAX_ZOOM)


def test_each_root_motion_mode_does_what_it_says(walk, figure):
    """keep: the clip's (anchored) travel; in-place: the pelvis pinned horizontally;
    follow: the smoothed travel taken out, the background moved instead."""
    kw = dict(frames="0:500:4", fps="clip", framing="picture")
    keep = animate(figure, walk, **kw, root_motion="keep")
    assert keep.root_motion == "keep" and keep.background_view is None
    travel = walk.positions[0:500:4, PELVIS] - walk.positions[0, PELVIS]
    got = keep.poses[:, PELVIS] - keep.poses[0, PELVIS]
    np.testing.assert_allclose(got, travel, atol=1e-9)

    pinned = animate(figure, walk, **kw, root_motion="in-place")
    np.testing.assert_allclose(np.ptp(pinned.poses[:, PELVIS, [0, 2]], axis=0), 0.0, atol=1e-9)
    np.testing.assert_array_equal(pinned.poses, animate(figure, walk, **kw, in_place=True).poses)

    follow = animate(figure, walk, **kw, root_motion="follow")
    d = follow_offsets(keep.poses, follow.fps)
    np.testing.assert_allclose(follow.poses, keep.poses - d[:, None], atol=1e-9)
    assert np.ptp(d[:, [0, 2]], axis=0).max() > 10  # the walk's travel went out
    assert follow.background_view is not None
    np.testing.assert_allclose(follow.background_view[0], [[1, 0, 0], [0, 1, 0]], atol=1e-9)
    assert np.abs(follow.background_view[-1, :, 2]).max() > 10  # ... and moved the background
    # The pelvis stays near its place on the floor (0.29 of the travel measured: the
    # stride's sway and the corners of the walk's turn are left) and in the picture (its
    # height is the clip's: the walk crouches).
    ground = np.ptp(follow.poses[:, PELVIS, [0, 2]], axis=0).max()
    assert ground < 0.35 * np.ptp(keep.poses[:, PELVIS, [0, 2]], axis=0).max()
    x = follow.meshes().joints[:, PELVIS, 0]
    assert np.ptp(x) < 0.3 * np.ptp(keep.meshes().joints[:, PELVIS, 0])

    with pytest.raises(InputError, match="root_motion must be one of keep, follow, in-place"):
        animate(figure, walk, root_motion="orbit")
    with pytest.raises(InputError, match="contradicts"):
        animate(figure, walk, root_motion="keep", in_place=True)


def test_a_clip_that_walks_out_of_the_picture_stays_in_view_by_default(walk, figure):
    """The walk leaves the strip figure's picture with its travel kept (fewer than half of
    frame 0's pixels in some frames); by default the view follows it and every frame shows
    at least half of them; a clip that stays in view keeps its travel."""
    kw = dict(frames="0:700:50", fps="clip", transparent=True, backend="cpu", size=0.5)
    kept = _coverage(
        animate(figure, walk, **kw, root_motion="keep", anchor=False, framing="picture")
    )
    assert (kept < 0.5 * kept[0]).any(), kept / kept[0]
    default = animate(figure, walk, **kw, anchor=False)
    assert default.root_motion == "follow"
    shown = _coverage(default)
    assert (shown >= 0.5 * shown[0]).all(), shown / shown[0]
    jacks = clip("jumping_jacks_cmu14")
    still = animate(figure, jacks, frames="0:400:40", fps="clip", framing="picture")
    assert still.root_motion == "keep" and still.notes == []


def test_choose_root_motion_keeps_what_stays_in_view():
    """Against a camera at the origin looking down +z: a figure that stays in view and at
    its depth is kept; one that walks out sideways, or away beyond the depth factor, is
    followed, and the note names the first such clip frame."""
    K = np.array([[400.0, 0, 159.5], [0, 400.0, 199.5], [0, 0, 1]])
    R, C = np.eye(3), np.zeros(3)
    jacks = clip("jumping_jacks_cmu14").positions[:60]
    X = jacks - jacks[0, PELVIS] + [0.0, 0.0, 150.0]
    assert shown_share(X, K, R, C, (320, 400)).min() > 0.95
    assert choose_root_motion(X, K, R, C, (320, 400), 30.0).mode == "keep"
    side = X + np.linspace(0, 200, 60)[:, None, None] * [1.0, 0, 0]
    plan = choose_root_motion(side, K, R, C, (320, 400), 30.0, source_frames=np.arange(60) + 7)
    assert plan.mode == "follow"
    k = int(np.argmax(shown_share(side, K, R, C, (320, 400)) < 0.9))
    assert f"at clip frame {k + 7}" in plan.note and "leaves the picture" in plan.note
    # A narrow picture that the raised arms reach out of without any travel: kept.
    narrow = shown_share(X, K, R, C, (150, 400))
    assert narrow.min() < 0.9
    assert choose_root_motion(X, K, R, C, (150, 400), 30.0).mode == "keep"
    away = X + np.linspace(0, 150, 60)[:, None, None] * [0, 0, 1.0]
    plan = choose_root_motion(away, K, R, C, (320, 400), 30.0)
    assert plan.mode == "follow" and "far from the camera" in plan.note


def test_a_walk_that_would_float_up_the_picture_is_followed():
    """A camera looking 30 degrees down (as the fits of drawings often do) sees a walk away
    along the floor rise up the picture: here it stays in view and within the depth factor,
    yet the pelvis rises by more than FLOAT_SHARE of the figure's height, so the default
    follows it and says why; the same walk seen level is kept."""
    from charanim.animate.framing import DEPTH_FACTOR, FLOAT_SHARE

    jacks = clip("jumping_jacks_cmu14").positions[:60]
    X = jacks - jacks[0, PELVIS]
    tall = float(np.ptp(X[0, :, 1]))
    a = np.radians(30.0)
    # World-to-camera rotation of a camera whose optical axis points along +z, 30 deg down.
    R = np.array([[1.0, 0, 0], [0, np.cos(a), np.sin(a)], [0, -np.sin(a), np.cos(a)]])
    C = -2.6 * tall * R[2]  # 2.6 heights back along the optical axis from the pelvis
    K = np.array([[400.0, 0, 159.5], [0, 400.0, 199.5], [0, 0, 1]])
    away = X + np.linspace(0, 1.2 * tall, 60)[:, None, None] * [0, 0, 1.0]
    size = (320, 400)
    assert shown_share(away, K, R, C, size).min() > 0.95
    depth = (away[:, PELVIS] - C) @ R[2]
    assert depth.max() / depth[0] < DEPTH_FACTOR
    rows = (away[:, PELVIS] - C) @ R.T
    rows = 400.0 * rows[:, 1] / rows[:, 2] + 199.5
    q0 = (X[0] - C) @ R.T
    height_px = np.ptp(400.0 * q0[:, 1] / q0[:, 2])
    assert np.ptp(rows) > FLOAT_SHARE * height_px  # it rises on the picture
    plan = choose_root_motion(away, K, R, C, size, 30.0)
    assert plan.mode == "follow" and "lifts the figure off its floor" in plan.note
    level, C_level = np.eye(3), np.array([0.0, 0.0, -2.6 * tall])
    assert choose_root_motion(away, K, level, C_level, size, 30.0).mode == "keep"


def test_follow_draws_the_picture_then_moves_the_background(walk, figure):
    """Frame 0 of a followed clip is the kept clip's frame 0 (the picture); later, the
    figure's pixels are where the follow poses put them and the background has moved."""
    import dataclasses

    h, w = figure.height, figure.width
    yy, xx = np.mgrid[0:h, 0:w]
    bg = np.full((h, w, 4), 255, dtype=np.uint8)
    bg[..., 0] = 255 * (((yy // 16) + (xx // 16)) % 2)  # a checker that shows a move
    bg[..., 1] = (255 * xx / w).astype(np.uint8)
    figure = dataclasses.replace(figure, background=bg)
    kw = dict(frames="0:600:150", fps="clip", backend="cpu", framing="picture")
    keep = list(animate(figure, walk, **kw, root_motion="keep", anchor=False))
    follow_anim = animate(figure, walk, **kw, root_motion="follow", anchor=False)
    follow = list(follow_anim)
    np.testing.assert_array_equal(follow[0], keep[0])
    clear = list(animate(figure, walk, **kw, root_motion="follow", anchor=False, transparent=True))
    for f, c in zip(follow[1:], clear[1:], strict=True):
        inside = c[..., 3] == 255
        np.testing.assert_allclose(f[inside][:, :3], c[inside][:, :3], atol=1)
    bg = bg[..., :3].astype(int)
    outside = clear[-1][..., 3] == 0
    assert np.abs(follow[-1][..., :3].astype(int) - bg)[outside].mean() > 1.0
    # The encoder's planes of a moving background are its frames' (BT.709, 4:2:0).
    from yuvcheck import yuv420p_reference

    planes = next(iter(follow_anim.yuv420p_frames()))
    assert np.abs(planes - yuv420p_reference(follow[0])).max() <= 1.0


@pytest.fixture(scope="module")
def twins(tmp_path_factory):
    """The CMU walk (Y-up, CMU units), its Z-up twin, and its twin in 1/100 of the units
    standing far from the origin."""
    folder = tmp_path_factory.mktemp("twins")
    src = motion_path("walk_cmu131_01")
    return {
        "original": src,
        "z-up": make_twin(src, folder / "walk_zup.bvh", turn=Y_TO_Z_UP),
        "metres, far": make_twin(src, folder / "walk_m.bvh", scale=0.01, shift=(40.0, 0, -25.0)),
    }


def test_twins_load_as_the_same_motion(twins):
    original = load_motion(twins["original"])
    zup = load_motion(twins["z-up"])
    far = load_motion(twins["metres, far"])
    assert (original.up_axis, zup.up_axis, far.up_axis) == ("y", "z", "y")
    np.testing.assert_allclose(zup.positions, original.positions, atol=1e-5)
    np.testing.assert_allclose(
        (far.positions - [40.0, 0, -25.0]) / 0.01, original.positions, atol=1e-3
    )


def test_z_up_and_metre_twins_animate_like_the_original(twins):
    """Through the whole pipeline (camera fit, shape, deformation, framing) on the bundled
    ad_char1: the twins' handles land within 0.05 px of the original's, the same root motion
    is chosen, and the silhouettes agree (IoU > 0.97; the shapes are rebuilt from fits that
    agree to ~1e-8, and the outline snapping may place a vertex differently)."""
    from charanim.commands.animate import _character

    out = {}
    for tag, path in twins.items():
        m = load_motion(path)
        c = _character(
            argparse.Namespace(character="ad_char1", joints=None, mask=None, quiet=True), m
        )
        a = animate(c, m, frames="0:600:60", transparent=True, backend="cpu", size=0.5)
        alpha = np.stack([f[..., 3] >= 128 for f in a])
        out[tag] = (a.meshes().joints, a.root_motion, alpha)
    joints, mode, alpha = out["original"]
    assert mode == "follow"  # the walk leaves ad_char1's picture
    for tag in ("z-up", "metres, far"):
        j, md, al = out[tag]
        assert md == mode, tag
        np.testing.assert_allclose(j, joints, atol=0.05, err_msg=tag)
        iou = (al & alpha).sum(axis=(1, 2)) / (al | alpha).sum(axis=(1, 2))
        assert iou.min() > 0.97, (tag, iou)


def test_the_repro_command_works_without_flags(tmp_path, capsys):
    """``charanim animate ad_char1 --motion zombie_walk_fair`` refused at clip frame 345
    (the walk nears the camera); by default it now follows the figure and keeps it facing
    the viewer, saying both. ``--root-motion keep`` still refuses by name; ``--in-place``
    is ``--root-motion in-place`` and contradicts any other mode."""
    from charanim.cli import main

    out = tmp_path / "z.gif"
    base = ["animate", "ad_char1", "--motion", "zombie_walk_fair", "--size", "0.25"]
    code = main([*base, "-o", str(out), "--frames", "::8"])
    io = capsys.readouterr()
    assert code == 0, io.err
    assert out.is_file() and "98 frames" in io.out
    assert "note: the clip's travel" in io.err and "the view follows the figure" in io.err
    assert "note: clip zombie_walk_fair turns the figure by" in io.err
    # Its arms reach towards the camera: drawn swung out to the sides (twisted perspective).
    assert "note: the arms of clip zombie_walk_fair reach towards or away" in io.err
    code = main([*base, "-o", str(out), "--root-motion", "keep"])
    io = capsys.readouterr()
    assert code != 0 and re.search(r"at clip frame 34\d the motion brings the character", io.err)
    code = main([*base, "-o", str(out), "--in-place", "--root-motion", "follow"])
    io = capsys.readouterr()
    assert code != 0 and "--in-place contradicts --root-motion follow" in io.err


def test_the_extended_background_continues_the_pictures_colours():
    """One colour extends in that colour (it used to fade to white far from the picture: a
    follow camera that zoomed in on a drawing's grey paper showed a white page); the picture
    is kept pixel for pixel, and right beyond a border the extension mirrors it."""
    from charanim.animate.framing import extended_background

    for channels in (3, 4):
        grey = np.full((602, 508, channels), 140, np.uint8)
        wide = extended_background(grey, (1806, 1806, 1806, 1806))
        assert wide.shape == (602 + 2 * 1806, 508 + 2 * 1806, channels)
        assert wide.min() == wide.max() == 140
    rng = np.random.default_rng(0)
    left_half = np.full((120, 40, 3), (200, 40, 40), np.uint8)
    picture = np.concatenate([left_half, np.full((120, 40, 3), (30, 30, 220), np.uint8)], 1)
    picture[:, :40] += rng.integers(0, 20, (120, 40, 3), dtype=np.uint8)
    out = extended_background(picture, (50, 10, 60, 0))
    np.testing.assert_array_equal(out[10:130, 50:130], picture)
    # Just beyond the left border the red half goes on, beyond the right the blue one.
    assert out[40:100, 35:48, 0].mean() > 150 and out[40:100, 35:48, 2].mean() < 90
    assert out[40:100, 132:145, 2].mean() > 150 and out[40:100, 132:145, 0].mean() < 90
    # Far out, no colour the picture does not have.
    assert out[..., 0].max() <= picture[..., 0].max() and out[..., 2].max() <= 220
