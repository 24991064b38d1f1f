"""The front template keeps arms and trunk apart (paper §6, Fig. 3a): built with its limbs
spread, fitted by ARAP onto arms that hang against the body, it has no triangle joining an
arm to the trunk, so raising the arms stretches no web of texture between them."""

from __future__ import annotations

import numpy as np
import pytest
from shape_pictures import POSE_ARMS_DOWN, make_synthetic

from charanim import Deformer
from charanim.shapes import FittedShape, fit_shape, flipped_triangles
from charanim.shapes.fit import bone_handle_positions
from charanim.shapes.silhouette import rasterize_triangles
from charanim.shapes.templates import (
    BONE_INDEX,
    build_template,
    figure_height,
    segment_distance,
    spread_limbs,
)
from charanim.skeleton import BONES, INDEX
from meshcheck import signed_areas

_ARM = {
    k: [BONE_INDEX[(f"{k}_shoulder", f"{k}_elbow")], BONE_INDEX[(f"{k}_elbow", f"{k}_wrist")]]
    for k in "lr"
}
_TRUNK = [
    BONE_INDEX[b]
    for b in (("pelvis", "spine"), ("spine", "neck"), ("pelvis", "l_hip"), ("pelvis", "r_hip"))
]


def mixing_triangles(shape: FittedShape) -> np.ndarray:
    """(T,) bool: triangles with a vertex led by an arm bone and one led by a trunk bone,
    away from that arm's shoulder (further than a sixth of the figure height in T')."""
    lead = np.argmax(shape.vertex_bone_weights, axis=1)[shape.triangles]  # (T, 3)
    trunk = np.isin(lead, _TRUNK).any(axis=1)
    h = figure_height(shape.joints)
    out = np.zeros(len(shape.triangles), dtype=bool)
    centroid = shape.rest_vertices[shape.triangles].mean(axis=1)
    for k, arm in _ARM.items():
        far = np.linalg.norm(centroid - shape.joints[INDEX[f"{k}_shoulder"]], axis=1) > h / 6
        out |= np.isin(lead, arm).any(axis=1) & trunk & far
    return out


def areas(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.abs(signed_areas(v, t))


def arms_up(joints: np.ndarray) -> np.ndarray:
    """The joints with both arms turned about their shoulders to point up and out."""
    out = joints.copy()
    for k, sign in (("l", 1.0), ("r", -1.0)):
        sh = joints[INDEX[f"{k}_shoulder"]]
        side = np.sign(sh[0] - joints[INDEX["neck"], 0]) or sign
        ang = np.radians(-150.0) * side  # image y down: up and outwards
        c, s = np.cos(ang), np.sin(ang)
        rot = np.array([[c, -s], [s, c]])
        for j in ("elbow", "wrist"):
            out[INDEX[f"{k}_{j}"]] = sh + (joints[INDEX[f"{k}_{j}"]] - sh) @ rot.T
    return out


@pytest.fixture(scope="module")
def arms_down():
    return make_synthetic(0, pose=POSE_ARMS_DOWN)


def test_spread_limbs_clear_the_trunk(arms_down):
    sk = arms_down.fit.project(arms_down.start_pose)
    spread = spread_limbs(sk)
    tmpl = build_template("front", spread)
    h = figure_height(spread)
    trunk = [BONE_INDEX[("pelvis", "spine")], BONE_INDEX[("spine", "neck")]]
    a = spread[[INDEX[BONES[b][0]] for b in trunk]]
    c = spread[[INDEX[BONES[b][1]] for b in trunk]]
    for k in "lr":
        d = segment_distance(spread[[INDEX[f"{k}_elbow"], INDEX[f"{k}_wrist"]]], a, c)
        assert d.min() > 0.15 * h
        # The shoulders stay; only the arms turn, keeping their bone lengths.
        sh = INDEX[f"{k}_shoulder"]
        np.testing.assert_allclose(spread[sh], sk[sh])
        for p, q in ((f"{k}_shoulder", f"{k}_elbow"), (f"{k}_elbow", f"{k}_wrist")):
            np.testing.assert_allclose(
                np.linalg.norm(spread[INDEX[q]] - spread[INDEX[p]]),
                np.linalg.norm(sk[INDEX[q]] - sk[INDEX[p]]),
            )
    assert tmpl.mesh.n_layers == 1


@pytest.mark.parametrize("with_mask", [True, False], ids=["mask", "grabcut"])
def test_hanging_arms_are_not_joined_to_the_trunk(arms_down, with_mask):
    s = arms_down
    shape = fit_shape(
        s.picture, s.joints, s.fit, s.start_pose, mask=s.silhouette if with_mask else None
    )
    assert shape.template == "front"
    assert shape.built_on.endswith("_spread")
    assert flipped_triangles(shape.rest_vertices, shape.triangles).size == 0
    assert not mixing_triangles(shape).any()
    cover = rasterize_triangles(shape.rest_vertices, shape.triangles, s.silhouette.shape)
    # Measured: 0.965 with the mask and with GrabCut.
    assert (cover & s.silhouette).sum() / (cover | s.silhouette).sum() >= 0.95

    # Arms up: the triangles between arm and trunk do not stretch into a web.
    handles = shape.handle_indices
    q = bone_handle_positions(arms_up(shape.joints), shape.bone_vertex_bone, shape.bone_vertex_t)
    up = Deformer(shape.rest_vertices, shape.triangles, handles).solve(q)
    a0 = areas(shape.rest_vertices, shape.triangles)
    a1 = areas(up, shape.triangles)
    # Measured: total area +1 %, the arm-trunk triangles 0 % of it.
    assert a1.sum() < 1.1 * a0.sum()
    assert a1[mixing_triangles(shape)].sum() < 0.01 * a1.sum()
