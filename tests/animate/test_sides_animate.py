"""A half-profile picture animated by the walk that turns 114°: where the clip shows the
figure's other side, the drawing is deformed mirrored and/or with left and right exchanged
(:mod:`charanim.animate.sides`), and every drawn joint still lands on a joint of the clip
-- its own where only mirrored, the other side's where exchanged."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.animate import animate
from charanim.data import motion_path
from charanim.fidelity.runner import Case, load_clip
from charanim.fidelity.scene import View, make_scene
from charanim.joints import Joints2D
from charanim.motion import load_motion
from charanim.prepare import prepare_character
from charanim.skeleton import JOINTS


@pytest.fixture(scope="module")
def walk_at_45():
    case = Case(str(motion_path("walk_cmu131_01")), View(yaw_deg=45.0, size=(200, 250)))
    motion = load_clip(case.clip)
    frames = case.frames(motion)
    scene = make_scene(motion, frames, case.view)
    w, h = scene.view.size
    joints = Joints2D(
        w, h, {n: (float(x), float(y)) for n, (x, y) in zip(JOINTS, scene.joints, strict=True)}
    )
    char = prepare_character(
        scene.picture, joints, motion_path("walk_cmu131_01"), mask=scene.mask, progress=False
    )
    spec = f"{frames[0]}:{frames[-1] + 1}:{frames[1] - frames[0]}"
    return char, load_motion(motion_path("walk_cmu131_01")), spec


def test_the_drawn_joints_land_on_the_clips(walk_at_45):
    char, motion, spec = walk_at_45
    assert char.template == "half"
    kw = dict(frames=spec, fps="clip", in_place=True, transparent=True, backend="cpu")
    anim = animate(char, motion, **kw)
    sides = anim.sides
    assert sides is not None and sides.mirrored.any() and not sides.mirrored.all()
    assert any("other side" in n and "--no-swap-sides" in n for n in anim.notes)
    meshes = anim.meshes()
    drawn = meshes.vertices[:, np.asarray(char.joint_vertex)]
    want = anim._builder.project(sides.labelled(anim.poses))
    np.testing.assert_allclose(drawn, want, atol=1e-3)
    # Mirrored alone, each drawn joint is on its own joint: the reflection is undone.
    alone = sides.mirrored & ~sides.exchanged
    if alone.any():
        np.testing.assert_allclose(drawn[alone], meshes.joints[alone], atol=1e-3)
    # The picture's frame is drawn as it is.
    assert not sides.mirrored[0] and not sides.exchanged[0]
    plain = animate(char, motion, **kw, swap_sides=False)
    assert plain.sides is None and not any("other side" in n for n in plain.notes)
    np.testing.assert_allclose(
        plain.meshes().vertices[:, np.asarray(char.joint_vertex)], meshes.joints, atol=1e-3
    )
    # The mirrored frames' triangles are all reflected (turned over on the picture), the
    # others keep the picture's orientation where the deformer did.
    tri = np.asarray(char.triangles)
    v = meshes.vertices
    a, b, c = v[:, tri[:, 0]], v[:, tri[:, 1]], v[:, tri[:, 2]]
    area = (b - a)[..., 0] * (c - a)[..., 1] - (b - a)[..., 1] * (c - a)[..., 0]
    rest = np.asarray(char.start_vertices)[tri]
    sign0 = np.sign(
        (rest[:, 1] - rest[:, 0])[:, 0] * (rest[:, 2] - rest[:, 0])[:, 1]
        - (rest[:, 1] - rest[:, 0])[:, 1] * (rest[:, 2] - rest[:, 0])[:, 0]
    )
    same = (np.sign(area) == sign0[None]).mean(axis=1)
    assert (same[sides.mirrored] < 0.05).all() and (same[~sides.mirrored] > 0.95).all()
