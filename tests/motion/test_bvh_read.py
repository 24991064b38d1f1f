"""Reading BVH files: the bundled real clips and synthetic files covering what exporters do."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bvh_synth import POS3, ROT3, Node, bvh_text, hierarchy_lines, write

import charanim
from charanim.motion import read_bvh

MOTIONS = Path(charanim.__file__).parent / "data" / "motions"
CLIPS = sorted(p.stem for p in MOTIONS.glob("*.bvh"))

# From shared/data/SOURCES.md: frames, frame time, joints (without End Sites), channels.
EXPECTED = {
    "walk_cmu131_01": (994, 0.0083333, 31, 96),
    "jumping_jacks_cmu14": (125, 0.03333, 31, 96),
    "jump_fair": (654, 0.008342, 27, 84),
    "wave_hello_fair": (839, 0.008342, 27, 84),
    "dab_fair": (339, 0.0333333, 27, 84),
    "zombie_walk_fair": (779, 0.0333333, 27, 84),
    "dance_rokoko_jesse": (1007, 0.010000, 60, 183),
}


def test_all_bundled_clips_are_listed():
    assert set(CLIPS) == set(EXPECTED)


@pytest.mark.parametrize("clip", CLIPS)
def test_bundled_clip_parses(clip):
    bvh = read_bvh(MOTIONS / f"{clip}.bvh")
    frames, frame_time, joints, channels = EXPECTED[clip]
    assert bvh.motion.shape == (frames, channels)
    assert bvh.motion.dtype == np.float64
    assert bvh.frame_time == pytest.approx(frame_time)
    assert int((~bvh.is_end_site).sum()) == joints
    assert sum(len(c) for c in bvh.channels) == channels
    assert np.isfinite(bvh.motion).all()
    assert bvh.joint_names[0] == "Hips" and bvh.parents[0] == -1
    # parents come before children; End Sites are leaves without channels
    assert all(bvh.parents[j] < j for j in range(1, len(bvh.parents)))
    for j in np.flatnonzero(bvh.is_end_site):
        assert bvh.channels[j] == () and bvh.children(int(j)) == []
        assert bvh.joint_names[j] == bvh.joint_names[bvh.parents[j]] + "/End"


def test_bundled_values_match_the_text():
    # first and last frame of the Rokoko clip, read independently of the reader
    path = MOTIONS / "dance_rokoko_jesse.bvh"
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    bvh = read_bvh(path)
    np.testing.assert_array_equal(bvh.motion[0], [float(v) for v in lines[-1007].split()])
    np.testing.assert_array_equal(bvh.motion[-1], [float(v) for v in lines[-1].split()])


def test_rotation_order_is_taken_per_joint():
    walk = read_bvh(MOTIONS / "walk_cmu131_01.bvh")
    assert walk.channels[walk.index("LeftKnee")] == ("Zrotation", "Yrotation", "Xrotation")
    assert walk.channels[walk.index("LeftElbow")] == ("Zrotation", "Xrotation", "Yrotation")
    fair = read_bvh(MOTIONS / "jump_fair.bvh")
    assert fair.channels[fair.index("LeftHandThumb1")] == ("Yrotation", "Xrotation", "Zrotation")
    assert fair.channels[fair.index("LeftHand")] == ("Xrotation", "Yrotation", "Zrotation")


def test_walk_clip_really_mixes_line_endings():
    data = (MOTIONS / "walk_cmu131_01.bvh").read_bytes()
    crlf = data.count(b"\r\n")
    assert 0 < crlf < data.count(b"\n")


def _chain() -> Node:
    return Node(
        "Hips",
        (0.0, 0.0, 0.0),
        (*POS3, "Zrotation", "Xrotation", "Yrotation"),
        [
            Node(
                "Spine",
                (0.0, 1.5, 0.0),
                ("Xrotation", "Yrotation", "Zrotation"),
                [Node(None, (0.0, 2.0, 0.0))],
            ),
            Node("Leg", (1.0, -1.0, 0.0), ("Yrotation", "Zrotation", "Xrotation")),
        ],
    )


def test_synthetic_layout_and_values(tmp_path):
    motion = np.arange(2 * 12, dtype=float).reshape(2, 12)
    bvh = read_bvh(write(tmp_path / "s.bvh", bvh_text(_chain(), motion)))
    assert bvh.joint_names == ("Hips", "Spine", "Spine/End", "Leg")
    np.testing.assert_array_equal(bvh.parents, [-1, 0, 1, 0])
    np.testing.assert_array_equal(bvh.channel_start, [0, 6, 9, 9])
    np.testing.assert_array_equal(bvh.offsets[1], [0.0, 1.5, 0.0])
    np.testing.assert_array_equal(bvh.is_end_site, [False, False, True, False])
    np.testing.assert_array_equal(bvh.motion, motion)
    assert bvh.name == "s.bvh"


def test_crlf_mixed_endings_and_scientific_notation(tmp_path):
    rng = np.random.default_rng(3)
    motion = rng.normal(scale=50.0, size=(5, 12))
    text = bvh_text(_chain(), motion, frame_time="3.3333e-2", fmt="%.17e")
    lines = text.split("\n")
    # CRLF on every other line, a tab and extra spaces in places
    mixed = "".join(ln + ("\r\n" if i % 2 else "\n") for i, ln in enumerate(lines[:-1]))
    mixed = mixed.replace("OFFSET 0.0 1.5 0.0", "OFFSET\t0.0E+00  1.5e0 \t-0.0")
    bvh = read_bvh(write(tmp_path / "crlf.bvh", mixed))
    np.testing.assert_array_equal(bvh.motion, motion)  # %.17e round-trips exactly
    np.testing.assert_array_equal(bvh.offsets[1], [0.0, 1.5, 0.0])
    assert bvh.frame_time == pytest.approx(1 / 30, rel=1e-4)


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("Frame Time: .0083333", 0.0083333),
        ("Frame Time:\t0.008342", 0.008342),
        ("Frame Time:0.01", 0.01),
        ("frame time: 1E-2", 0.01),
        ("Frame  Time :  .03333  ", 0.03333),
    ],
)
def test_frame_time_forms(tmp_path, line, expected):
    text = bvh_text(_chain(), np.zeros((1, 12))).replace("Frame Time: 0.0333333", line)
    assert read_bvh(write(tmp_path / "t.bvh", text)).frame_time == expected


def test_six_channels_on_every_joint(tmp_path):
    # some exporters write position channels on every joint and repeat the OFFSET there
    six = (*POS3, *ROT3)
    root = Node(
        "Hips",
        (0.0, 0.0, 0.0),
        six,
        [Node("Spine", (0.0, 2.0, 0.0), six, [Node("Neck", (0.0, 3.0, 0.5), six)])],
    )
    angles = np.array([[10.0, 20.0, 30.0], [-5.0, 45.0, 90.0], [0.0, 0.0, 0.0]])
    motion = np.zeros((1, 18))
    motion[0, 0:3] = [1.0, 2.0, 3.0]
    motion[0, 6:9] = [0.0, 2.0, 0.0]  # the Spine offset, repeated
    motion[0, 12:15] = [0.0, 3.0, 0.5]
    for j in range(3):
        motion[0, 6 * j + 3 : 6 * j + 6] = angles[j]
    bvh = read_bvh(write(tmp_path / "six.bvh", bvh_text(root, motion)))
    pos6, rot6 = bvh.forward_kinematics()
    # the same skeleton with rotation channels only
    three = Node(
        "Hips",
        (0.0, 0.0, 0.0),
        six,
        [Node("Spine", (0.0, 2.0, 0.0), ROT3, [Node("Neck", (0.0, 3.0, 0.5), ROT3)])],
    )
    motion3 = np.concatenate([motion[:, :6], motion[:, 9:12], motion[:, 15:18]], axis=1)
    pos3, rot3 = read_bvh(
        write(tmp_path / "three.bvh", bvh_text(three, motion3))
    ).forward_kinematics()
    np.testing.assert_allclose(pos6, pos3, atol=1e-12)
    np.testing.assert_allclose(rot6, rot3, atol=1e-12)
    # a position channel that differs from the OFFSET replaces it
    motion[0, 6:9] = [0.0, 5.0, 0.0]
    moved, _ = read_bvh(write(tmp_path / "moved.bvh", bvh_text(root, motion))).forward_kinematics()
    hips_r = rot3[0, 0]
    np.testing.assert_allclose(moved[0, 1], pos3[0, 0] + hips_r @ [0.0, 5.0, 0.0], atol=1e-12)


def test_position_channels_on_an_inner_joint_replace_only_their_axes(tmp_path):
    root = Node("Hips", (0.0, 0.0, 0.0), POS3, [Node("Arm", (1.0, 2.0, 3.0), ("Yposition",))])
    bvh = read_bvh(write(tmp_path / "p.bvh", bvh_text(root, np.array([[0.0, 0.0, 0.0, 7.0]]))))
    pos, _ = bvh.forward_kinematics()
    np.testing.assert_array_equal(pos[0, 1], [1.0, 7.0, 3.0])


def test_names_with_spaces_braces_on_the_name_line_and_a_bom(tmp_path):
    lines = hierarchy_lines(_chain())
    text = "\n".join(lines).replace("JOINT Spine\n\t{", "JOINT Upper Spine {")
    text = "\ufeff" + text + "\nMOTION\nFrames: 1\nFrame Time: 0.1\n" + " ".join(["0"] * 12) + "\n"
    bvh = read_bvh(write(tmp_path / "n.bvh", text))
    assert bvh.joint_names == ("Hips", "Upper Spine", "Upper Spine/End", "Leg")


def test_blank_lines_and_no_final_newline(tmp_path):
    text = bvh_text(_chain(), np.ones((2, 12)))
    text = text.replace("Frame Time: 0.0333333\n", "Frame Time: 0.0333333\n\n  \n").rstrip("\n")
    bvh = read_bvh(write(tmp_path / "b.bvh", text))
    np.testing.assert_array_equal(bvh.motion, np.ones((2, 12)))


def test_many_blocks(tmp_path):
    # more than one parse block (1 MiB), with a line cut across each block boundary
    rng = np.random.default_rng(0)
    motion = np.round(rng.uniform(-180, 180, size=(30000, 12)), 4)
    bvh = read_bvh(write(tmp_path / "long.bvh", bvh_text(_chain(), motion, fmt="%.4f")))
    np.testing.assert_array_equal(bvh.motion, motion)


def test_arrays_are_read_only():
    bvh = read_bvh(MOTIONS / "dab_fair.bvh")
    with pytest.raises(ValueError, match="read-only"):
        bvh.motion[0, 0] = 1.0
