"""Mapping BVH skeletons onto the canonical joints: names, traps, structure, user files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from bvh_synth import ROT3, Node, bvh_text, humanoid, write

import charanim
from charanim.errors import SkeletonMappingError
from charanim.motion import (
    JointSource,
    load_motion,
    map_skeleton,
    mapping_document,
    parse_joint_name,
    read_bvh,
    read_mapping,
)
from charanim.skeleton import EXTRA_JOINTS, JOINTS

MOTIONS = Path(charanim.__file__).parent / "data" / "motions"


@pytest.mark.parametrize(
    ("name", "side", "key"),
    [
        ("mixamorig:LeftArm", "l", "arm"),
        ("mixamorig:RightUpLeg", "r", "upleg"),
        ("upperarm_l", "l", "upperarm"),
        ("Thigh.R", "r", "thigh"),
        ("L_Knee", "l", "knee"),
        ("lShin", "l", "shin"),
        ("lhand", "l", "hand"),
        ("RThumb", "r", "thumb"),
        ("LHipJoint", "l", "hipjoint"),
        ("left_foot", "l", "foot"),
        ("Right Forearm", "r", "forearm"),
        ("Bip01 L UpperArm", "l", "upperarm"),
        ("hand.R", "r", "hand"),
        ("LeftHandIndex1", "l", "handindex"),
        ("LowerLeg_Left", "l", "lowerleg"),
        ("lowerback", None, "lowerback"),
        ("lowerneck", None, "lowerneck"),
        ("Spine1", None, "spine"),
        ("Hips", None, "hips"),
        ("Head/End", None, "headend"),
        ("rig|Root", None, "root"),
    ],
)
def test_parse_joint_name(name, side, key):
    parsed = parse_joint_name(name)
    assert (parsed.side, parsed.key) == (side, key)


ROLES = ["hips", "spine", "chest", "neck", "head"] + [
    f"{s}{r}" for s in "lr" for r in ["clav", "sh", "el", "wr", "hip", "kn", "an", "toe"]
]


def _names(**pattern: str) -> dict[str, str]:
    """Role -> name from per-role templates with {S}/{s}/{Side}/{side} side placeholders."""
    out = {}
    for role in ROLES:
        if role in pattern:
            out[role] = pattern[role]
            continue
        side, part = role[0], role[1:]
        if part in pattern:
            words = {"l": ("L", "l", "Left", "left"), "r": ("R", "r", "Right", "right")}[side]
            out[role] = pattern[part].format(S=words[0], s=words[1], Side=words[2], side=words[3])
    return out


CONVENTIONS = {
    "mixamo": _names(
        hips="mixamorig:Hips",
        spine="mixamorig:Spine",
        chest="mixamorig:Spine1",
        neck="mixamorig:Neck",
        head="mixamorig:Head",
        clav="mixamorig:{Side}Shoulder",
        sh="mixamorig:{Side}Arm",
        el="mixamorig:{Side}ForeArm",
        wr="mixamorig:{Side}Hand",
        hip="mixamorig:{Side}UpLeg",
        kn="mixamorig:{Side}Leg",
        an="mixamorig:{Side}Foot",
        toe="mixamorig:{Side}ToeBase",
    ),
    "cmu_3dsmax": _names(
        hips="Hips",
        spine="lowerback",
        chest="Chest",
        neck="Neck",
        head="Head",
        clav="{Side}Collar",
        sh="{Side}Shoulder",
        el="{Side}Elbow",
        wr="{Side}Wrist",
        hip="{Side}Hip",
        kn="{Side}Knee",
        an="{Side}Ankle",
        toe="{Side}Toe",
    ),
    "cmu_motionbuilder": _names(
        hips="Hips",
        spine="LowerBack",
        chest="Spine",
        neck="Neck",
        head="Head",
        clav="{Side}Shoulder",
        sh="{Side}Arm",
        el="{Side}ForeArm",
        wr="{Side}Hand",
        hip="{Side}UpLeg",
        kn="{Side}Leg",
        an="{Side}Foot",
        toe="{Side}ToeBase",
    ),
    "unreal": _names(
        hips="pelvis",
        spine="spine_01",
        chest="spine_02",
        neck="neck_01",
        head="head",
        clav="clavicle_{s}",
        sh="upperarm_{s}",
        el="lowerarm_{s}",
        wr="hand_{s}",
        hip="thigh_{s}",
        kn="calf_{s}",
        an="foot_{s}",
        toe="ball_{s}",
    ),
    "blender": _names(
        hips="Hips",
        spine="Spine",
        chest="Chest",
        neck="Neck",
        head="Head",
        clav="Shoulder.{S}",
        sh="UpperArm.{S}",
        el="Forearm.{S}",
        wr="Hand.{S}",
        hip="Thigh.{S}",
        kn="Shin.{S}",
        an="Foot.{S}",
        toe="Toe.{S}",
    ),
    "smpl": _names(
        hips="Pelvis",
        spine="Spine1",
        chest="Spine3",
        neck="Neck",
        head="Head",
        clav="{S}_Collar",
        sh="{S}_Shoulder",
        el="{S}_Elbow",
        wr="{S}_Wrist",
        hip="{S}_Hip",
        kn="{S}_Knee",
        an="{S}_Ankle",
        toe="{S}_Foot",
    ),
    "daz": _names(
        hips="hip",
        spine="abdomen",
        chest="chest",
        neck="neck",
        head="head",
        clav="{s}Collar",
        sh="{s}Shldr",
        el="{s}ForeArm",
        wr="{s}Hand",
        hip="{s}Thigh",
        kn="{s}Shin",
        an="{s}Foot",
        toe="{s}Toe",
    ),
    "biped": _names(
        hips="Bip01 Pelvis",
        spine="Bip01 Spine",
        chest="Bip01 Spine1",
        neck="Bip01 Neck",
        head="Bip01 Head",
        clav="Bip01 {S} Clavicle",
        sh="Bip01 {S} UpperArm",
        el="Bip01 {S} Forearm",
        wr="Bip01 {S} Hand",
        hip="Bip01 {S} Thigh",
        kn="Bip01 {S} Calf",
        an="Bip01 {S} Foot",
        toe="Bip01 {S} Toe0",
    ),
}

LIMB_ROLES = {
    "l_shoulder": "lsh",
    "l_elbow": "lel",
    "l_wrist": "lwr",
    "r_shoulder": "rsh",
    "r_elbow": "rel",
    "r_wrist": "rwr",
    "l_hip": "lhip",
    "l_knee": "lkn",
    "l_ankle": "lan",
    "r_hip": "rhip",
    "r_knee": "rkn",
    "r_ankle": "ran",
}


def _load(tmp_path: Path, root: Node, name: str = "synth", **kw):
    n = sum(1 for _ in _walk(root) if _.name is not None)
    # two frames in the rest pose and one bent: the medians the matcher takes see the rest
    motion = np.zeros((3, 3 + 3 * n))
    motion[:, :3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 2.0], [2.0, 0.5, 4.0]]
    motion[2, 3:] = np.random.default_rng(1).uniform(-20, 20, size=3 * n)
    path = write(tmp_path / f"{name}.bvh", bvh_text(root, motion))
    return load_motion(path, **kw)


def _walk(node: Node):
    yield node
    for c in node.children:
        yield from _walk(c)


@pytest.mark.parametrize("convention", sorted(CONVENTIONS))
def test_conventions_map_by_name_and_structure(tmp_path, convention):
    names = CONVENTIONS[convention]
    m = _load(tmp_path, humanoid(names), convention)
    for canonical, role in LIMB_ROLES.items():
        assert m.mapping[canonical] == JointSource(names[role]), canonical
    assert m.mapping["pelvis"] == JointSource(names["lhip"], names["rhip"], 0.5)
    assert m.mapping["head"] == JointSource(names["head"], names["head"] + "/End", 0.5)
    # the synthetic chest is 3 below the shoulders' level on a chest->neck bone of 4
    assert m.mapping["neck"] == JointSource(names["chest"], names["neck"], 0.75)
    assert m.mapping["l_toe"] == JointSource(names["ltoe"] + "/End")
    assert m.mapping["l_hand"] == JointSource(names["lwr"] + "/End")
    assert m.up_axis == "y"
    # T-pose frame 0: the character's left is +X
    assert m.joint("l_shoulder")[0, 0] > 0 > m.joint("r_shoulder")[0, 0]


def test_mixamo_trap_shoulder_is_the_arm_joint(tmp_path):
    # Mixamo: LeftShoulder is the clavicle, LeftArm the shoulder joint
    m = _load(tmp_path, humanoid(CONVENTIONS["mixamo"]))
    assert m.mapping["l_shoulder"].joint == "mixamorig:LeftArm"
    assert m.mapping["r_shoulder"].joint == "mixamorig:RightArm"


def test_cmu_trap_shoulder_is_the_shoulder_joint():
    # CMU 3ds Max: LeftShoulder is the shoulder (LeftCollar the clavicle), LeftHip the thigh
    m = load_motion(MOTIONS / "walk_cmu131_01.bvh")
    assert m.mapping["l_shoulder"] == JointSource("LeftShoulder")
    assert m.mapping["l_hip"] == JointSource("LeftHip")
    assert m.mapping["r_hip"] == JointSource("RightHip")


# The three conventions of the bundled clips: canonical joint -> BVH joint.
BUNDLED = {
    "cmu": {
        "l_shoulder": "LeftShoulder",
        "l_elbow": "LeftElbow",
        "l_wrist": "LeftWrist",
        "r_shoulder": "RightShoulder",
        "r_elbow": "RightElbow",
        "r_wrist": "RightWrist",
        "l_hip": "LeftHip",
        "l_knee": "LeftKnee",
        "l_ankle": "LeftAnkle",
        "r_hip": "RightHip",
        "r_knee": "RightKnee",
        "r_ankle": "RightAnkle",
        "head_top": "Head/End",
        "l_hand": "LFingers/End",
        "r_hand": "RFingers/End",
        "l_toe": "LeftToe/End",
        "r_toe": "RightToe/End",
    },
    "fair": {
        "l_shoulder": "LeftArm",
        "l_elbow": "LeftForeArm",
        "l_wrist": "LeftHand",
        "r_shoulder": "RightArm",
        "r_elbow": "RightForeArm",
        "r_wrist": "RightHand",
        "l_hip": "LeftUpLeg",
        "l_knee": "LeftLeg",
        "l_ankle": "LeftFoot",
        "r_hip": "RightUpLeg",
        "r_knee": "RightLeg",
        "r_ankle": "RightFoot",
        "head_top": "Head/End",
        "l_hand": "LeftHandEnd/End",
        "r_hand": "RightHandEnd/End",
        "l_toe": "LeftToeBase/End",
        "r_toe": "RightToeBase/End",
    },
    "rokoko": {
        "l_shoulder": "LeftArm",
        "l_elbow": "LeftForeArm",
        "l_wrist": "LeftHand",
        "r_shoulder": "RightArm",
        "r_elbow": "RightForeArm",
        "r_wrist": "RightHand",
        "l_hip": "LeftUpLeg",
        "l_knee": "LeftLeg",
        "l_ankle": "LeftFoot",
        "r_hip": "RightUpLeg",
        "r_knee": "RightLeg",
        "r_ankle": "RightFoot",
        "head_top": "Head/End",
        "l_hand": "LeftHandMiddle3/End",
        "r_hand": "RightHandMiddle3/End",
        "l_toe": "LeftToeBase/End",
        "r_toe": "RightToeBase/End",
    },
}
CONVENTION_OF = {
    "walk_cmu131_01": "cmu",
    "jumping_jacks_cmu14": "cmu",
    "jump_fair": "fair",
    "wave_hello_fair": "fair",
    "dab_fair": "fair",
    "zombie_walk_fair": "fair",
    "dance_rokoko_jesse": "rokoko",
}
NECK_CHAIN = {
    "cmu": ("lowerneck", "Neck"),
    "fair": ("Spine3", "Neck"),
    "rokoko": ("Spine2", "Neck"),
}


@pytest.mark.parametrize("clip", sorted(CONVENTION_OF))
def test_bundled_clip_mapping(clip):
    m = load_motion(MOTIONS / f"{clip}.bvh")
    table = BUNDLED[CONVENTION_OF[clip]]
    for canonical, joint in table.items():
        assert m.mapping[canonical] == JointSource(joint), canonical
    assert set(m.mapping) == set(JOINTS) | set(EXTRA_JOINTS)
    assert m.mapping["pelvis"] == JointSource(table["l_hip"], table["r_hip"], 0.5)
    assert m.mapping["head"] == JointSource("Head", "Head/End", 0.5)
    neck = m.mapping["neck"]
    assert (neck.joint, neck.to) == NECK_CHAIN[CONVENTION_OF[clip]]
    assert 0.0 < neck.t < 1.0
    # the spine point lies on the trunk chain between pelvis and neck
    spine = read_bvh(MOTIONS / f"{clip}.bvh")
    chain = spine.index(m.mapping["spine"].joint)
    assert chain < spine.index(neck.joint) or m.mapping["spine"].joint == neck.joint


def test_mapped_positions_are_the_bvh_joints():
    m = load_motion(MOTIONS / "jump_fair.bvh")
    b = m.bvh_positions
    idx = m.bvh_joint_names.index
    np.testing.assert_array_equal(m.joint("l_wrist"), b[:, idx("LeftHand")])
    np.testing.assert_allclose(m.joint("head"), 0.5 * (b[:, idx("Head")] + b[:, idx("Head/End")]))
    np.testing.assert_array_equal(m.extras["head_top"], b[:, idx("Head/End")])


def test_unmapped_joints_are_listed_with_the_files_joints(tmp_path):
    root = Node("j0", (0, 0, 0), ROT3, [Node("j1", (0, 1, 0), ROT3, [Node(None, (0, 1, 0))])])
    path = write(tmp_path / "odd.bvh", bvh_text(root, np.zeros((1, 6))))
    expected = (
        r"^odd\.bvh: cannot map canonical joint\(s\) spine, neck, head, l_shoulder, l_elbow, "
        r"l_wrist, r_shoulder, r_elbow, r_wrist, l_hip, l_knee, l_ankle, r_hip, r_knee, "
        r"r_ankle onto the BVH skeleton \(joints: j0, j1\); pass a mapping file"
    )
    with pytest.raises(SkeletonMappingError, match=expected):
        load_motion(path)


def test_a_missing_arm_names_what_is_missing(tmp_path):
    names = dict(CONVENTIONS["mixamo"])
    for role in ("lsh", "lel", "lwr", "lclav"):
        del names[role]
    with pytest.raises(
        SkeletonMappingError,
        match=r"cannot map canonical joint\(s\) spine, neck, l_shoulder, l_elbow, l_wrist onto",
    ):
        _load(tmp_path, humanoid(names), "onearm")


def _opaque_skeleton() -> tuple[Node, dict[str, str]]:
    names = {role: f"bone_{i:02d}" for i, role in enumerate(ROLES)}
    return humanoid(names), names


def test_user_mapping_file_maps_an_unknown_skeleton(tmp_path):
    root, names = _opaque_skeleton()
    joints = {c: names[r] for c, r in LIMB_ROLES.items()}
    joints |= {
        "pelvis": names["hips"],
        "spine": names["spine"],
        "neck": {"from": names["chest"], "to": names["neck"], "t": 0.75},
        "head": {"from": names["head"], "to": names["head"] + "/End", "t": 0.5},
        "l_toe": None,
    }
    doc = {"format": "charanim.mapping/1", "joints": joints}
    mapping_file = write(tmp_path / "rig.json", json.dumps(doc))
    m = _load(tmp_path, root, "opaque", mapping=mapping_file)
    assert m.mapping["neck"] == JointSource(names["chest"], names["neck"], 0.75)
    assert m.mapping["pelvis"] == JointSource(names["hips"])
    assert "l_toe" not in m.extras and "l_toe" not in m.mapping
    # extras the file leaves out are still found by structure
    assert m.mapping["r_toe"] == JointSource(names["rtoe"] + "/End")
    idx = m.bvh_joint_names.index
    b = m.bvh_positions
    np.testing.assert_allclose(
        m.joint("neck"), 0.25 * b[:, idx(names["chest"])] + 0.75 * b[:, idx(names["neck"])]
    )


def test_user_mapping_overrides_the_matcher():
    mapping = {"joints": {}, "format": "charanim.mapping/1"}
    mapping["joints"] = {"l_wrist": "LeftHandEnd", "head": {"from": "Neck", "to": "Head", "t": 1}}
    m = load_motion(MOTIONS / "wave_hello_fair.bvh", mapping=mapping)
    assert m.mapping["l_wrist"] == JointSource("LeftHandEnd")
    assert m.mapping["head"] == JointSource("Neck", "Head", 1.0)
    np.testing.assert_allclose(m.joint("head"), m.bvh_positions[:, m.bvh_joint_names.index("Head")])
    # the elbow is still found from the (overridden) wrist: its nearest forearm ancestor
    assert m.mapping["l_elbow"] == JointSource("LeftForeArm")
    assert m.mapping["r_wrist"] == JointSource("RightHand")


def test_mapping_document_round_trips(tmp_path):
    m = load_motion(MOTIONS / "dance_rokoko_jesse.bvh")
    path = write(tmp_path / "rokoko.json", json.dumps(mapping_document(m.mapping), indent=2))
    assert read_mapping(path) == m.mapping
    again = load_motion(MOTIONS / "dance_rokoko_jesse.bvh", mapping=path)
    np.testing.assert_array_equal(again.positions, m.positions)
    # a dict of JointSource works as well
    again = load_motion(MOTIONS / "dance_rokoko_jesse.bvh", mapping=m.mapping)
    np.testing.assert_array_equal(again.positions, m.positions)


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        (
            {"format": "other/2", "joints": {}},
            r"^m\.json: format must be 'charanim\.mapping/1', found 'other/2'",
        ),
        ({"format": "charanim.mapping/1"}, r"^m\.json: 'joints' must be an object"),
        ({"elbow": "X"}, r"^m\.json: unknown canonical joint\(s\) elbow \(known: pelvis, spine"),
        (
            {"head": 3},
            r"^m\.json: head: expected a BVH joint name, null or "
            r"\{\"from\": joint, \"to\": joint, \"t\": 0\.\.1\}, found 3$",
        ),
        (
            {"head": {"from": "Head", "to": "Head/End", "t": 1.5}},
            r"^m\.json: head: expected a BVH joint name",
        ),
        ({"head": {"from": "Head", "t": 0.5}}, r"^m\.json: head: expected a BVH joint name"),
        ({"pelvis": None}, r"^m\.json: pelvis is a required joint and cannot be null"),
        ([1, 2], r"^m\.json: expected a JSON object"),
    ],
)
def test_bad_mapping_files(tmp_path, doc, message):
    path = write(tmp_path / "m.json", json.dumps(doc))
    with pytest.raises(SkeletonMappingError, match=message):
        read_mapping(path)


def test_mapping_file_not_json(tmp_path):
    path = write(tmp_path / "m.json", "{pelvis: Hips")
    with pytest.raises(SkeletonMappingError, match=r"^m\.json: not valid JSON"):
        read_mapping(path)
    with pytest.raises(SkeletonMappingError, match=r"^gone\.json: cannot read"):
        read_mapping(tmp_path / "gone.json")


def test_mapping_to_a_joint_the_file_lacks():
    with pytest.raises(
        SkeletonMappingError,
        match=r"^dab_fair\.bvh: the mapping puts l_wrist at 'LeftWrist', which is not a joint "
        r"of the file \(joints: Hips, Spine, Spine1",
    ):
        load_motion(
            MOTIONS / "dab_fair.bvh",
            mapping={"joints": {"l_wrist": "LeftWrist"}, "format": "charanim.mapping/1"},
        )


def test_map_skeleton_is_independent_of_the_axes():
    bvh = read_bvh(MOTIONS / "zombie_walk_fair.bvh")
    pos, _ = bvh.forward_kinematics()
    turned = pos @ np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]).T + [5.0, -2.0, 7.0]
    assert map_skeleton(bvh, pos) == map_skeleton(bvh, turned)
