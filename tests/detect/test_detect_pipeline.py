"""A bare photo through the whole pipeline: detected joints and mask against the hand joints."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import charanim
from charanim import data
from charanim.animate import animate
from charanim.cli import main
from charanim.detect.resolve import MASK_THRESHOLD
from charanim.joints import read_joints
from charanim.motion import load_motion
from charanim.prepare import prepare_character

SKIER = "photo_skier_coco785"
CLIP = "wave_hello_fair"
FRAMES = "0:400:100"


def _silhouettes(character, motion) -> list[np.ndarray]:  # type: ignore[no-untyped-def]
    """The figure's outline per frame, its holes filled: the detected mask keeps the gaps it
    sees between an arm and the trunk or the legs as background (see-through), the hand
    joints' GrabCut silhouette fills them, and the test is about where the figures are."""
    from scipy import ndimage

    anim = animate(character, motion, frames=FRAMES, fps="clip", transparent=True, backend="cpu")
    return [ndimage.binary_fill_holes(frame[..., 3] > 127) for frame in anim]


@pytest.mark.slow
def test_frames_from_detected_joints_overlap_the_hand_joint_run() -> None:
    # The street man. On the skier the wave picks another start frame from the detected
    # joints (293 instead of 406: the 'half' template turned the other way) and the frames
    # overlap by 0.55 only: the start pose is a discrete choice that small shifts flip.
    name = "photo_street_man_usgov"
    picture = data.character_picture(name)
    motion = load_motion(data.motion_path(CLIP))
    hand = prepare_character(
        picture, read_joints(data.character_joints(name)), motion, progress=False
    )
    d = charanim.detect(picture)
    mask = np.where(d.mask >= MASK_THRESHOLD, 255, 0).astype(np.uint8)
    auto = prepare_character(picture, d.joints, motion, mask=mask, progress=False)
    ious = []
    for a, b in zip(_silhouettes(hand, motion), _silhouettes(auto, motion), strict=True):
        ious.append((a & b).sum() / (a | b).sum())
    assert min(ious) >= 0.8, ious


@pytest.mark.slow
def test_animate_a_bare_photo(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    bare = tmp_path / "skier.jpg"
    shutil.copy(data.character_picture(SKIER), bare)
    out = tmp_path / "frames"
    argv = ["animate", str(bare), "--motion", CLIP, "--frames", "0:40:20", "-o", f"{out}/"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "joints: detected by the photo path" in err
    assert bare.with_suffix(".joints.json").is_file() and len(list(out.glob("*.png"))) == 2


@pytest.mark.slow
def test_prepare_a_bare_photo(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    bare = tmp_path / "skier.jpg"
    shutil.copy(data.character_picture(SKIER), bare)
    argv = ["prepare", str(bare), "--motion", CLIP, "-o", str(tmp_path / "c"), "--no-progress"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "joints: detected by the photo path" in captured.err
    assert f"character saved to {tmp_path / 'c'}" in captured.out
    assert read_joints(bare.with_suffix(".joints.json")).confidence
