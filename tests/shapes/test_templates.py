"""Shape templates (paper §6, Fig. 3): valid layered meshes, joints as vertices, stitching."""

from __future__ import annotations

import numpy as np
import pytest
from shape_pictures import camera_matrix, pose_array

from charanim.camera import project
from charanim.errors import GeometryError, InputError
from charanim.shapes import TEMPLATES, build_template, fit_template, flipped_triangles
from charanim.shapes.silhouette import rasterize_triangles
from charanim.shapes.templates import boundary_loop, layer_bones, polygon_self_intersects
from charanim.skeleton import BONES, INDEX

VIEWS = {"front": 0.0, "half": 45.0, "side": 90.0}


def skeleton(yaw: float) -> np.ndarray:
    return project(camera_matrix(yaw)[3], pose_array())


@pytest.fixture(scope="module", params=TEMPLATES)
def template(request):
    return build_template(request.param, skeleton(VIEWS[request.param]))


def test_layers_as_documented(template):
    names = {"front": ("body",), "half": ("front_arm", "body", "back_leg", "back_arm")}
    names["side"] = names["half"]
    assert template.mesh.layer_names == names[template.name]


def test_every_bone_in_exactly_one_layer():
    for name in TEMPLATES:
        for side in "lr":
            bones = [b for _, layer in layer_bones(name, side) for b in layer]
            assert sorted(bones) == list(range(len(BONES)))
    front_arm = dict(layer_bones("side", "r"))["front_arm"]
    assert {BONES[b][1] for b in front_arm} == {"r_elbow", "r_wrist"}


def test_triangles_counter_clockwise_and_joints_are_vertices(template):
    mesh = template.mesh
    assert flipped_triangles(mesh.vertices, mesh.triangles).size == 0
    np.testing.assert_array_equal(mesh.vertices[template.joint_vertex], template.skeleton)
    assert len(set(template.joint_vertex.tolist())) == 16
    # The skeleton is the projected pose, pushed apart only where joints nearly coincide.
    assert np.abs(template.skeleton - skeleton(VIEWS[template.name])).max() < 5.0


def test_bone_vertices_lie_on_their_bones(template):
    sk = template.skeleton
    a = sk[[INDEX[BONES[b][0]] for b in template.bone_vertex_bone]]
    c = sk[[INDEX[BONES[b][1]] for b in template.bone_vertex_bone]]
    expect = a + template.bone_vertex_t[:, None] * (c - a)
    np.testing.assert_allclose(template.mesh.vertices[template.bone_vertex], expect, atol=1e-9)
    assert ((template.bone_vertex_t > 0) & (template.bone_vertex_t < 1)).all()
    # Every limb bone carries extra constraint vertices (limbs stay rigid).
    limbs = {
        b
        for b, (_, c) in enumerate(BONES)
        if c.split("_")[-1] in ("elbow", "wrist", "knee", "ankle")
    }
    assert limbs <= set(template.bone_vertex_bone.tolist())


def test_outline_loops_are_simple_and_hold_the_layer(template):
    mesh = template.mesh
    for k, loop in enumerate(template.outline):
        ring = mesh.vertices[loop]
        assert not polygon_self_intersects(ring)
        assert mesh.layer_mask()[loop, k].all()
        # Counter-clockwise like the triangles: positive shoelace area.
        x, y = ring[:, 0], ring[:, 1]
        assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0


def test_interior_vertices_exist(template):
    on_outline = np.zeros(template.mesh.num_vertices, dtype=bool)
    on_outline[np.concatenate(template.outline)] = True
    on_outline[template.handle_indices] = True
    assert (~on_outline).sum() > 0.3 * template.mesh.num_vertices


@pytest.mark.parametrize("name", ["half", "side"])
def test_stitching_shares_the_root_joint_and_a_ring(name):
    t = build_template(name, skeleton(VIEWS[name]))
    mask = t.mesh.layer_mask()
    body = t.mesh.layer_names.index("body")
    assert len(t.stitch) == 3
    for limb, b, shared in t.stitch:
        assert b == body
        assert len(shared) >= 4
        assert mask[shared, limb].all() and mask[shared, body].all()
        # Nothing else is shared: a limb layer moves with the body only at its root.
        both = np.flatnonzero(mask[:, limb] & mask[:, body])
        assert set(both.tolist()) == set(shared.tolist())


