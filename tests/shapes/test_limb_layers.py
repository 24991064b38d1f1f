"""The layered front template (issue 18): limbs over the body get layers of their own, the
body's texture under them is completed, and the layers are drawn in their 3D depth order."""

from __future__ import annotations

import numpy as np
import pytest
from shape_pictures import POSE, POSE_ARMS_DOWN, make_synthetic

from charanim.errors import GeometryError, InputError
from charanim.shapes import fit_shape, flipped_triangles
from charanim.shapes.limbs import front_layers, limb_behind_margin, limb_overlaps
from charanim.shapes.templates import BONE_INDEX, FRONT_LIMBS, layer_bones, part_radii
from charanim.skeleton import BONES, INDEX, JOINTS

#: Arms folded in front of the trunk: each forearm crosses the other and the trunk.
POSE_CROSSED = {
    **POSE,
    "l_elbow": (0.24, 1.2, 0.12),
    "l_wrist": (-0.12, 1.18, 0.2),
    "r_elbow": (-0.24, 1.2, 0.12),
    "r_wrist": (0.12, 1.16, 0.22),
}
#: Hands on the hips.
POSE_HIPS = {
    **POSE,
    "l_elbow": (0.34, 1.2, -0.02),
    "l_wrist": (0.13, 1.0, 0.05),
    "r_elbow": (-0.34, 1.2, -0.02),
    "r_wrist": (-0.13, 1.0, 0.05),
}


def test_layer_bones_of_the_layered_front_template():
    layers = layer_bones("front", "l", ("r_arm", "l_arm", "body", "l_leg"))
    assert [n for n, _ in layers] == ["r_arm", "l_arm", "body", "l_leg"]
    bones = sorted(b for _, bs in layers for b in bs)
    assert bones == list(range(len(BONES)))  # every bone in exactly one layer
    by_name = dict(layers)
    for limb in ("r_arm", "l_arm", "l_leg"):
        assert by_name[limb] == [BONE_INDEX[b] for b in FRONT_LIMBS[limb]]
    # The limbs' roots (shoulder, hip) stay on the body's bones, where they are stitched.
    body = {j for b in by_name["body"] for j in BONES[b]}
    assert {"r_shoulder", "l_shoulder", "l_hip", "r_hip"} <= body
    assert layer_bones("front", "l", ("body",)) == layer_bones("front", "l")


@pytest.mark.parametrize(
    "layers",
    [("l_arm",), ("body", "body"), ("body", "l_arm", "l_arm"), ("body", "tail")],
)
def test_layer_bones_refuses_bad_layers(layers):
    with pytest.raises(InputError, match="layers must name 'body' once"):
        layer_bones("front", "l", layers)
    with pytest.raises(InputError, match="'front' template only"):
        layer_bones("half", "l", ("l_arm", "body"))


def _joints(pose):
    s = make_synthetic(0, pose=pose, noise_px=0.0)
    return s, s.true_joints, part_radii(s.true_joints)


@pytest.mark.parametrize(
    ("pose", "arms"),
    [(POSE, False), (POSE_ARMS_DOWN, True), (POSE_CROSSED, True), (POSE_HIPS, True)],
)
def test_limbs_over_the_body_get_layers(pose, arms):
    s, j, radii = _joints(pose)
    hits = limb_overlaps(j, radii, s.silhouette)
    assert hits["l_arm"] is arms and hits["r_arm"] is arms
    assert not hits["l_leg"] and not hits["r_leg"]  # legs apart
    layers = front_layers(j, radii, silhouette=s.silhouette)
    assert layers == (("l_arm", "r_arm", "body") if arms else ("body",))
    assert front_layers(j, radii, mode="none") == ("body",)
    assert set(front_layers(j, radii, mode="all")) == {"body", *FRONT_LIMBS}
    with pytest.raises(InputError, match="limb_layers must be one of"):
        front_layers(j, radii, mode="some")


def test_legs_over_each_other_get_layers():
    crossed = {**POSE, "l_knee": (-0.02, 0.52, 0.08), "l_ankle": (-0.16, 0.08, 0.1)}
    _, j, radii = _joints(crossed)
    hits = limb_overlaps(j, radii)
    assert hits["l_leg"] and hits["r_leg"]


