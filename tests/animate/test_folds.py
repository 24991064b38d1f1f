"""No folded triangles on real characters (issue: "animation of real characters ... produces
no flipped triangles"): two bundled characters, a drawing and a photo, prepared for real
and driven by three real clips. A fold is counted against T' (``rest_vertices``, the
texture coordinates the renderer draws with), so a triangle the start shape T_o turned over
counts in every frame. The raw least-squares solutions do fold triangles where handles
crowd; :class:`charanim.deform.Untangler` (on by default) mends them locally, and the start
shape itself is fold-free (:func:`charanim.shapes.foldfree.untangle_region`). None is left."""

from __future__ import annotations

import numpy as np
import pytest

from charanim import data
from charanim.animate import animate
from charanim.motion import load_motion
from charanim.prepare import prepare_character
from meshcheck import oriented_ratio, signed_areas

CLIPS = ["jumping_jacks_cmu14", "zombie_walk_fair", "dance_rokoko_jesse"]


@pytest.fixture(scope="module", params=["ad_char1", "photo_skier_coco785"])
def character(request):
    name = request.param
    mask = data.character_dir(name) / "mask.png"
    return prepare_character(
        data.character_picture(name),
        data.character_joints(name),
        load_motion(data.motion_path(data.DEFAULT_MOTION)),
        mask=mask if mask.is_file() else None,
        progress=False,
    )


@pytest.mark.parametrize("clip", CLIPS)
def test_real_characters_do_not_fold(character, clip):
    motion = load_motion(data.motion_path(clip))
    kw = dict(frames="::2", fps="clip", in_place=True, keep_heading=True)
    raw = animate(character, motion, untangle=False, **kw).meshes().vertices
    anim = animate(character, motion, **kw)
    meshes = anim.meshes()
    c = character
    rest, tris = np.asarray(c.start_vertices), np.asarray(c.triangles)
    texture = np.asarray(c.rest_vertices)
    # The start shape has no fold: a triangle T_o turned over against T' would be drawn
    # mirrored in every frame (ARAP alone left 2 on ad_char1 and 4 on the skier's forearm,
    # which the start pose points at the camera).
    assert oriented_ratio(rest, texture, tris).min() > 0
    # Triangles of under 1/20 px^2 in T_o cannot show on screen (prepared meshes have none
    # since the triangulator's refinement keeps clear of the outline; this keeps the count
    # about what a viewer sees should a mesh have them again).
    visible = np.abs(signed_areas(rest, tris)) >= 0.05
    before = (oriented_ratio(raw, texture, tris) <= 0)[:, visible]
    after = (oriented_ratio(meshes.vertices, texture, tris) <= 0)[:, visible]
    # The problem is real: the deformer alone folds triangles on these clips ...
    assert before.sum() > 0
    # ... and the repair leaves none. Measured, visible folded triangle-frames before:
    # ad_char1 126, 2184, 1609; the skier 112, 2989, 5746. Local vertex moves alone left
    # 0, 0, 0 and 0, 58, 13 (the skier's left shoulder when the zombie walk's arms point
    # at the camera, its left hip in the dance: stars collapsed to a few pixels around
    # their handles, where no single vertex has room); the fallback that re-places such a
    # region jointly mends those. With the start shape's folds, as before, the repaired
    # frames kept 126, 780, 1011 and 252, 1612, 2038.
    assert after.sum() == 0, (after.sum(), before.sum())
    assert sum(b for b, _ in anim.fold_stats.values()) >= before.sum()
    # Handles stay exactly on the projected joints; moves stay local: within the documented
    # budget, scaled with the frame. The local moves keep to half of each vertex's longest
    # rest edge per axis; the fallback, which runs only on a region the local moves left
    # folded, to 0.85: with half it left one fold in each of the skier's zombie walk
    # (frame 91) and dance (frame 416), its free vertices piled up against their limits
    # around two handles 0.6 px apart (tests/deform/test_untangle_skier.py); with 0.75
    # rounding noise left some (below).
    np.testing.assert_allclose(meshes.vertices[:, c.joint_vertex], meshes.joints, atol=1e-6)
    # Frames where the toe-driven foot frames (on by default for the skier's half template)
    # left folds the untangler could not mend are deformed again with the shins carrying the
    # feet (Animation.shin_frames): their raw solution is the shins'. Rare: the skier's
    # dance, 1 frame of 504 when written (3 triangles collapsed onto handles at the hips).
    shins = sorted(anim.shin_frames)
    assert len(shins) <= 0.01 * anim.n_frames, shins
    if shins:
        raw = raw.copy()
        raw[shins] = (
            animate(character, motion, untangle=False, feet=False, **kw).meshes().vertices[shins]
        )
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    length = np.linalg.norm(rest[edges[:, 0]] - rest[edges[:, 1]], axis=1)
    reach = np.zeros(len(rest))
    np.maximum.at(reach, edges[:, 0], length)
    np.maximum.at(reach, edges[:, 1], length)
    # The frame's scale: the square root of its total (unsigned) area over the rest mesh's.
    raw_area, rest_area = (np.abs(signed_areas(p, tris)).sum(axis=-1) for p in (raw, rest))
    scale = np.sqrt(raw_area / rest_area)[:, None]  # (F, 1)
    moved = np.abs(meshes.vertices - raw).max(axis=-1)  # (F, V), per axis (L-inf)
    bound = 0.85 * reach * scale
    assert (moved <= bound * (1 + 1e-9)).all(), float((moved / bound).max())


@pytest.mark.parametrize("noise", [1e-12, -1e-12, 3e-12, 1e-11])
def test_no_folds_is_not_luck(character, noise):
    """The repair leaves no fold on the poses scaled by 1 + noise, a change of the size of
    rounding (a matmul against an einsum in the projection moves the targets by as much):
    with the fallback's earlier limits (moves within 0.75 of a rest edge, regions of 48
    vertices) these left 3, 15, 18 and 3 folded triangle-frames over the two characters
    and three clips, one region of 49-56 vertices on the skier's zombie walk among them."""
    c = character
    rest, tris = np.asarray(c.start_vertices), np.asarray(c.triangles)
    visible = np.abs(signed_areas(rest, tris)) >= 0.05
    left = {}
    for clip in CLIPS:
        motion = load_motion(data.motion_path(clip))
        anim = animate(c, motion, frames="::2", fps="clip", in_place=True, keep_heading=True)
        anim.poses = anim.poses * (1.0 + noise)
        vertices = anim.meshes().vertices
        left[clip] = int((oriented_ratio(vertices, c.rest_vertices, tris) <= 0)[:, visible].sum())
    assert sum(left.values()) == 0, left