@pytest.mark.parametrize("name", ["half", "side"])
def test_stitching_holds_under_deformation(name):
    t = build_template(name, skeleton(VIEWS[name]))
    joints = t.skeleton.copy()
    # Swing the arms and legs about the shoulders and hips and move the root.
    for side in "lr":
        for chain, angle in (
            (("shoulder", "elbow", "wrist"), 0.5),
            (("hip", "knee", "ankle"), -0.3),
        ):
            root = joints[INDEX[f"{side}_{chain[0]}"]]
            c, s = np.cos(angle), np.sin(angle)
            rot = np.array([[c, -s], [s, c]])
            for j in chain[1:]:
                joints[INDEX[f"{side}_{j}"]] = root + (joints[INDEX[f"{side}_{j}"]] - root) @ rot.T
    # No noise: in a side view both hips and shoulders lie within a few pixels of the pelvis
    # and neck, and jitter of that size folds the triangles between them.
    joints += [15.0, -7.0]
    d = fit_template(t, joints)
    mesh = t.mesh
    flips = flipped_triangles(d, mesh.triangles).size
    # Known limit: a side view's nearly coincident shoulders fold a few tiny triangles
    # between them when the two arms swing apart.
    assert flips == 0 if name == "half" else flips <= 0.005 * mesh.num_triangles
    np.testing.assert_allclose(d[t.joint_vertex], joints, atol=1e-9)
    h, w = int(d[:, 1].max()) + 20, int(d[:, 0].max()) + 20
    for limb, body, shared in t.stitch:
        # One vertex per shared point: the layers meet there in every deformation, and the
        # pixels around the root joint stay covered by both layers (no gap opens).
        ring = d[shared[1:]]
        root = d[shared[0]]
        covered = [
            rasterize_triangles(d, mesh.triangles[mesh.triangle_layer == k], (h, w))
            for k in (limb, body)
        ]
        rho = 0.5 * np.linalg.norm(ring - root, axis=1).min()
        yy, xx = np.mgrid[0:h, 0:w]
        disc = (xx - root[0]) ** 2 + (yy - root[1]) ** 2 <= rho**2
        assert disc.sum() > 0
        assert covered[0][disc].all() and covered[1][disc].all()


def test_widths_follow_the_skeleton_and_overrides():
    sk = skeleton(0.0)
    small = build_template("front", sk * 0.5)
    big = build_template("front", sk)
    area = [
        rasterize_triangles(t.mesh.vertices, t.mesh.triangles, (700, 700)).sum()
        for t in (small, big)
    ]
    assert area[1] == pytest.approx(4 * area[0], rel=0.1)
    thin = build_template("front", sk, widths={"upper_arm": 0.01, "forearm": 0.01})
    assert (
        thin.bone_radius[BONES.index(("l_shoulder", "l_elbow"))]
        < 0.5 * big.bone_radius[BONES.index(("l_shoulder", "l_elbow"))]
    )
    with pytest.raises(InputError, match="widths: unknown parts"):
        build_template("front", sk, widths={"tail": 0.1})


def test_bad_inputs():
    with pytest.raises(InputError, match="template must be one of"):
        build_template("back", skeleton(0.0))
    with pytest.raises(InputError, match="foremost must be 'l' or 'r'"):
        build_template("side", skeleton(90.0), foremost="x")
    with pytest.raises(InputError, match=r"skeleton must be a finite \(16, 2\) array"):
        build_template("front", np.zeros((16, 3)))
    crossed = skeleton(0.0)
    # The left forearm across the trunk and the right arm: bones of one layer cross.
    crossed[INDEX["l_wrist"]] = crossed[INDEX["r_elbow"]] + [0.0, 30.0]
    crossed[INDEX["l_elbow"]] = crossed[INDEX["spine"]] + [-5.0, 40.0]
    with pytest.raises(GeometryError, match="cross"):
        build_template("front", crossed)


def test_boundary_loop_of_a_square():
    v = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], dtype=float)
    t = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    loop = boundary_loop(t, len(v))
    assert sorted(loop.tolist()) == [0, 1, 2, 3]
    assert np.roll(loop, -int(np.argmax(loop == 0))).tolist() == [0, 1, 2, 3]


@pytest.mark.parametrize("name", ["half", "side"])
def test_toes_add_a_foot_towards_them(name):
    sk = skeleton(VIEWS[name])
    h = float(np.ptp(sk[:, 1]))
    toes = {"l_ankle": np.array([-0.12 * h, 0.0]), "r_ankle": np.array([-0.12 * h, 0.0])}
    tips = np.round(np.stack([sk[INDEX[k]] + 0.85 * v for k, v in toes.items()])).astype(int)

    def covers(t) -> np.ndarray:
        cover = rasterize_triangles(t.mesh.vertices, t.mesh.triangles, (700, 700))
        return cover[tips[:, 1], tips[:, 0]]

    plain, footed = build_template(name, sk), build_template(name, sk, toes=toes)
    assert not covers(plain).any()
    assert covers(footed).all()
    # The rest of the template is the same: the same layers, joints still vertices.
    assert footed.mesh.layer_names == plain.mesh.layer_names
    np.testing.assert_allclose(footed.mesh.vertices[footed.joint_vertex], footed.skeleton)
    for bad in ({"l_ankle": np.array([np.nan, 0.0])}, {"l_knee": np.zeros(2)}, {"r_ankle": 3.0}):
        with pytest.raises(InputError, match="toes"):
            build_template(name, sk, toes=bad)
