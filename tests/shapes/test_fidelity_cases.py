"""Preparation on the fidelity benchmark's hard pictures (paper §6).

The benchmark (:mod:`charanim.fidelity`) found five pictures the shape fit refused or broke
on: the walk from the side with 2.5 % joint noise (the snapped mesh folded: an internal mesh
error), the dab from the side (both arms raised: the back arm's triangulation ran away),
the dance from the front (a hand in front of the crotch: forearm over thigh in the one
layer) and from the side (the raised near thigh passes over the pelvis), the walk from the
side through a 45° lens (the back forearm passes over the back shoulder). Each is built
here with the benchmark's generator and must now give a clean T'.
"""

from __future__ import annotations

import numpy as np
import pytest

from charanim.camera import fit_camera
from charanim.data import motion_path
from charanim.errors import GeometryError
from charanim.fidelity.runner import Case, load_clip, noisy_joints
from charanim.fidelity.scene import View, make_scene
from charanim.joints import Joints2D
from charanim.prepare import complete_joints
from charanim.shapes import build_template, fit_shape, fit_template, flipped_triangles, snap_shape
from charanim.shapes.fit import measure_widths
from charanim.shapes.silhouette import rasterize_triangles
from charanim.shapes.templates import (
    _layer_crossings,
    layer_bones,
    part_radii,
    spread_limbs,
    uncross_bones,
)
from charanim.skeleton import BONES, INDEX, JOINTS


def _case(clip: str, **kw) -> Case:
    noise = kw.pop("noise", 0.0)
    return Case(str(motion_path(clip)), View(**kw), noise=noise, seed=1 if noise else 0)


#: id -> (case, template). Measured when written (T' coverage IoU with the mask, largest
#: joint nudge): walk+noise 0.910, l_hip 2.6 px; dab 0.895, none; dance front 0.894, none;
#: dance side 0.960, pelvis 2.0 px; walk 45° 0.919, r_shoulder 3.1 px (figures ~300 px).
CASES = {
    "walk_side_noise": (_case("walk_cmu131_01", yaw_deg=90.0, noise=0.025), "side"),
    "dab_side": (_case("dab_fair", yaw_deg=90.0), "side"),
    "dance_front": (_case("dance_rokoko_jesse", yaw_deg=0.0), "front"),
    "dance_side": (_case("dance_rokoko_jesse", yaw_deg=90.0), "side"),
    "walk_side_fov45": (_case("walk_cmu131_01", yaw_deg=90.0, fov_deg=45.0), "side"),
}
IOU_FLOOR = 0.85
#: A nudged joint stays within 1.5 % of the figure height of the user's (measured < 1 %).
MAX_NUDGE = 0.015


def _scene(case: Case):
    motion = load_clip(case.clip)
    scene = make_scene(motion, case.frames(motion), case.view, in_place=case.in_place)
    joints, _ = noisy_joints(scene, case.noise, case.seed)
    return motion, scene, joints


def _fit(case: Case):
    """The case's scene, its joints and the shape ``fit_shape`` makes of them (the camera
    fitted as ``charanim prepare`` fits it)."""
    motion, scene, joints = _scene(case)
    w, h = case.view.size
    placed = Joints2D(
        w, h, {n: (float(x), float(y)) for n, (x, y) in zip(JOINTS, joints, strict=True)}
    )
    fit = fit_camera(placed, motion, (w, h))
    pose = np.asarray(motion.positions[fit.start_frame], dtype=np.float64)
    full = complete_joints(placed, fit.reprojected)
    return scene, joints, fit_shape(scene.picture, full, fit, pose, mask=scene.mask)


@pytest.fixture(scope="module", params=list(CASES), ids=list(CASES))
def fitted(request):
    case, template = CASES[request.param]
    scene, joints, shape = _fit(case)
    return template, scene, joints, shape


