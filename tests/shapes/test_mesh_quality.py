"""The prepared meshes of real characters have no sub-pixel "dust" triangles.

With bones as constraints the triangulator refines its whole working triangulation; while
that was the convex hull of the input, a hull edge passing a hundredth of a pixel from a
flat outline edge (ad_char1's left sole) made the refinement split the outline again and
again: 1108 of ad_char1's 2786 triangles were under 1/20 px^2, the skier's 333 of 2180.
Such triangles cannot show on screen, fold freely in animation and cost solver time. The
triangulator now encloses the input in a frame well beyond it, and the template's outlines
are split at the template's spacing and kept clear of the joints (so snapping still has
vertices to move, and no outline passes a hair from a point).
"""

from __future__ import annotations

import numpy as np
import pytest

from charanim import data
from charanim.camera import fit_camera
from charanim.image import read_image, read_mask
from charanim.joints import read_joints
from charanim.motion import load_motion
from charanim.prepare import complete_joints, prepare_character
from charanim.shapes import fit_shape
from charanim.shapes.templates import (
    clear_ring,
    densify_ring,
    polygon_self_intersects,
    segment_distance,
)

#: Smallest triangle that shows on screen, px^2 (as in tests/animate/test_folds.py).
MIN_AREA = 0.05
#: Refinement aims at 25 degrees; snapped outlines keep corners down to 15 degrees (sharper
#: spikes are cut off) and the triangles in such a corner cannot be better.
MIN_ANGLE_DEG = 15.0


