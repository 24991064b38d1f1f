"""Fitting a template to a picture (paper §6): synthetic ground truth, real characters,
bad input."""

from __future__ import annotations

import numpy as np
import pytest

from charanim import data
from charanim.errors import ImageError, InputError
from charanim.shapes import FittedShape, fit_shape, flipped_triangles, start_shape
from charanim.shapes.silhouette import rasterize_triangles
from charanim.skeleton import BONES, INDEX


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def coverage(shape: FittedShape) -> np.ndarray:
    return rasterize_triangles(shape.rest_vertices, shape.triangles, shape.silhouette.shape)


def check_shape(shape: FittedShape) -> None:
    """The invariants every fitted shape keeps."""
    t = shape.triangles
    # T' and D are valid, counter-clockwise layered meshes; the joints are their vertices.
    assert flipped_triangles(shape.rest_vertices, t).size == 0
    assert flipped_triangles(shape.fitted_vertices, shape.template_triangles).size == 0
    np.testing.assert_array_equal(shape.rest_vertices[shape.joint_vertex], shape.joints)
    assert len(np.unique(shape.handle_indices)) == len(shape.handle_indices)
    # Bone vertices on the user's bones at their fraction t.
    a = shape.joints[[INDEX[BONES[b][0]] for b in shape.bone_vertex_bone]]
    c = shape.joints[[INDEX[BONES[b][1]] for b in shape.bone_vertex_bone]]
    expect = a + shape.bone_vertex_t[:, None] * (c - a)
    np.testing.assert_allclose(shape.rest_vertices[shape.bone_vertex], expect, atol=1e-6)
    # Stitching: the shared vertices are in both layers' triangles.
    used = [set(np.unique(t[shape.triangle_layer == k]).tolist()) for k in range(shape.n_layers)]
    for limb, body, shared in shape.stitch:
        assert set(shared.tolist()) <= used[limb] & used[body]
    w = shape.vertex_bone_weights
    assert w.shape == (len(shape.rest_vertices), 15)
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    assert (w >= 0).all()
    # Inflation: zero on the outline, positive inside, largest near the bones.
    assert (shape.inflation >= 0).all()
    assert np.allclose(shape.inflation[np.concatenate(shape.outline)], 0.0, atol=1e-6)
    assert shape.inflation[shape.joint_vertex].mean() > np.median(shape.inflation)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("with_mask", [True, False], ids=["mask", "grabcut"])
def test_snapping_reaches_the_true_outline(synthetic, seed, with_mask):
    s = synthetic(seed)
    mask = s.silhouette if with_mask else None
    shape = fit_shape(s.picture, s.joints, s.fit, s.start_pose, mask=mask)
    assert shape.silhouette_source == ("mask" if with_mask else "grabcut")
    assert shape.template == "front"
    check_shape(shape)
    # Measured: 0.969-0.970 with the mask and with GrabCut (the picture is well contrasted,
    # GrabCut recovers the silhouette exactly).
    assert iou(coverage(shape), s.silhouette) >= 0.95
    # D, before snapping, is much further off: the template's widths are not the figure's.
    d = rasterize_triangles(shape.fitted_vertices, shape.template_triangles, s.silhouette.shape)
    assert iou(d, s.silhouette) < iou(coverage(shape), s.silhouette)


@pytest.mark.parametrize("with_mask", [True, False], ids=["mask", "grabcut"])
@pytest.mark.parametrize(("yaw", "template"), [(45.0, "half"), (90.0, "side"), (-60.0, "half")])
def test_layered_templates_fit(synthetic, yaw, template, with_mask):
    s = synthetic(0, yaw)
    mask = s.silhouette if with_mask else None
    shape = fit_shape(s.picture, s.joints, s.fit, s.start_pose, mask=mask)
    assert shape.template == template
    assert shape.layer_names == ("front_arm", "body", "back_leg", "back_arm")
    assert shape.foremost == ("l" if yaw > 0 else "r")
    check_shape(shape)
    # Measured: 0.964-0.974, the layers' union against the true silhouette.
    assert iou(coverage(shape), s.silhouette) >= 0.95