def test_the_hard_pictures_give_a_clean_aligned_shape(fitted):
    template, scene, _, shape = fitted
    assert shape.template == template
    assert flipped_triangles(shape.rest_vertices, shape.triangles).size == 0
    np.testing.assert_allclose(shape.rest_vertices[shape.joint_vertex], shape.joints)
    cover = rasterize_triangles(shape.rest_vertices, shape.triangles, scene.mask.shape)
    iou = (cover & scene.mask).sum() / (cover | scene.mask).sum()
    assert iou > IOU_FLOOR


def test_joints_are_nudged_only_a_little(fitted):
    _, scene, joints, shape = fitted
    moved = np.linalg.norm(shape.joints - joints, axis=1)
    assert moved.max() <= MAX_NUDGE * np.ptp(scene.joints[:, 1])
    # The side views' crossings were all beside a joint: none is left. (The dance's
    # forearm over the thigh in the front view is a crossing mid-bone, left to the
    # spread template.)
    if shape.template == "side":
        assert _layer_crossings(shape.joints, layer_bones("side", shape.foremost)) == []


def test_a_thigh_over_the_pelvis_is_uncrossed_by_moving_one_joint():
    _, _, joints = _scene(CASES["dance_side"][0])
    layers = layer_bones("side", "l")
    before = _layer_crossings(joints, layers)
    assert (BONES.index(("pelvis", "spine")), BONES.index(("l_hip", "l_knee"))) in before
    radii = part_radii(joints)
    r_min = min(radii["forearm"], radii["upper_arm"], radii["shin"], radii["thigh"])
    after = uncross_bones(joints, layers, r_min)
    assert _layer_crossings(after, layers) == []
    moved = np.flatnonzero(np.linalg.norm(after - joints, axis=1) > 0)
    assert len(moved) == 1
    assert np.linalg.norm(after - joints, axis=1).max() <= r_min


def test_a_crossing_far_from_the_joints_is_left_alone():
    # A front figure, left knee raised to the side, whose left forearm comes down across
    # the middle of that thigh (the dance's hand before the crotch), clear of the trunk.
    sk = np.zeros((len(JOINTS), 2))
    pos = {
        "pelvis": (100, 200), "spine": (100, 150), "neck": (100, 100), "head": (100, 70),
        "l_shoulder": (130, 100), "l_elbow": (170, 150), "l_wrist": (160, 220),
        "r_shoulder": (70, 100), "r_elbow": (60, 150), "r_wrist": (55, 195),
        "l_hip": (115, 200), "l_knee": (190, 208), "l_ankle": (195, 275),
        "r_hip": (85, 200), "r_knee": (80, 260), "r_ankle": (78, 320),
    }  # fmt: skip
    for name, p in pos.items():
        sk[INDEX[name]] = p
    layers = layer_bones("front")
    assert _layer_crossings(sk, layers)
    np.testing.assert_array_equal(uncross_bones(sk, layers, 8.0), sk)
    # The spread rest skeleton of the front template takes that arm off the legs.
    assert _layer_crossings(spread_limbs(sk), layers) == []


def test_a_fit_that_folds_is_refused_with_a_clear_error():
    # The template on the exact joints, fitted to the noisy ones (the thigh pushed over the
    # pelvis): D folds and no snapping unfolds it. This used to reach LayeredMesh and fail
    # with "triangles[329] ... non-positive signed area".
    _, scene, joints = _scene(CASES["walk_side_noise"][0])
    sil = scene.mask.astype(np.float32)
    tmpl = build_template("side", scene.joints, widths=measure_widths(sil, joints))
    d = fit_template(tmpl, joints)
    assert flipped_triangles(d, tmpl.mesh.triangles).size
    with pytest.raises(GeometryError, match=r"template 'side': fitted to the joints, \d+ tri"):
        snap_shape(tmpl, d, joints, sil)


