"""The ground-truth generator against independent oracles: closed-form silhouette areas, an
independently built look-at camera, and the body containing its own skeleton."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.camera.model import intrinsics, project, rotation
from charanim.data import motion_path
from charanim.errors import InputError
from charanim.fidelity.body import Body, Capsule, Ellipsoid, body_from_pose
from charanim.fidelity.raycast import cast, cast_image, pixel_rays, silhouette
from charanim.fidelity.scene import View, make_scene, pose_body
from charanim.motion import load_motion


@pytest.fixture(scope="module")
def jacks():
    return load_motion(motion_path("jumping_jacks_cmu14"))


def look_at(eye, target):
    """World-to-camera R (camera +z forward, +y down the picture), built from vectors."""
    fwd = np.asarray(target, float) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(fwd, right), fwd])


def axis_camera(distance, width=200, height=200, fov=20.0):
    """A camera at (0, 0, distance) looking down -Z at the origin: K, R, C."""
    return (
        intrinsics(width, height, 1.0, fov),
        rotation(0.0, 0.0, 0.0),
        np.array([0.0, 0.0, distance]),
    )


def test_a_sphere_on_the_axis_covers_its_closed_form_disc():
    # A sphere of radius r at distance D projects to a disc of radius delta r / sqrt(D^2 - r^2)
    # (the tangent cone's half-angle), centred on the principal point.
    r, D = 1.0, 10.0
    K, R, C = axis_camera(D, 241, 241)
    body = Body((Capsule("ball", np.zeros(3), np.zeros(3), r),), height=1.0)
    sil = silhouette(body, K, R, C, 241, 241)
    rho = K[0, 0] * r / np.sqrt(D**2 - r**2)
    assert rho > 50
    assert sil.sum() == pytest.approx(np.pi * rho**2, rel=0.005)
    ys, xs = np.nonzero(sil)
    assert xs.mean() == pytest.approx(120.0, abs=0.05)
    assert ys.mean() == pytest.approx(120.0, abs=0.05)


def test_the_ray_through_the_centre_meets_the_sphere_at_its_near_pole():
    K, R, C = axis_camera(10.0, 201, 201)
    body = Body((Ellipsoid("ball", np.zeros(3), np.eye(3), np.full(3, 1.5)),), height=1.0)
    hits = cast_image(body, K, R, C, 201, 201)
    centre = 100 * 201 + 100
    assert hits.t[centre] == pytest.approx(8.5, abs=1e-9)
    np.testing.assert_allclose(hits.normal[centre], [0.0, 0.0, 1.0], atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 0.7])
def test_a_capsule_across_the_view_far_away_has_the_orthographic_area(angle):
    # Nearly orthographic (D = 400 r): area = (2 r L + pi r^2) (delta / D)^2 to within 0.5 %,
    # whatever the capsule's turn in the picture plane.
    r, L, D = 1.0, 6.0, 400.0
    # An odd size puts the principal point on a pixel centre, so the edges fall between rows.
    K, R, C = axis_camera(D, 301, 301, fov=2.0)
    d = 0.5 * L * np.array([np.cos(angle), np.sin(angle), 0.0])
    body = Body((Capsule("limb", -d, d, r),), height=1.0)
    s = K[0, 0] / D
    area = (2 * r * L + np.pi * r**2) * s**2
    assert area > 4000
    assert silhouette(body, K, R, C, 301, 301).sum() == pytest.approx(area, rel=0.005)


def test_an_ellipsoid_seen_along_an_axis_far_away_has_area_pi_a_b():
    K, R, C = axis_camera(400.0, 301, 301, fov=2.0)
    turn = rotation(0.0, 0.0, 0.4)  # a roll about the viewing axis: still seen along one axis
    body = Body((Ellipsoid("egg", np.zeros(3), turn, np.array([3.0, 1.6, 2.0])),), height=1.0)
    s = K[0, 0] / 400.0
    assert silhouette(body, K, R, C, 301, 301).sum() == pytest.approx(
        np.pi * 3.0 * 1.6 * s**2, rel=0.005
    )


def test_the_screen_box_loses_no_pixel(jacks):
    view = View(yaw_deg=30.0, fov_deg=45.0, size=(160, 200))
    scene = make_scene(jacks, [10, 40], view, in_place=False)
    c = scene.camera
    for k, f in enumerate(scene.frames):
        full = cast(pose_body(jacks, int(f)), c.C, pixel_rays(c.K, c.R, 160, 200))
        np.testing.assert_array_equal(np.isfinite(full.t).reshape(200, 160), scene.silhouettes[k])


@pytest.mark.parametrize("yaw", [0.0, 45.0, 90.0, 180.0])
def test_the_joints_are_the_clip_projected_by_an_independent_look_at_camera(jacks, yaw):
    view = View(yaw_deg=yaw, pitch_deg=15.0, fov_deg=30.0, size=(200, 240))
    scene = make_scene(jacks, [20, 30], view)
    pose = jacks.positions[20]
    cam = scene.camera
    centre = 0.5 * (pose.min(0) + pose.max(0))
    R = look_at(cam.C, centre)
    np.testing.assert_allclose(R, cam.R, atol=1e-12)
    delta = 200 / (2 * np.tan(np.radians(30.0) / 2))
    K = np.array([[delta, 0, 99.5], [0, delta, 119.5], [0, 0, 1]])
    P = K @ np.hstack([R, -(R @ cam.C)[:, None]])
    np.testing.assert_allclose(scene.joints, project(P, pose), atol=1e-9)
    # The figure fills 70 % of the height, seen from the asked side: at yaw 0 the
    # character's left hip is on the picture's right, at 180 on its left.
    lx, rx = scene.joints[10, 0], scene.joints[13, 0]
    if yaw == 0.0:
        assert lx > rx
    if yaw == 180.0:
        assert lx < rx
    # Every joint lies inside the body, so it projects onto the silhouette.
    px = np.round(scene.joints).astype(int)
    assert scene.mask[px[:, 1], px[:, 0]].all()


def test_the_picture_is_shaded_and_textured_inside_the_mask_only(jacks):
    scene = make_scene(jacks, [20, 25], View(size=(160, 200)))
    again = make_scene(jacks, [20, 25], View(size=(160, 200), yaw_deg=90.0))
    out = ~scene.mask & ~again.mask
    np.testing.assert_array_equal(scene.picture[out], again.picture[out])  # the background
    inside = scene.picture[scene.mask].astype(float)
    assert inside.std(axis=0).min() > 15  # shading, colours and texture, not a flat fill
    np.testing.assert_array_equal(scene.silhouettes[0], scene.mask)
    assert 0.05 < scene.mask.mean() < 0.4


def test_in_place_pins_the_pelvis_horizontally(jacks):
    view = View(size=(160, 200))
    pinned = make_scene(jacks, [0, 60, 120], view)
    free = make_scene(jacks, [0, 60, 120], view, in_place=False)
    pelvis = pinned.poses[:, 0]
    np.testing.assert_allclose(pelvis[:, [0, 2]], np.repeat(pelvis[:1, [0, 2]], 3, axis=0))
    np.testing.assert_allclose(pelvis[:, 1], free.poses[:, 0, 1])
    np.testing.assert_allclose(free.poses, jacks.positions[[0, 60, 120]])
    d = free.poses[:, :1] - pinned.poses[:, :1]
    np.testing.assert_allclose(free.poses - pinned.poses, np.broadcast_to(d, free.poses.shape))


def test_every_part_is_a_separate_primitive(jacks):
    body = body_from_pose(jacks.positions[0], jacks.height(), {})
    names = set(body.names)
    assert {"head", "chest", "abdomen", "l_forearm", "r_thigh", "l_hand"} <= names
    assert "l_foot" not in names  # no toes given, no feet


def test_bad_input_is_refused(jacks):
    with pytest.raises(InputError, match=r"pose must be a finite \(16, 3\) array"):
        body_from_pose(np.zeros((15, 3)), 1.0)
    with pytest.raises(InputError, match="figure height must be positive"):
        body_from_pose(jacks.positions[0], 0.0)
    with pytest.raises(InputError, match=r"frames must lie in 0\.\.124"):
        make_scene(jacks, [0, 125], View())
    with pytest.raises(InputError, match="view fov must be"):
        View(fov_deg=0.0)
    with pytest.raises(InputError, match="comes within a quarter of the truth camera"):
        make_scene(jacks, [0, 1], View(fill=1.5, fov_deg=150.0))


def test_keep_heading_truth_faces_one_way_and_turns_its_feet_along():
    """``keep_heading=True`` (the truth of ``animate --keep-heading``): the CMU walk, which
    turns 114°, keeps the start frame's facing (its smoothed heading, over the frames' own
    rate, within a few degrees of the start's); every frame is the clip's frame turned
    about its pelvis, toes included (distances to the pelvis kept, the pelvis itself not
    moved); the picture is the clip's start frame as it is."""
    from charanim.animate.clip import heading, keep_heading, moving_average
    from charanim.skeleton import INDEX

    walk = load_motion(motion_path("walk_cmu131_01"))
    frames = np.arange(200, 800, 24)
    view = View(size=(80, 100))
    plain = make_scene(walk, frames, view, in_place=False)
    facing = make_scene(walk, frames, view, in_place=False, keep_heading=True)
    np.testing.assert_array_equal(plain.picture, facing.picture)
    fps = walk.fps / 24

    def turn(poses):
        h = moving_average(np.unwrap(heading(poses)), round(fps))
        return np.degrees(np.ptp(h))

    assert turn(plain.poses) > 90 and turn(facing.poses) < 0.25 * turn(plain.poses)
    # ... as animate turns the clip's frames (at their own rate, facing the start frame).
    want = keep_heading(plain.poses, fps, facing=float(heading(plain.poses[:1])[0]))
    np.testing.assert_allclose(facing.poses, want, atol=1e-9)
    p = INDEX["pelvis"]
    np.testing.assert_allclose(facing.poses[:, p], plain.poses[:, p], atol=1e-9)
    for a, b in ((plain.poses, facing.poses),):
        np.testing.assert_allclose(
            np.linalg.norm(a - a[:, p : p + 1], axis=-1),
            np.linalg.norm(b - b[:, p : p + 1], axis=-1),
            atol=1e-9,
        )
    # The toes (the truth's feet end there) turned with the body: the same distance from
    # the pelvis, another place.
    from charanim.fidelity.scene import _facing

    turned = _facing(walk, frames)
    for toe in ("l_toe", "r_toe"):
        a, b = walk.extras[toe][frames], turned.extras[toe][frames]
        pa, pb = walk.positions[frames, p], turned.positions[frames, p]
        np.testing.assert_allclose(np.linalg.norm(a - pa, axis=-1), np.linalg.norm(b - pb, axis=-1))
        assert np.abs(a - b).max() > 1.0
    assert not np.array_equal(plain.labels[5], facing.labels[5])
