"""Joints2D and the charanim.joints/1 file: round trip, validation, atomic writing."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from charanim.errors import JointsError
from charanim.joints import FORMAT, MARGIN, Joints2D, read_joints, write_joints
from charanim.skeleton import ALL_JOINTS, JOINTS


def sample() -> Joints2D:
    return Joints2D(
        200,
        100,
        {
            "pelvis": (100.0, 60.0),
            "neck": (100.0, 30.0),
            "l_shoulder": (110.5, 30.25),
            "r_wrist": (80.0, 55.0),
            "head_top": (100.0, 5.0),
        },
        frozenset({"r_wrist", "l_knee"}),
    )


def document(**changes: object) -> dict:
    doc = {
        "format": FORMAT,
        "image": {"width": 200, "height": 100},
        "joints": {"pelvis": [100, 60], "neck": [100, 30]},
        "inactive": [],
    }
    doc.update(changes)
    return doc


def write_text(tmp_path: Path, text: str, name: str = "j.json") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# -- round trip -----------------------------------------------------------------------------


def test_round_trip_through_a_file(tmp_path: Path) -> None:
    joints = sample()
    path = write_joints(tmp_path / "j.json", joints)
    back = read_joints(path)
    assert back == joints
    assert back.inactive == frozenset({"r_wrist", "l_knee"})
    assert list(back.joints) == [n for n in ALL_JOINTS if n in joints.joints]
    assert isinstance(back.joints["pelvis"][0], float)


def test_round_trip_through_text_and_parsed_object() -> None:
    joints = sample()
    text = joints.to_json()
    assert text.endswith("}\n")
    assert Joints2D.from_json(text) == joints
    assert Joints2D.from_json(text.encode()) == joints
    assert Joints2D.from_json(json.loads(text)) == joints
    assert json.loads(text)["format"] == "charanim.joints/1"


def test_round_trip_keeps_full_float_precision(tmp_path: Path) -> None:
    joints = Joints2D(10, 10, {"head": (1 / 3, math.pi)})
    assert read_joints(write_joints(tmp_path / "p.json", joints)).joints["head"] == (1 / 3, math.pi)


def test_inactive_may_be_omitted_and_joints_empty(tmp_path: Path) -> None:
    doc = document(joints={})
    del doc["inactive"]
    joints = read_joints(write_text(tmp_path, json.dumps(doc)))
    assert joints.joints == {} and joints.inactive == frozenset()
    assert read_joints(write_joints(tmp_path / "e.json", joints)) == joints


def test_slightly_outside_the_picture_is_allowed() -> None:
    joints = Joints2D(200, 100, {"l_ankle": (-0.5 * 200, 1.5 * 100), "r_ankle": (210.0, -3.0)})
    assert joints.joints["l_ankle"] == (-100.0, 150.0)


def test_hashable_and_equal_by_value() -> None:
    assert hash(sample()) == hash(sample())
    assert len({sample(), sample()}) == 1


# -- helpers --------------------------------------------------------------------------------


def test_to_array_and_active_mask() -> None:
    joints = sample()
    arr = joints.to_array()
    assert arr.shape == (len(JOINTS), 2) and arr.dtype == np.float64
    assert arr[JOINTS.index("pelvis")].tolist() == [100.0, 60.0]
    assert np.isnan(arr[JOINTS.index("spine")]).all()
    mask = joints.active_mask()
    assert mask.shape == (len(JOINTS),) and mask.dtype == bool
    assert mask[JOINTS.index("pelvis")] and mask[JOINTS.index("l_shoulder")]
    assert not mask[JOINTS.index("r_wrist")]  # placed but inactive
    assert not mask[JOINTS.index("spine")]  # missing
    assert joints.to_array(["head_top", "neck"]).tolist() == [[100.0, 5.0], [100.0, 30.0]]
    assert joints.active_mask(["head_top", "l_knee"]).tolist() == [True, False]


def test_to_array_refuses_unknown_names() -> None:
    with pytest.raises(JointsError, match=r"to_array: unknown joint name 'hand'"):
        sample().to_array(["hand"])
    with pytest.raises(JointsError, match=r"active_mask: unknown joint name 'hand'"):
        sample().active_mask(["hand"])


def test_with_joint_returns_a_validated_copy() -> None:
    joints = sample()
    moved = joints.with_joint("spine", (100, 45))
    assert moved.joints["spine"] == (100.0, 45.0) and "spine" not in joints.joints
    assert list(moved.joints)[:3] == ["pelvis", "spine", "neck"]
    assert "neck" not in moved.with_joint("neck", None).joints
    with pytest.raises(JointsError, match=r"with_joint: unknown joint name 'chin'"):
        joints.with_joint("chin", (1, 1))
    with pytest.raises(JointsError, match=r"Joints2D: joint 'spine' has a non-finite"):
        joints.with_joint("spine", (np.nan, 1))


def test_mirrored_swaps_names_not_coordinates() -> None:
    joints = sample()
    m = joints.mirrored()
    assert m.joints["r_shoulder"] == joints.joints["l_shoulder"]
    assert m.joints["l_wrist"] == joints.joints["r_wrist"]
    assert m.joints["pelvis"] == joints.joints["pelvis"]
    assert "l_shoulder" not in m.joints
    assert m.inactive == frozenset({"l_wrist", "r_knee"})
    assert m.mirrored() == joints


def test_frozen() -> None:
    with pytest.raises(AttributeError):
        sample().width = 3  # type: ignore[misc]


# -- malformed input ------------------------------------------------------------------------

MALFORMED = [
    (document(format="charanim.joints/2"), r"format must be 'charanim.joints/1', got 'charanim"),
    ({"image": {"width": 1, "height": 1}, "joints": {}}, r"format must be .*, got None"),
    (document(joints={"hand": [1, 2]}), r"unknown joint name 'hand'"),
    (document(joints={"head": [1, "2"]}), r"joint 'head' has a non-numeric coordinate"),
    (document(joints={"head": [1, True]}), r"joint 'head' has a non-numeric coordinate"),
    (document(joints={"head": [1, None]}), r"joint 'head' has a non-numeric coordinate"),
    (document(joints={"head": [1, 2, 3]}), r"joint 'head' must be \[x, y\], got 3 values"),
    (document(joints={"head": 5}), r"joint 'head' must be \[x, y\], got 5"),
    (document(joints={"head": {"x": 1, "y": 2}}), r"joint 'head' must be \[x, y\]"),
    (document(joints={"head": [1e400, 2]}), r"joint 'head' has a non-finite coordinate"),
    (document(joints={"head": [301, 20]}), r"joint 'head' at \[301, 20\] is far outside"),
    (document(joints={"head": [20, -51]}), r"joint 'head' at \[20, -51\] is far outside the 200x"),
    (document(joints=[["head", [1, 2]]]), r"'joints' must be an object of name: \[x, y\]"),
    (document(inactive=["wrist"]), r"unknown inactive joint name 'wrist'"),
    (document(inactive="head"), r"'inactive' must be a list of joint names"),
    (document(inactive=["head", "head"]), r"inactive joint 'head' is listed twice"),
    (document(image={"width": 0, "height": 10}), r"image width must be in 1\.\.65536, got 0"),
    (document(image={"width": 10, "height": -4}), r"image height must be in 1\.\.65536, got -4"),
    (document(image={"width": 10.5, "height": 4}), r"image width must be an integer, got 10\.5"),
    (document(image={"width": "10", "height": 4}), r"image width must be an integer, got '10'"),
    (document(image={"width": True, "height": 4}), r"image width must be an integer, got True"),
    (document(image={"width": 10}), r"'image' must be \{\"width\": W, \"height\": H\}"),
    (document(image=[10, 10]), r"'image' must be"),
    (document(comment="x"), r"unknown key\(s\) 'comment'"),
]


@pytest.mark.parametrize(("doc", "message"), MALFORMED)
def test_malformed_documents_are_refused_naming_the_file(
    tmp_path: Path, doc: dict, message: str
) -> None:
    path = write_text(tmp_path, json.dumps(doc))
    with pytest.raises(JointsError, match=rf"^{path}: {message}"):
        read_joints(path)


def test_missing_joints_key(tmp_path: Path) -> None:
    doc = document()
    del doc["joints"]
    path = write_text(tmp_path, json.dumps(doc))
    with pytest.raises(JointsError, match=rf"{path}: missing 'joints'"):
        read_joints(path)


def test_nan_literal_is_refused(tmp_path: Path) -> None:
    text = json.dumps(document()).replace("[100, 30]", "[NaN, 30]")
    path = write_text(tmp_path, text)
    with pytest.raises(JointsError, match=rf"{path}: joint 'neck' has a non-finite coordinate"):
        read_joints(path)
    path = write_text(tmp_path, text.replace("NaN", "-Infinity"))
    with pytest.raises(JointsError, match=r"joint 'neck' has a non-finite coordinate: \[-inf, 30"):
        read_joints(path)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('{"format": "charanim.joints/1", "format": "charanim.joints/1"}', "format"),
        (
            '{"format": "charanim.joints/1", "image": {"width": 9, "height": 9}, '
            '"joints": {"head": [1, 2], "head": [3, 4]}}',
            "head",
        ),
        ('{"format": "charanim.joints/1", "image": {"width": 9, "width": 9}}', "width"),
    ],
)
def test_duplicate_keys_are_refused(tmp_path: Path, text: str, key: str) -> None:
    path = write_text(tmp_path, text)
    with pytest.raises(JointsError, match=rf"{path}: duplicate key '{key}'"):
        read_joints(path)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b'{"format": ', r"not valid JSON"),
        (b"\xff\xfe{}", r"not UTF-8 text"),
        (b"[1, 2]", r"not a joints file \(expected charanim\.joints/1 JSON, an Anim"),
        (b"just: yaml\n", r"not a joints file"),
        (b"a: [1\n", r"not valid JSON or YAML"),
        (b"", r"not a joints file"),
    ],
)
def test_unreadable_files(tmp_path: Path, content: bytes, message: str) -> None:
    path = tmp_path / "bad.json"
    path.write_bytes(content)
    with pytest.raises(JointsError, match=rf"{path}: {message}"):
        read_joints(path)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.json"
    with pytest.raises(JointsError, match=rf"{path}: cannot read \(No such file"):
        read_joints(path)


def test_person_only_for_coco(tmp_path: Path) -> None:
    path = write_joints(tmp_path / "j.json", sample())
    with pytest.raises(JointsError, match=r"person= and image= apply only to COCO files"):
        read_joints(path, person=0)


def test_constructor_validates() -> None:
    with pytest.raises(JointsError, match=r"^Joints2D: unknown joint name 'Head'"):
        Joints2D(10, 10, {"Head": (1, 1)})
    with pytest.raises(JointsError, match=r"^Joints2D: image width must be an integer"):
        Joints2D(10.0, 10, {})  # type: ignore[arg-type]
    with pytest.raises(JointsError, match=r"^Joints2D: joint 'head' at \[16, 1\] is far outside"):
        Joints2D(10, 10, {"head": (10 * (1 + MARGIN) + 1, 1)})
    with pytest.raises(JointsError, match=r"^Joints2D: unknown inactive joint name 'x'"):
        Joints2D(10, 10, {}, frozenset({"x"}))


# -- writing --------------------------------------------------------------------------------


def test_write_is_atomic_and_leaves_no_temporary_files(tmp_path: Path) -> None:
    (tmp_path / "other.txt").write_text("keep me")
    path = write_joints(tmp_path / "j.json", sample())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["j.json", "other.txt"]
    assert (tmp_path / "other.txt").read_text() == "keep me"
    assert path.stat().st_mode & 0o777 == 0o644
    write_joints(path, sample().with_joint("spine", (1, 1)), overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["j.json", "other.txt"]
    assert read_joints(path).joints["spine"] == (1.0, 1.0)


def test_write_refuses_to_replace_a_different_file(tmp_path: Path) -> None:
    path = write_joints(tmp_path / "j.json", sample())
    before = path.read_bytes()
    with pytest.raises(JointsError, match=rf"{path}: exists with different content \(pass overw"):
        write_joints(path, sample().with_joint("spine", (1, 1)))
    assert path.read_bytes() == before
    other = write_text(tmp_path, "not joints", "notes.json")
    with pytest.raises(JointsError, match=r"exists with different content"):
        write_joints(other, sample())
    assert other.read_text() == "not joints"


def test_write_of_the_same_joints_is_a_no_op(tmp_path: Path) -> None:
    path = write_joints(tmp_path / "j.json", sample())
    # Same joints, different layout: still "the same file", left untouched.
    path.write_text(json.dumps(json.loads(path.read_text())))
    before = path.read_bytes()
    os.utime(path, (1, 1))
    write_joints(path, sample())
    assert path.read_bytes() == before and path.stat().st_mtime == 1


def test_write_failure_cleans_up(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        write_joints(tmp_path / "j.json", sample())
    assert list(tmp_path.iterdir()) == []


def test_write_refuses_folders_and_non_joints(tmp_path: Path) -> None:
    with pytest.raises(JointsError, match=rf"{tmp_path}: is a folder, not a joints file"):
        write_joints(tmp_path, sample())
    with pytest.raises(JointsError, match=r"write_joints needs a Joints2D, got dict"):
        write_joints(tmp_path / "j.json", {})  # type: ignore[arg-type]
