"""Fixtures of the shape-fitting tests: synthetic pictures and the bundled characters."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from shape_pictures import make_synthetic


@pytest.fixture(scope="session")
def synthetic():
    """A cache of synthetic pictures by ``(seed, yaw)``."""
    cache = {}

    def get(seed: int = 0, yaw: float = 0.0):
        key = (seed, yaw)
        if key not in cache:
            cache[key] = make_synthetic(seed, yaw_deg=yaw)
        return cache[key]

    return get


@pytest.fixture(scope="session")
def bundled():
    """``name -> (picture, joints, fit, start_pose, mask or None)`` for the bundled characters,
    the camera fitted with the zombie_walk_fair clip."""
    from charanim import data
    from charanim.camera import fit_camera
    from charanim.image import read_image, read_mask
    from charanim.joints import read_joints
    from charanim.motion import load_motion

    motion = load_motion(data.motion_path("zombie_walk_fair"))
    cache = {}

    def get(name: str):
        if name not in cache:
            pic = read_image(data.character_picture(name))
            joints = read_joints(data.character_joints(name))
            fit = fit_camera(joints, motion)
            d = data.character_dir(name)
            size = (pic.shape[1], pic.shape[0])
            mask = read_mask(d / "mask.png", size=size) if (d / "mask.png").exists() else None
            cache[name] = (pic, joints, fit, motion.positions[fit.start_frame], mask)
        return cache[name]

    return get
