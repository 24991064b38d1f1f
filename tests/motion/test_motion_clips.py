"""load_motion on the real clips: up axis, Y-up world, left and right, rigid bones, height."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bvh_synth import POS3, ROT3, Node, bvh_text, n_channels, write

import charanim
from charanim.errors import InputError
from charanim.motion import Motion, detect_up_axis, load_motion, read_bvh, up_rotation
from charanim.skeleton import BONES, JOINTS

MOTIONS = Path(charanim.__file__).parent / "data" / "motions"
CLIPS = sorted(p.stem for p in MOTIONS.glob("*.bvh"))
UP = {c: "z" if c.endswith("_fair") else "y" for c in CLIPS}
WALKS = ("walk_cmu131_01", "zombie_walk_fair")
# head-to-crown height above the lower ankle, file units (SOURCES.md gives head-to-ankle
# about 22-23 CMU units and 34-40 FAIR units; the Rokoko clip is in cm)
HEIGHT = {"cmu": (21.0, 26.0), "fair": (34.0, 46.0), "rokoko": (130.0, 200.0)}


def _family(clip: str) -> str:
    return "cmu" if "cmu" in clip else "fair" if clip.endswith("_fair") else "rokoko"


@pytest.fixture(scope="module", params=CLIPS)
def motion(request) -> Motion:
    return load_motion(MOTIONS / f"{request.param}.bvh")


def test_shapes_and_metadata(motion):
    bvh = motion.bvh
    f, jb = bvh.n_frames, len(bvh.joint_names)
    assert motion.positions.shape == (f, len(JOINTS), 3) and motion.positions.dtype == np.float64
    assert motion.bvh_positions.shape == (f, jb, 3)
    assert motion.bvh_rotations.shape == (f, jb, 3, 3)
    assert all(v.shape == (f, 3) for v in motion.extras.values())
    assert set(motion.extras) == {"head_top", "l_hand", "r_hand", "l_toe", "r_toe"}
    assert motion.n_frames == f and motion.frame_time == bvh.frame_time
    assert motion.fps == pytest.approx(1.0 / bvh.frame_time)
    assert motion.name in CLIPS and motion.bvh_joint_names == bvh.joint_names
    assert np.isfinite(motion.positions).all()


def test_up_axis_is_detected(motion):
    assert motion.up_axis == UP[motion.name]


def test_head_is_above_the_ankles(motion):
    head = motion.joint("head")[:, 1]
    ankles = np.maximum(motion.joint("l_ankle")[:, 1], motion.joint("r_ankle")[:, 1])
    assert (head > ankles).mean() >= 0.99
    assert (motion.joint("neck")[:, 1] > motion.joint("pelvis")[:, 1]).mean() >= 0.99


def test_normalisation_is_a_proper_rotation(motion):
    raw, _ = motion.bvh.forward_kinematics()
    r = up_rotation(motion.up_axis)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(motion.bvh_positions, raw @ r.T, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(motion.bvh_rotations), 1.0, atol=1e-9)
    # distances survive: bone lengths are those of the file
    i = motion.bvh_joint_names.index("Head")
    np.testing.assert_allclose(
        np.linalg.norm(motion.bvh_positions[:, i] - motion.bvh_positions[:, 0], axis=1),
        np.linalg.norm(raw[:, i] - raw[:, 0], axis=1),
    )


def _forward(motion: Motion) -> np.ndarray:
    """Horizontal facing direction per frame from the feet: ankle -> toe tip."""
    toe = 0.5 * (motion.extras["l_toe"] + motion.extras["r_toe"])
    ankle = 0.5 * (motion.joint("l_ankle") + motion.joint("r_ankle"))
    f = toe - ankle
    f[:, 1] = 0.0
    return f


def test_left_is_the_characters_left(motion):
    # with up u and forward f, the character's left is u x f
    left = np.cross([0.0, 1.0, 0.0], _forward(motion))
    for a, b in (("l_hip", "r_hip"), ("l_shoulder", "r_shoulder"), ("l_knee", "r_knee")):
        side = np.einsum("fi,fi->f", motion.joint(a) - motion.joint(b), left)
        assert (side > 0).mean() >= 0.95, (a, b)


@pytest.mark.parametrize("clip", WALKS)
def test_walks_go_where_the_feet_point(clip):
    m = load_motion(MOTIONS / f"{clip}.bvh")
    velocity = np.diff(m.joint("pelvis"), axis=0)
    along = np.einsum("fi,fi->f", velocity, _forward(m)[1:])
    assert along.sum() > 0
    assert (along > 0).mean() > 0.6


def test_rigid_canonical_bones_keep_their_length(motion):
    # canonical bones whose two ends are BVH joints joined by a chain with no rotation
    # (other than at the top joint) and no position channels in between
    bvh = motion.bvh
    checked = 0
    for parent, child in BONES:
        a, b = motion.mapping[parent], motion.mapping[child]
        if a.to is not None or b.to is not None:
            continue
        ia, ib = bvh.index(a.joint), bvh.index(b.joint)
        path, j = [], ib
        while j not in (ia, -1):
            path.append(j)
            j = int(bvh.parents[j])
        if j != ia:
            continue
        inner_rotates = any(any(c.endswith("rotation") for c in bvh.channels[k]) for k in path[1:])
        moves = any(any(c.endswith("position") for c in bvh.channels[k]) for k in path)
        if inner_rotates or moves:
            continue
        length = np.linalg.norm(motion.joint(child) - motion.joint(parent), axis=1)
        np.testing.assert_allclose(length, np.median(length), rtol=1e-6)
        checked += 1
    assert checked >= 8  # upper arm, forearm, thigh and shin on both sides


def test_height(motion):
    lo, hi = HEIGHT[_family(motion.name)]
    assert lo < motion.height() < hi


def test_arrays_are_read_only(motion):
    with pytest.raises(ValueError, match="read-only"):
        motion.positions[0, 0, 0] = 1.0


def test_up_axis_override():
    path = MOTIONS / "dab_fair.bvh"
    raw, _ = read_bvh(path).forward_kinematics()
    as_is = load_motion(path, up_axis="y")
    assert as_is.up_axis == "y"
    np.testing.assert_array_equal(as_is.bvh_positions, raw)
    turned = load_motion(path, up_axis="Z")
    auto = load_motion(path)
    np.testing.assert_array_equal(turned.positions, auto.positions)
    # Z-up becomes Y-up by (x, y, z) -> (x, z, -y): no mirror
    np.testing.assert_allclose(auto.bvh_positions[..., 1], raw[..., 2])
    np.testing.assert_allclose(auto.bvh_positions[..., 2], -raw[..., 1])
    with pytest.raises(InputError, match=r"^up_axis must be one of y, z, x, -y, -z, -x or None"):
        load_motion(path, up_axis="up")


@pytest.mark.parametrize("up", ["x", "-x", "-y", "-z", "z"])
def test_detects_every_up_axis(tmp_path, up):
    # a tiny figure, built Y-up, turned so that its up is ``up`` in the file
    to_file = up_rotation(up).T  # takes +Y to the file's up axis
    root = Node("Hips", (0.0, 0.0, 0.0), (*POS3, *ROT3), [])
    legs = []
    for side, x in (("Left", 1.0), ("Right", -1.0)):
        foot = Node(
            f"{side}Foot",
            tuple(to_file @ [0, -4.0, 0]),
            ROT3,
            [Node(None, tuple(to_file @ [0, 0, 1.0]))],
        )
        knee = Node(f"{side}Leg", tuple(to_file @ [0, -4.0, 0]), ROT3, [foot])
        legs.append(Node(f"{side}UpLeg", tuple(to_file @ [x, 0, 0]), ROT3, [knee]))
    arms = []
    for side, x in (("Left", 1.0), ("Right", -1.0)):
        hand = Node(
            f"{side}Hand",
            tuple(to_file @ [x * 3, 0, 0]),
            ROT3,
            [Node(None, tuple(to_file @ [x, 0, 0]))],
        )
        elbow = Node(f"{side}ForeArm", tuple(to_file @ [x * 3, 0, 0]), ROT3, [hand])
        arms.append(Node(f"{side}Arm", tuple(to_file @ [x, 2.0, 0]), ROT3, [elbow]))
    head = Node(
        "Head", tuple(to_file @ [0, 1.0, 0]), ROT3, [Node(None, tuple(to_file @ [0, 2.0, 0]))]
    )
    neck = Node("Neck", tuple(to_file @ [0, 2.5, 0]), ROT3, [head])
    spine = Node("Spine", tuple(to_file @ [0, 1.0, 0]), ROT3, [neck, *arms])
    root.children = [spine, *legs]
    motion = np.zeros((2, n_channels(root)))
    m = load_motion(write(tmp_path / "turned.bvh", bvh_text(root, motion)))
    assert m.up_axis == up
    np.testing.assert_allclose(m.joint("l_shoulder")[0], [1.0, 3.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(m.extras["l_toe"][0], [1.0, -8.0, 1.0], atol=1e-12)


def test_detect_up_axis_uses_the_median():
    head = np.tile([0.0, 0.0, 10.0], (9, 1))
    head[:3] = [10.0, 0.0, 0.0]  # lying down in a third of the frames
    assert detect_up_axis(head, np.zeros((9, 3))) == "z"