def test_start_shape_puts_the_joints_on_the_projected_pose(synthetic):
    s = synthetic(1)
    shape = fit_shape(s.picture, s.joints, s.fit, s.start_pose, mask=s.silhouette)
    proj = s.fit.project(s.start_pose)
    np.testing.assert_allclose(shape.start_vertices[shape.joint_vertex], proj, atol=1e-6)
    again = start_shape(
        shape.rest_vertices,
        shape.triangles,
        shape.joint_vertex,
        shape.bone_vertex,
        shape.bone_vertex_bone,
        shape.bone_vertex_t,
        s.fit.P,
        s.start_pose,
    )
    np.testing.assert_allclose(again, shape.start_vertices)
    assert shape.start_flipped == flipped_triangles(again, shape.triangles).size == 0


def test_missing_joints_come_from_the_reprojection(synthetic):
    s = synthetic(2)
    joints = s.joints.with_joint("l_wrist", None).with_joint("r_ankle", None)
    shape = fit_shape(s.picture, joints, s.fit, s.start_pose, mask=s.silhouette)
    for name in ("l_wrist", "r_ankle"):
        np.testing.assert_allclose(shape.joints[INDEX[name]], s.fit.reprojected[name])
    check_shape(shape)


def test_alpha_is_the_silhouette_when_not_opaque(synthetic):
    s = synthetic(0)
    pic = s.picture.copy()
    pic[..., 3] = np.where(s.silhouette, 255, 0)
    shape = fit_shape(pic, s.joints, s.fit, s.start_pose)
    assert shape.silhouette_source == "alpha"
    assert iou(coverage(shape), s.silhouette) >= 0.95


def test_bad_input(synthetic):
    s = synthetic(0)
    h, w = s.silhouette.shape
    with pytest.raises(ImageError, match="mask is empty: no pixel is foreground"):
        fit_shape(s.picture, s.joints, s.fit, s.start_pose, mask=np.zeros((h, w)))
    with pytest.raises(ImageError, match=rf"mask is {w - 1}x{h} but the picture is {w}x{h}"):
        fit_shape(s.picture, s.joints, s.fit, s.start_pose, mask=s.silhouette[:, :-1])
    far = np.zeros_like(s.silhouette)
    far[:60, :60] = True
    with pytest.raises(InputError, match="the joints are far from the silhouette: only 0%"):
        fit_shape(s.picture, s.joints, s.fit, s.start_pose, mask=far)
    with pytest.raises(InputError, match="template must be one of"):
        fit_shape(s.picture, s.joints, s.fit, s.start_pose, template="back")
    with pytest.raises(InputError, match=r"picture must be an \(H, W, 3\|4\) uint8 array"):
        fit_shape(s.picture.astype(float), s.joints, s.fit, s.start_pose)
    with pytest.raises(InputError, match=r"start_pose must be a finite \(16, 3\) array"):
        fit_shape(s.picture, s.joints, s.fit, s.start_pose[:-1])


CHARACTERS = data.characters()


@pytest.mark.parametrize("name", CHARACTERS)
def test_bundled_characters(bundled, name):
    pic, joints, fit, pose, mask = bundled(name)
    shape = fit_shape(pic, joints, fit, pose, mask=mask)
    assert shape.silhouette_source == ("mask" if mask is not None else "grabcut")
    check_shape(shape)
    assert iou(coverage(shape), shape.silhouette > 0.5) >= 0.8


@pytest.mark.parametrize("template", ["half", "side"])
@pytest.mark.parametrize("name", ["ad_char1", "photo_skier_coco785"])
def test_bundled_characters_layered(bundled, name, template):
    pic, joints, fit, pose, mask = bundled(name)
    shape = fit_shape(pic, joints, fit, pose, mask=mask, template=template)
    assert shape.n_layers == 4
    check_shape(shape)