def test_picture_order_from_the_start_pose_depth():
    _, j, radii = _joints(POSE_CROSSED)
    depth = np.zeros(len(JOINTS))
    # Limbs nearest first; all in front of the body, even one the start pose has behind it
    # (in the picture the arm over the trunk is what is seen).
    depth[[INDEX[n] for n in ("l_shoulder", "l_elbow", "l_wrist")]] = 0.3
    depth[[INDEX[n] for n in ("r_shoulder", "r_elbow", "r_wrist")]] = -0.2
    assert front_layers(j, radii, depth=depth) == ("r_arm", "l_arm", "body")
    depth[[INDEX[n] for n in ("l_shoulder", "l_elbow", "l_wrist")]] = -0.3
    assert front_layers(j, radii, depth=depth) == ("l_arm", "r_arm", "body")
    with pytest.raises(InputError, match="depth"):
        front_layers(j, radii, depth=np.zeros(3))


@pytest.mark.parametrize("pose", [POSE_CROSSED, POSE_HIPS])
def test_arms_across_the_trunk_fit_without_folding(pose):
    s = make_synthetic(0, pose=pose)
    shape = fit_shape(s.picture, s.joints, s.fit, s.start_pose, mask=s.silhouette)
    assert shape.layer_names[-1] == "body" and {"l_arm", "r_arm"} <= set(shape.layer_names)
    assert flipped_triangles(shape.rest_vertices, shape.triangles).size == 0
    assert shape.start_flipped == 0
    # Each arm's layer holds exactly its bones' handles, stitched to the body.
    for limb, body, shared in shape.stitch:
        assert shape.layer_names[body] == "body"
        assert shape.layer_names[limb] in ("l_arm", "r_arm")
        assert len(shared) >= 3


def test_crossed_arms_are_refused_by_one_layer():
    s = make_synthetic(0, pose=POSE_CROSSED)
    with pytest.raises(GeometryError, match="fold over"):
        fit_shape(s.picture, s.joints, s.fit, s.start_pose, mask=s.silhouette, limb_layers="none")
    with pytest.raises(InputError, match="limb_layers"):
        fit_shape(s.picture, s.joints, s.fit, s.start_pose, limb_layers="arms")


def test_limb_behind_margin_is_the_trunk_half_width():
    s = make_synthetic(0)
    # POSE: head to ankle about 1.73 m, so about 0.13 m.
    assert limb_behind_margin(s.start_pose) == pytest.approx(0.13, abs=0.01)
    with pytest.raises(InputError):
        limb_behind_margin(np.zeros((3, 3)))


@pytest.mark.parametrize("name", ["ad_char1", "ad_char2"])
def test_arms_held_out_beside_the_trunk_get_no_layer(name, monkeypatch):
    """The bundled drawings hold their arms out to the sides, paper in the armpits: no limb
    overlaps (a layer would replace the drawn trunk under the shoulder by a completion). On
    ad_char1 the generous capsules of the upper arms graze the trunk's by 0.13 and 0.08 of
    the arm's radius; on ad_char2 the way from the arm to the trunk runs inside the arm."""
    from charanim import data
    from charanim.image import read_image
    from charanim.joints import read_joints
    from charanim.shapes import limbs
    from charanim.shapes.measure import measure_widths

    joints = read_joints(data.character_joints(name))
    j = np.asarray(joints.to_array(JOINTS), dtype=np.float64)
    mask = read_image(data.character_dir(name) / "mask.png")
    sil = (np.asarray(mask)[..., 0] > 127).astype(np.float32)
    radii = part_radii(j, measure_widths(sil, j))
    assert not any(limb_overlaps(j, radii, sil).values())
    assert front_layers(j, radii, silhouette=sil) == ("body",)
    # The oracle can fail: counting capsules that merely touch (the former criterion), or
    # looking along the arm for the gap, gave both arms a layer.
    with monkeypatch.context() as m:
        m.setattr(limbs, "PENETRATION", 0.0)
        m.setattr(limbs, "ACROSS_COS", 1.0)
        hits = limb_overlaps(j, radii, sil)
    assert hits["l_arm"] and hits["r_arm"]
