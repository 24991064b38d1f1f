"""A mesh that charanim built must never be one it refuses: the start shape of a CMU clip
(pelvis = midpoint of the hips) once had a triangle of three collinear handles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from charanim import data
from charanim.character import load_character, save_character
from charanim.deform import Deformer, check_rest_triangles
from charanim.errors import GeometryError
from charanim.motion import load_motion
from charanim.prepare import prepare_character
from charanim.shapes import held_bone_vertices
from charanim.skeleton import BONES, INDEX

CASE = Path(__file__).parent / "data" / "degenerate_rest_triangle"


@pytest.fixture(scope="module")
def walk():
    return load_motion(data.motion_path("walk_cmu131_01"))


def test_the_repro_prepares_a_character_that_animates(walk, tmp_path):
    c = prepare_character(
        CASE / "input.png", CASE / "joints.json", walk, mask=CASE / "mask.png", progress=False
    )
    # What animate checks first: every rest (start-shape) triangle has an area...
    check_rest_triangles(c.start_vertices, c.triangles)
    # ...and the saved character's deformer can be built and solved at the start pose.
    save_character(c, tmp_path / "w30")
    again = load_character(tmp_path / "w30")
    solver = Deformer(again.start_vertices, again.triangles, again.handle_indices)
    out = solver.solve(again.start_vertices[again.handle_indices])
    np.testing.assert_allclose(out, again.start_vertices, atol=1e-6)


def _hips(l_hip_y: float):
    """A pelvis at the origin, the hips at x = -1 and x = 1 (the left one at height
    ``l_hip_y``), one bone vertex halfway along each pelvis-hip bone; a triangle of those
    three handles and one with a free vertex (vertex 18)."""
    P = np.hstack([np.eye(3), [[0.0], [0.0], [10.0]]])  # the camera 10 units behind z = 0
    pose = np.zeros((16, 3))
    pose[:, 2] = np.linspace(0.0, 1.0, 16)  # the other joints anywhere in front
    pose[INDEX["pelvis"]] = (0.0, 0.0, 0.0)
    pose[INDEX["l_hip"]] = (1.0, l_hip_y, 0.0)
    pose[INDEX["r_hip"]] = (-1.0, 0.0, 0.0)
    jv = np.arange(16)
    bones = [BONES.index(("pelvis", "l_hip")), BONES.index(("pelvis", "r_hip"))]
    bv, bvb, bvt = np.array([16, 17]), np.array(bones), np.array([0.5, 0.5])
    tris = np.array([[INDEX["pelvis"], 16, 17], [16, 18, 17]])
    return tris, jv, bv, bvb, bvt, P, pose


def test_bone_vertices_that_flatten_a_triangle_of_handles_are_released():
    tris, jv, bv, bvb, bvt, P, pose = _hips(0.0)  # pelvis = midpoint of the hips (CMU)
    assert held_bone_vertices(tris, jv, bv, bvb, bvt, P, pose).tolist() == [False, False]
    # a V-shaped pelvis (most clips): they stay handles
    tris, jv, bv, bvb, bvt, P, pose = _hips(0.3)
    assert held_bone_vertices(tris, jv, bv, bvb, bvt, P, pose).tolist() == [True, True]
    # a triangle with a free corner is the ARAP step's to shape: nothing is released
    tris, jv, bv, bvb, bvt, P, pose = _hips(0.0)
    assert held_bone_vertices(tris[1:], jv, bv, bvb, bvt, P, pose).tolist() == [True, True]


def test_check_rest_triangles_names_the_triangle():
    rest = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    check_rest_triangles(rest, np.array([[0, 1, 3]]))
    with pytest.raises(GeometryError, match=r"rest triangle 1 \(vertices \[0, 1, 2\]\) is degen"):
        check_rest_triangles(rest, np.array([[0, 1, 3], [0, 1, 2]]))
