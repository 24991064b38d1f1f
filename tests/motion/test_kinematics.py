"""Forward kinematics: against a slow scipy reference, and invariants over the real clips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bvh_synth import POS3, Node, bvh_text, reference_fk, write
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import charanim
from charanim.motion import euler_to_matrix, read_bvh
from charanim.motion.kinematics import axis_rotation

MOTIONS = Path(charanim.__file__).parent / "data" / "motions"
CLIPS = sorted(p.stem for p in MOTIONS.glob("*.bvh"))


@pytest.mark.parametrize("clip", CLIPS)
def test_fk_matches_slow_reference(clip):
    bvh = read_bvh(MOTIONS / f"{clip}.bvh")
    pos, rot = bvh.forward_kinematics()
    assert pos.shape == (bvh.n_frames, len(bvh.joint_names), 3)
    assert rot.shape == (bvh.n_frames, len(bvh.joint_names), 3, 3)
    frames = [0, bvh.n_frames // 2, bvh.n_frames - 1]
    ref_pos, ref_rot = reference_fk(bvh, frames)
    scale = np.abs(ref_pos).max()
    np.testing.assert_allclose(pos[frames], ref_pos, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(rot[frames], ref_rot, rtol=0, atol=1e-9)


@pytest.mark.parametrize("clip", CLIPS)
def test_rotations_are_proper(clip):
    _, rot = read_bvh(MOTIONS / f"{clip}.bvh").forward_kinematics()
    eye = np.broadcast_to(np.eye(3), rot.shape)
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)


@pytest.mark.parametrize("clip", CLIPS)
def test_bones_without_position_channels_keep_their_length(clip):
    bvh = read_bvh(MOTIONS / f"{clip}.bvh")
    pos, _ = bvh.forward_kinematics()
    for j in range(1, len(bvh.joint_names)):
        if any(c.endswith("position") for c in bvh.channels[j]):
            continue
        length = np.linalg.norm(pos[:, j] - pos[:, bvh.parents[j]], axis=1)
        expected = np.linalg.norm(bvh.offsets[j])
        np.testing.assert_allclose(length, expected, rtol=1e-9, atol=1e-12)


def test_root_follows_its_position_channels():
    bvh = read_bvh(MOTIONS / "walk_cmu131_01.bvh")
    pos, _ = bvh.forward_kinematics()
    np.testing.assert_array_equal(pos[:, 0], bvh.motion[:, :3])


def test_known_answer():
    # a quarter turn about Z at the root carries a child offset (1, 0, 0) to (0, 1, 0)
    angles = np.array([[90.0]])
    r = euler_to_matrix("Z", angles)[0]
    np.testing.assert_allclose(r @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    # the order of the listed channels is the order of composition (intrinsic)
    r = euler_to_matrix("ZX", np.array([[90.0, 90.0]]))[0]
    np.testing.assert_allclose(r, axis_rotation("Z", [90.0])[0] @ axis_rotation("X", [90.0])[0])
    np.testing.assert_allclose(r @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-15)


orders = st.sampled_from(["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "ZX", "Y", "", "XZ"])


@settings(max_examples=40, deadline=None)
@given(
    order_list=st.lists(orders, min_size=1, max_size=5),
    seed=st.integers(0, 2**32 - 1),
)
def test_euler_matches_scipy(order_list, seed):
    rng = np.random.default_rng(seed)
    for order in order_list:
        angles = rng.uniform(-360, 360, size=(4, len(order)))
        ours = euler_to_matrix(order, angles)
        for f in range(4):
            ref = (
                Rotation.from_euler(order, angles[f], degrees=True).as_matrix()
                if order
                else np.eye(3)
            )
            np.testing.assert_allclose(ours[f], ref, atol=1e-12)


def test_mixed_rotation_orders_against_reference(tmp_path):
    # one chain whose joints each use a different order, channel subset or none at all
    def chain(orders: list[tuple[str, ...]]) -> Node:
        node = Node(None, (0.0, 1.0, 0.0))
        for k, ch in enumerate(reversed(orders)):
            node = Node(f"J{k}", (0.3 * k, 1.0, -0.2 * k), ch, [node])
        return Node("Root", (0.0, 0.0, 0.0), (*POS3, "Yrotation", "Zrotation", "Xrotation"), [node])

    orders = [
        ("Xrotation", "Yrotation", "Zrotation"),
        ("Zrotation", "Xrotation", "Yrotation"),
        ("Yrotation", "Xrotation"),
        (),
        ("Zrotation",),
        ("Xposition", "Zrotation", "Yposition", "Xrotation", "Zposition", "Yrotation"),
    ]
    root = chain(orders)
    rng = np.random.default_rng(7)
    n = 6 + sum(len(o) for o in orders)
    motion = rng.uniform(-180, 180, size=(6, n))
    bvh = read_bvh(write(tmp_path / "mixed.bvh", bvh_text(root, motion, fmt="%.17g")))
    pos, rot = bvh.forward_kinematics()
    ref_pos, ref_rot = reference_fk(bvh, range(6))
    np.testing.assert_allclose(pos, ref_pos, rtol=0, atol=1e-9 * np.abs(ref_pos).max())
    np.testing.assert_allclose(rot, ref_rot, atol=1e-12)
