"""The optional per-joint "confidence" map of charanim.joints/1 (written by charanim.detect)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from charanim.errors import JointsError
from charanim.joints import FORMAT, Joints2D, read_joints, write_joints


def detected() -> Joints2D:
    return Joints2D(
        200,
        100,
        {"pelvis": (100.0, 60.0), "neck": (100.0, 30.0), "r_wrist": (80.0, 55.0)},
        frozenset({"r_wrist"}),
        {"pelvis": 0.98765, "neck": 1.0, "r_wrist": 0.2},
    )


def test_round_trip_through_a_file(tmp_path: Path) -> None:
    j = detected()
    assert j.confidence == {"pelvis": 0.988, "neck": 1.0, "r_wrist": 0.2}  # 3 decimals
    path = write_joints(tmp_path / "a.joints.json", j)
    doc = json.loads(path.read_text())
    assert doc["confidence"] == {"pelvis": 0.988, "neck": 1.0, "r_wrist": 0.2}
    back = read_joints(path)
    assert back == j and hash(back) == hash(j)
    write_joints(path, back)  # the same joints: a no-op, not a refusal


def test_files_without_confidence_read_and_write_as_before(tmp_path: Path) -> None:
    j = Joints2D(200, 100, {"pelvis": (100.0, 60.0)})
    text = j.to_json()
    assert "confidence" not in text  # byte-for-byte the old format
    assert read_joints(write_joints(tmp_path / "b.json", j)).confidence == {}


def test_moving_a_joint_drops_its_confidence_and_mirroring_swaps_it() -> None:
    j = detected()
    moved = j.with_joint("pelvis", (101.0, 61.0))
    assert "pelvis" not in moved.confidence and moved.confidence["neck"] == 1.0
    assert j.mirrored().confidence["l_wrist"] == 0.2


@pytest.mark.parametrize(
    ("confidence", "message"),
    [
        ([0.5], "'confidence' must be an object"),
        ({"tail": 0.5}, "unknown confidence joint name 'tail'"),
        ({"neck": 1.5}, r"confidence of 'neck' must be a number in \[0, 1\], got 1.5"),
        ({"neck": "high"}, "confidence of 'neck' must be a number"),
        ({"neck": True}, "confidence of 'neck' must be a number"),
    ],
)
def test_malformed_confidence_is_refused(tmp_path: Path, confidence: object, message: str) -> None:
    doc = {
        "format": FORMAT,
        "image": {"width": 200, "height": 100},
        "joints": {"neck": [100, 30]},
        "confidence": confidence,
    }
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(JointsError, match=f"{path}: {message}"):
        read_joints(path)
