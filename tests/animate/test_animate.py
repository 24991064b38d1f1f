"""Animating real bundled clips on a synthetic strip figure: mesh validity, frame
selection, resampling, root motion, blend-in, depth order, rendering and input errors."""

from __future__ import annotations

import re

import numpy as np
import pytest
from synth import clip, strip_figure

from charanim.animate import animate, output_size, parse_frames
from charanim.animate.clip import heading, keep_heading
from charanim.animate.order import DepthOrder
from charanim.animate.targets import BONE_CHILD, BONE_PARENT
from charanim.camera.model import project
from charanim.data import motions
from charanim.errors import InputError
from charanim.skeleton import INDEX
from meshcheck import signed_areas


@pytest.mark.parametrize("name", motions())
@pytest.mark.parametrize("deformer", ["asap", "arap"])
def test_no_triangle_flips_on_real_clips(name, deformer):
    """Triangles keep their orientation on every real clip (in place, camera facing the
    figure), except in strips whose bone turned nearly end-on to the camera: a strip of a
    bone foreshortened to a fraction of its picture length is degenerate for both
    deformers (measured: flips only below 60 % of the length, in at most 0.7 % of the
    triangle-frames; none at all on the dance, wave and jumping-jacks clips)."""
    motion = clip(name)
    char = strip_figure(motion, 0)
    step = max(1, motion.n_frames // 60)
    anim = animate(char, motion, frames=f"::{step}", fps="clip", deformer=deformer, in_place=True)
    meshes = anim.meshes()
    assert np.isfinite(meshes.vertices).all()
    # The handles are met exactly: joints sit on the projected joints.
    np.testing.assert_allclose(meshes.vertices[:, char.joint_vertex], meshes.joints, atol=1e-6)
    flipped = signed_areas(meshes.vertices, char.triangles) <= 0
    x, x0 = meshes.joints, meshes.joints[0]
    shortened = np.linalg.norm(x[:, BONE_CHILD] - x[:, BONE_PARENT], axis=-1) / np.linalg.norm(
        x0[BONE_CHILD] - x0[BONE_PARENT], axis=-1
    )
    bone = char.vertex_bone_weights[char.triangles].sum(axis=1).argmax(axis=1)  # (T,)
    f, t = np.nonzero(flipped)
    assert (shortened[f, bone[t]] < 0.65).all(), shortened[f, bone[t]].max()
    assert flipped.mean() < 0.01
    if name in ("dance_rokoko_jesse", "wave_hello_fair", "jumping_jacks_cmu14"):
        assert flipped.sum() <= 2


def test_another_clip_is_aligned_to_the_start_pose(walk, figure):
    jump = clip("jump_fair")  # Z-up FAIR clip in other units, elsewhere in its world
    anim = animate(figure, jump, frames="::10", fps="clip")
    X0 = anim.poses[0]
    # Same heading, size and place as X_o up to the difference in pose.
    err = np.linalg.norm(X0 - figure.start_pose, axis=1).mean()
    assert err < 0.15 * walk.height()
    assert np.isfinite(anim.meshes().vertices).all()


def test_layer_seams_share_vertices(figure):
    """Stitched layers share their seam vertices (one index), so they stay together."""
    layers_of = [set() for _ in range(len(figure.start_vertices))]
    for t, layer in zip(figure.triangles, figure.triangle_layer, strict=True):
        for v in t:
            layers_of[v].add(int(layer))
    seam = [v for v, s in enumerate(layers_of) if len(s) > 1]
    assert INDEX["l_shoulder"] in seam and INDEX["r_shoulder"] in seam


def test_clip_frames_are_exact(walk, figure):
    anim = animate(figure, walk, frames="10:50:5", fps="clip", anchor=False)
    assert anim.n_frames == 8
    assert anim.fps == pytest.approx(walk.fps / 5)
    np.testing.assert_array_equal(anim.poses, walk.positions[10:50:5])
    np.testing.assert_array_equal(anim.source_frames, np.arange(10, 50, 5))
    joints = anim.meshes().joints
    np.testing.assert_allclose(joints, project(figure.P, walk.positions[10:50:5]), atol=1e-9)


def test_anchor_starts_at_the_picture(walk, figure):
    anim = animate(figure, walk, frames="40:80", fps="clip")
    shift = figure.start_pose[INDEX["pelvis"]] - walk.positions[40, INDEX["pelvis"]]
    shift[1] = 0.0
    np.testing.assert_allclose(anim.poses, walk.positions[40:80] + shift, atol=1e-12)


@pytest.mark.parametrize(
    ("frames", "fps", "expected"),
    [
        ("0:240", None, 60),  # 2 s of a 120 fps clip at the default 30 fps
        ("0:240", 24.0, 48),
        ("0:240:2", None, 60),
        ("0:240:8", None, 30),  # 15 fps selection: kept as it is
        ("0:241", 30.0, 60),
    ],
)
def test_resampling_gives_duration_times_fps(walk, figure, frames, fps, expected):
    anim = animate(figure, walk, frames=frames, fps=fps, anchor=False)
    assert walk.fps == pytest.approx(120.0, rel=1e-5)
    assert anim.n_frames == expected
    if fps is None and frames == "0:240":
        np.testing.assert_array_equal(anim.poses, walk.positions[0:240:4])


def test_resampling_interpolates_between_frames(walk, figure):
    anim = animate(figure, walk, frames="0:120", fps=48.0, anchor=False)
    # Output frame 1 shows time 1/48 s = clip frame 2.5.
    # (The CMU clip runs at 120.0005 fps, hence the tolerance.)
    mid = 0.5 * (walk.positions[2] + walk.positions[3])
    np.testing.assert_allclose(anim.poses[1], mid, rtol=0, atol=1e-4)
    assert anim.source_frames[1] == pytest.approx(2.5, abs=1e-4)


def test_in_place_pins_the_pelvis_horizontally(walk, figure):
    anim = animate(figure, walk, frames="::4", fps="clip", in_place=True)
    pelvis = anim.poses[:, INDEX["pelvis"]]
    want = np.broadcast_to(figure.start_pose[INDEX["pelvis"], [0, 2]], pelvis[:, [0, 2]].shape)
    np.testing.assert_allclose(pelvis[:, [0, 2]], want)
    np.testing.assert_allclose(pelvis[:, 1], walk.positions[::4, INDEX["pelvis"], 1])
    # An untilted, unrolled camera turns that into a fixed pelvis column in the picture.
    x = anim.meshes().joints[:, INDEX["pelvis"], 0]
    np.testing.assert_allclose(x, x[0], atol=1e-9)
    # Unpinned, the walk comes towards this camera: its first 500 frames stay well in front.
    moving = animate(figure, walk, frames="0:500:4", fps="clip", root_motion="keep")
    moving = moving.meshes().joints
    assert np.ptp(moving[:, INDEX["pelvis"], 0]) > 20


def test_a_clip_walking_past_the_camera_is_refused_by_name(walk, figure):
    """Root motion that brings the character to the camera would blow the picture up
    without bound (and flip it behind the camera): a clear error names the clip frame."""
    with pytest.raises(
        InputError,
        match=r"at clip frame \d+ the motion brings the character "
        r"within \d+% of the camera's distance at the start .*--in-place",
    ):
        animate(figure, walk, frames="::4", fps="clip", root_motion="keep")
    # By default the view follows the figure instead, and says so.
    anim = animate(figure, walk, frames="::4", fps="clip")
    assert anim.root_motion == "follow"
    assert any("the view follows the figure" in n for n in anim.notes), anim.notes


def test_keep_heading_takes_out_slow_turns_only():
    """A clip turned steadily by 180 degrees over 4 s with a +-10 degree sway of 1 Hz keeps
    facing one way (the sway stays, the turn goes); the pelvis does not move; a clip that
    faces one way is left as it is."""
    walk = clip("walk_cmu131_01")
    fps = 30.0
    base = np.repeat(walk.positions[:1], 120, axis=0)  # one pose, 4 s
    t = np.arange(120) / fps
    yaw = np.pi * t / t[-1] + np.radians(10.0) * np.sin(2 * np.pi * t)
    c, s = np.cos(yaw), np.sin(yaw)
    pelvis = base[:, INDEX["pelvis"]][:, None]
    d = base - pelvis
    turned = d.copy()
    turned[..., 0] = c[:, None] * d[..., 0] + s[:, None] * d[..., 2]
    turned[..., 2] = -s[:, None] * d[..., 0] + c[:, None] * d[..., 2]
    turned += pelvis
    np.testing.assert_allclose(heading(turned) - heading(turned)[0], yaw - yaw[0], atol=1e-9)
    kept = keep_heading(turned, fps)
    np.testing.assert_allclose(kept[:, INDEX["pelvis"]], turned[:, INDEX["pelvis"]])
    left = heading(kept) - heading(base[:1])[0]
    sway = yaw - np.pi * t / t[-1]
    # Where the 1 s window is full the turn is gone exactly and the sway is left.
    np.testing.assert_allclose(left[15:-15], sway[15:-15], atol=np.radians(1.0))
    assert np.ptp(heading(turned)) > np.radians(170.0)
    np.testing.assert_allclose(keep_heading(base, fps), base, atol=1e-9)
    # Towards a given facing: the start pose's.
    np.testing.assert_allclose(
        heading(keep_heading(base, fps, facing=heading(base[:1])[0] + 0.5)), heading(base) + 0.5
    )


def test_keep_heading_in_animate(figure):
    zombie = clip("zombie_walk_fair")
    anim = animate(figure, zombie, frames="::10", fps="clip", in_place=True, keep_heading=True)
    turn = heading(anim.poses) - heading(figure.start_pose[None])[0]
    assert np.abs(turn).max() < np.radians(45.0), np.degrees(np.abs(turn).max())
    free = animate(figure, zombie, frames="::10", fps="clip", in_place=True, keep_heading=False)
    assert np.ptp(heading(free.poses)) > np.radians(150.0)


def test_a_front_character_on_a_turning_clip_keeps_its_heading_by_default(figure, walk):
    """A front drawing has no side to turn to: on a clip that turns it (the zombie walk
    turns 223 degrees), its heading is kept by default, with a note; asked for, or on a clip
    that turns little, or for a side character, the poses are the clip's."""
    import dataclasses

    zombie = clip("zombie_walk_fair")
    kw = dict(frames="::10", fps="clip", in_place=True, projection="plain")
    assert figure.template == "front"
    default = animate(figure, zombie, **kw)
    note = " ".join(default.notes)
    assert re.search(r"turns the figure by (\d+) degrees", note), default.notes
    assert "--no-keep-heading" in note
    np.testing.assert_array_equal(
        default.poses, animate(figure, zombie, **kw, keep_heading=True).poses
    )
    free = animate(figure, zombie, **kw, keep_heading=False)
    assert np.ptp(heading(free.poses)) > np.radians(150.0)
    assert not any("turns the figure" in n for n in free.notes)
    jacks = clip("jumping_jacks_cmu14")  # turns 3 degrees
    little = animate(figure, jacks, **kw)
    assert not any("turns the figure" in n for n in little.notes)
    np.testing.assert_array_equal(
        little.poses, animate(figure, jacks, **kw, keep_heading=False).poses
    )
    side = animate(dataclasses.replace(figure, template="side"), zombie, **kw)
    np.testing.assert_array_equal(side.poses, free.poses)


def test_blend_in_starts_at_the_picture_pose(walk, figure):
    anim = animate(figure, walk, frames="200:400", fps=30.0, blend_in=0.5)
    np.testing.assert_allclose(anim.poses[0], figure.start_pose, atol=1e-12)
    meshes = anim.meshes()
    np.testing.assert_allclose(meshes.vertices[0], figure.start_vertices, atol=1e-6)
    plain = animate(figure, walk, frames="200:400", fps=30.0)
    np.testing.assert_allclose(anim.poses[15:], plain.poses[15:])  # 0.5 s at 30 fps
    bones = [(INDEX["l_hip"], INDEX["l_knee"]), (INDEX["r_elbow"], INDEX["r_wrist"])]
    for p, c in bones:  # limbs keep their length through the blend
        length = np.linalg.norm(anim.poses[:15, c] - anim.poses[:15, p], axis=-1)
        ends = [
            np.linalg.norm(figure.start_pose[c] - figure.start_pose[p]),
            np.linalg.norm(plain.poses[14, c] - plain.poses[14, p]),
        ]
        assert length.min() >= min(ends) - 1e-9 and length.max() <= max(ends) + 1e-9


def test_layer_order_follows_depth():
    # Two one-triangle layers; layer 1 nearer in frame 0, farther in frame 1.
    tris = np.array([[0, 1, 2], [3, 4, 5]])
    order = DepthOrder(tris, np.array([0, 1]), 2, 6)
    z = np.array([[5.0] * 3 + [3.0] * 3, [5.0] * 3 + [7.0] * 3])
    np.testing.assert_array_equal(order.layer_order(z), [[0, 1], [1, 0]])
    np.testing.assert_allclose(order.triangle_depth(z), [[5, 3], [5, 7]])
    tie = np.zeros((1, 6))
    np.testing.assert_array_equal(order.layer_order(tie), [[1, 0]])  # picture order


def test_frames_render(walk, figure):
    anim = animate(figure, walk, frames="0:40:10", fps="clip", backend="cpu", size=0.5)
    frames = list(anim)
    assert len(frames) == 4
    assert all(f.shape == (160, 120, 4) and f.dtype == np.uint8 for f in frames)
    assert (frames[0][..., 3] == 255).all()
    clear = animate(figure, walk, frames="0:20:10", fps="clip", backend="cpu", transparent=True)
    f = next(iter(clear))
    covered = f[..., 3] > 0
    assert 0.02 < covered.mean() < 0.6
    # The front arm (layer 0, red) is drawn over the body where they overlap.
    assert (f[covered][:, 0] > 0).any()


def test_backends_agree(walk, figure):
    # The fast CPU rasteriser within a level of the reference; whatever "auto" picks
    # (wgpu on a GPU) about the same picture.
    frames = {
        b: list(animate(figure, walk, frames="0:20:10", fps="clip", backend=b))
        for b in ("reference", "cpu", "auto")
    }
    for ref, fast, auto in zip(*frames.values(), strict=True):
        assert np.abs(fast.astype(int) - ref.astype(int)).max() <= 1
        diff = np.abs(auto.astype(int) - ref.astype(int)).max(axis=-1)
        assert (diff > 40).mean() < 0.01


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"frames": "5:5"}, r"frames 5:5 select no frame"),
        ({"frames": "1-5"}, r"frames '1-5' is not START:STOP\[:STEP\]"),
        ({"frames": "0:10:0"}, r"STEP must be at least 1"),
        ({"frames": "9999:"}, r"START 9999 is past the clip's last frame"),
        ({"frames": "-3:"}, r"START must be a non-negative integer"),
        ({"fps": 0}, r"fps must be positive, got 0"),
        ({"fps": -24.0}, r"fps must be positive, got -24.0"),
        ({"fps": "fast"}, r"fps must be positive, got 'fast'"),
        ({"size": "12x"}, r"size '12x' is neither WIDTHxHEIGHT"),
        ({"size": (0, 10)}, r"size must be positive, got 0x10"),
        ({"size": 0.0}, r"size scale must be positive"),
        ({"size": (40000, 10)}, r"more than 16384 pixels a side"),
        ({"deformer": "lsd"}, r"deformer must be one of asap, arap"),
        ({"blend_in": -1.0}, r"blend_in must be a non-negative number of seconds"),
        ({"backend": "tpu"}, r"backend must be one of"),
    ],
)
def test_bad_arguments(walk, figure, kwargs, message):
    with pytest.raises(InputError, match=message):
        animate(figure, walk, **kwargs)