class _Camera:
    """What :func:`~charanim.shapes.fit.toe_offsets` uses of a camera fit: ``project``."""

    def __init__(self, P):
        self.P = P

    def project(self, X):
        from charanim.camera import project

        return project(self.P, X)


def test_toes_point_where_the_figure_faces():
    from shape_pictures import camera_matrix

    from charanim.shapes.fit import TOE_REACH, toe_offsets

    # A figure facing +Z, its left at +X and up +Y (as CMU's clips stand): the toes are
    # TOE_REACH of the leg (0.45 + 0.45) in front of the ankles, whichever way it is seen.
    pose = np.zeros((len(JOINTS), 3))
    for side, x in (("l", 0.1), ("r", -0.1)):
        pose[INDEX[f"{side}_hip"]] = (x, 0.95, 0.0)
        pose[INDEX[f"{side}_knee"]] = (x, 0.5, 0.0)
        pose[INDEX[f"{side}_ankle"]] = (x, 0.05, 0.0)
    pose[INDEX["pelvis"]] = (0.0, 0.95, 0.0)
    pose[INDEX["neck"]] = (0.0, 1.5, 0.0)
    for yaw in (0.0, 45.0, 90.0, 180.0):
        cam = _Camera(camera_matrix(yaw)[3])
        toes = toe_offsets(cam, pose)
        for side in ("l", "r"):
            ankle = pose[INDEX[f"{side}_ankle"]]
            toe = ankle + np.array([0.0, 0.0, TOE_REACH * 0.9])
            want = cam.project(toe) - cam.project(ankle)
            np.testing.assert_allclose(toes[f"{side}_ankle"], want, atol=1e-9)
    # Seen from its left side (the camera on +X, looking towards -X, +Z on the picture's
    # left) the toes point left and stay level.
    side = toe_offsets(_Camera(camera_matrix(90.0)[3]), pose)["l_ankle"]
    assert side[0] < -20 and abs(side[1]) < 0.2 * abs(side[0])


#: Feet seen from the side point forward, away from the shin's line: the template's outline
#: takes them in (``toes`` of build_template). Measured when written, the share of the start
#: frame's true silhouette that is feet and not covered by T' (and T''s IoU with the mask):
#: the wave from the side 1.2 % (0.949), without the toes 9.5 % (0.872); the walk at 45°
#: 0.6 % (0.946), without 4.7 % (0.908).
FEET_CASES = {
    "wave_side": _case("wave_hello_fair", yaw_deg=90.0),
    "walk_45": _case("walk_cmu131_01", yaw_deg=45.0),
}
FEET_MISSED = 0.025


@pytest.mark.parametrize("name", list(FEET_CASES))
def test_feet_seen_from_the_side_are_in_the_shape(name):
    from charanim.fidelity.metrics import missed_by_group

    scene, _, shape = _fit(FEET_CASES[name])
    assert shape.template != "front"
    cover = rasterize_triangles(shape.rest_vertices, shape.triangles, scene.mask.shape)
    missed = missed_by_group(cover[None], scene.labels[:1], scene.part_names)
    assert missed["feet"][0] < FEET_MISSED, missed["feet"]


def test_toes_the_silhouette_lacks_are_left_out():
    from charanim.shapes.fit import supported_toes

    joints = np.zeros((len(JOINTS), 2))
    joints[INDEX["l_ankle"]] = (50.0, 50.0)
    joints[INDEX["r_ankle"]] = (50.0, 80.0)
    sil = np.zeros((100, 100), np.float32)
    sil[45:55, 40:90] = 1.0  # a foot in front (+x) of the left ankle only
    toes = {"l_ankle": np.array([30.0, 0.0]), "r_ankle": np.array([30.0, 0.0])}
    kept = supported_toes(toes, joints, sil)
    assert list(kept) == ["l_ankle"]
    np.testing.assert_array_equal(kept["l_ankle"], toes["l_ankle"])
    assert supported_toes({"l_ankle": np.array([-30.0, 0.0])}, joints, sil) == {}