def areas_and_angles(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T,) signed areas and (T,) smallest angles in degrees."""
    p = vertices[triangles]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    angles = []
    for k in range(3):
        u = p[:, (k + 1) % 3] - p[:, k]
        w = p[:, (k + 2) % 3] - p[:, k]
        cos = (u * w).sum(axis=1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
        angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return area, np.min(angles, axis=0)


def mask_of(name: str):
    path = data.character_dir(name) / "mask.png"
    return path if path.is_file() else None


def check_mesh(vertices: np.ndarray, triangles: np.ndarray, what: str) -> None:
    area, angle = areas_and_angles(np.asarray(vertices), np.asarray(triangles))
    tiny = int((area < MIN_AREA).sum())
    assert tiny == 0, f"{what}: {tiny} of {len(area)} triangles under {MIN_AREA} px^2"
    assert angle.min() >= MIN_ANGLE_DEG, f"{what}: smallest angle {angle.min():.2f} degrees"


# Measured before -> after (triangles under 1/20 px^2 of all triangles): ad_char1 with
# jumping_jacks_cmu14 1108/2786 -> 0/531, with zombie_walk_fair 442/1678 -> 0/379, the skier
# 333/2180 -> 0/1099; smallest angles now 27.2, 25.5, 25.0 degrees.
@pytest.mark.parametrize(
    ("name", "clip"),
    [
        ("ad_char1", "jumping_jacks_cmu14"),
        ("ad_char1", "zombie_walk_fair"),
        ("photo_skier_coco785", "jumping_jacks_cmu14"),
    ],
)
def test_prepared_characters_have_no_dust(name, clip):
    character = prepare_character(
        data.character_picture(name),
        data.character_joints(name),
        load_motion(data.motion_path(clip)),
        mask=mask_of(name),
        progress=False,
    )
    check_mesh(character.rest_vertices, character.triangles, f"{name} prepared with {clip}")


# ad_char2 12/4216 -> 0/4040, ad_char4 (the half template, four layers) 81/5182 -> 0/4593;
# smallest angles 25.2 and 25.0. photo_street_man_usgov is not here: fitted to its joints,
# its front template's outline crosses itself (D's arms over the trunk), so snapping keeps
# D's mesh and moves it by ARAP handles (charanim.shapes.fit), which squashes ten of its
# triangles (0.16-1.2 px^2 in the template T) under 1/20 px^2 (201 before).
@pytest.mark.parametrize("name", ["ad_char2", "ad_char4"])
def test_fitted_shapes_have_no_dust(name):
    picture = read_image(data.character_picture(name))
    size = (picture.shape[1], picture.shape[0])
    joints = read_joints(data.character_joints(name))
    motion = load_motion(data.motion_path(data.DEFAULT_MOTION))
    fit = fit_camera(joints, motion, size)
    mask = mask_of(name)
    shape = fit_shape(
        picture,
        complete_joints(joints, fit.reprojected),
        fit,
        np.asarray(motion.positions[fit.start_frame], dtype=np.float64),
        mask=None if mask is None else read_mask(mask, size=size),
    )
    check_mesh(shape.rest_vertices, shape.triangles, f"{name} ({shape.template} template)")
    check_mesh(shape.template_vertices, shape.template_triangles, f"{name}'s template T")


def test_densify_ring_keeps_the_corners_and_bounds_the_edges():
    ring = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 3.0], [0.0, 3.0]])
    out = densify_ring(ring, 2.5)
    # Every corner is kept, in order; 10 / 2.5 = 4 pieces and 3 / 2.5 -> 2 pieces.
    np.testing.assert_array_equal(out[[0, 4, 6, 10]], ring)
    assert len(out) == 12
    edges = np.linalg.norm(np.roll(out, -1, axis=0) - out, axis=1)
    np.testing.assert_allclose(edges, [2.5] * 4 + [1.5] * 2 + [2.5] * 4 + [1.5] * 2)
    # Short edges are left alone.
    np.testing.assert_array_equal(densify_ring(ring, 20.0), ring)


def test_clear_ring_moves_the_outline_off_a_joint():
    # A long edge passing 0.04 px above a joint (an ankle at the tip of a foot), a bone
    # running up from it, and a vertex 0.3 px from the bone's other end.
    ring = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 10.0], [10.3, 10.0], [0.0, 10.0]])
    ring[:2, 1] = -0.04
    points = np.array([[10.0, 0.0], [10.0, 9.7], [5.0, 5.0]])
    segments = np.array([[0, 1]])
    out = clear_ring(densify_ring(ring, 4.0), points, segments, 1.0)
    assert not polygon_self_intersects(out)
    e0, e1 = out, np.roll(out, -1, axis=0)
    # Nothing much closer than the clearance (the edges are chords of a circle around the
    # joint, vertices half a clearance apart: 0.966 measured) ...
    assert segment_distance(points, e0, e1).min() >= 0.95
    bone = segment_distance(out, points[segments[:, 0]], points[segments[:, 1]])
    assert bone.min() >= 0.999
    # ... with no outline edge that short itself (0.49 measured).
    assert np.linalg.norm(e1 - e0, axis=1).min() >= 0.4
    # ... and the rest of the outline where it was: the far corners have not moved.
    for corner in ([20.0, 10.0], [0.0, 10.0], [20.0, -0.04]):
        assert np.linalg.norm(out - corner, axis=1).min() < 1e-9


def test_clear_ring_opens_a_pinch_between_two_stretches_of_outline():
    # A U whose legs' inner sides come within 0.01 px of each other (an arm's outline
    # snapped against the trunk's), a joint in each leg and a bone through the bottom.
    ring = np.array(
        [[0, 0], [10, 0], [10, 10], [6, 10], [5.0, 7], [6, 3], [4, 3], [4.99, 7], [4, 10], [0, 10]],
        dtype=np.float64,
    )
    points = np.array([[2.0, 5.0], [8.0, 5.0], [5.0, 1.5]])
    segments = np.array([[0, 2], [2, 1]])
    dense = densify_ring(ring, 1.0)
    out = clear_ring(dense, points, segments, 1.0)
    assert not polygon_self_intersects(out)
    # No vertex is now within a clearance of an edge further than two edges along the
    # outline (the legs were 0.01 px apart; 1.04 measured).
    n = len(out)
    steps = (np.arange(n)[None] - np.arange(n)[:, None]) % n
    gap = segment_distance(out, out, np.roll(out, -1, axis=0))
    assert gap[(steps > 2) & (steps < n - 3)].min() >= 0.99
    # The triangulation of the pinch was dust (1.4e-4 px^2); the cleared outline's is not
    # (0.10 px^2 the smallest).
    from charanim.mesh import triangulate

    for ring_in, tiny in ((dense, True), (out, False)):
        tri = triangulate(ring_in, points=points, segments=segments, min_angle_deg=25, max_area=1)
        area, _ = areas_and_angles(tri.vertices, tri.triangles)
        assert (area.min() < MIN_AREA) == tiny, area.min()