def test_parse_frames_defaults():
    assert parse_frames(None, 10).indices.tolist() == list(range(10))
    assert parse_frames("::3", 10).indices.tolist() == [0, 3, 6, 9]
    assert parse_frames("4:", 10).indices.tolist() == list(range(4, 10))
    assert parse_frames(slice(2, 100), 10).indices.tolist() == list(range(2, 10))
    assert output_size("1280x720", 640, 480) == (1280, 720)
    assert output_size(0.5, 641, 480) == (320, 240)


def test_layers_are_drawn_far_to_near(walk, figure):
    """Where the front arm (layer 0, red) covers the body (layer 1, blue), the nearer of the
    two wins, whichever layer index it has."""
    anim = animate(figure, walk, frames="0:1", backend="cpu", transparent=True)
    V = figure.start_vertices.copy()
    arm = np.unique(figure.triangles[figure.triangle_layer == 0])
    body = np.unique(figure.triangles[figure.triangle_layer == 1])
    only_arm = np.setdiff1d(arm, body)
    # Slide the arm onto the torso's middle.
    spine = V[INDEX["spine"]]
    V[only_arm] += spine - V[only_arm].mean(axis=0)
    x, y = np.round(spine).astype(int)
    z = np.full(len(V), 10.0)
    near, far = z.copy(), z.copy()
    near[only_arm], far[only_arm] = 5.0, 20.0
    in_front = anim.draw(V, near)[y, x]
    behind = anim.draw(V, far)[y, x]
    assert in_front[0] > in_front[2]  # red over blue
    assert behind[2] > behind[0]  # blue over red


@pytest.mark.parametrize("n", [1, 2, 7, 779])
@pytest.mark.parametrize("size", [1, 2, 3, 16, 61, 2000])
def test_moving_average_is_scipys_uniform_filter(n, size):
    from scipy.ndimage import uniform_filter1d

    from charanim.animate.clip import moving_average

    x = np.cumsum(np.random.default_rng(n * 31 + size).normal(size=n)) * 3.0
    want = uniform_filter1d(x, size, mode="nearest")
    np.testing.assert_allclose(moving_average(x, size), want, rtol=0, atol=1e-10)


def test_moving_average_refuses_an_empty_window():
    from charanim.animate.clip import moving_average

    with pytest.raises(InputError, match="at least one value, got 0"):
        moving_average(np.zeros(5), 0)
