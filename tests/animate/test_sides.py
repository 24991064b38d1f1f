"""Keeping the picture's side where a clip turns the figure away from it
(:mod:`charanim.animate.sides`), against closed forms: the body turned on the spot before a
camera, the reflection's homography against projecting reflected points, the feet's turns
seen in the mirror against conjugated rotation matrices."""

from __future__ import annotations

import numpy as np
import pytest

from charanim.animate.feet import rotation_matrices
from charanim.animate.sides import HYSTERESIS_DEG, LEAST_START_DEG, plan_sides
from charanim.data import motion_path
from charanim.errors import InputError
from charanim.motion import load_motion
from charanim.skeleton import INDEX, MIRROR

# A camera 6 m in front of the origin, looking down -Z (world Y up), 800 px focal length.
C = np.array([0.3, 1.2, 6.0])
K = np.array([[800.0, 0.0, 200.0], [0.0, 800.0, 250.0], [0.0, 0.0, 1.0]])
R = np.diag([1.0, -1.0, -1.0])  # x right, y down, z forward = world -Z


def _project(X):
    h = (X - C) @ R.T @ K.T
    return h[..., :2] / h[..., 2:3]


@pytest.fixture(scope="module")
def standing():
    """A real standing pose (the walk's first frame), its pelvis at the origin."""
    m = load_motion(motion_path("walk_cmu131_01"))
    X = np.array(m.positions[0], dtype=np.float64)
    return X - X[INDEX["pelvis"]] * np.array([1.0, 0.0, 1.0])


def _turned(X, deg):
    """``X`` turned about the vertical through its pelvis (world Y)."""
    t = np.radians(deg)
    c, s = np.cos(t), np.sin(t)
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    p = X[INDEX["pelvis"]]
    return (X - p) @ rot.T + p


def _facing_deg(X):
    """The angle of the figure's left-to-right vector against the camera's across
    direction, as the module measures it (the oracle is written out separately)."""
    v = X[INDEX["l_hip"]] - X[INDEX["r_hip"]] + X[INDEX["l_shoulder"]] - X[INDEX["r_shoulder"]]
    d = X[INDEX["pelvis"]] - C
    across = np.array([-d[2], d[0]])
    along = np.array([d[0], d[2]])
    return np.degrees(np.arctan2(v[[0, 2]] @ along, v[[0, 2]] @ across))


def test_a_half_profile_turned_on_the_spot(standing):
    start = _turned(standing, 40.0)
    a0 = _facing_deg(start)
    turns = np.arange(0.0, 361.0, 5.0)
    poses = np.stack([_turned(start, t) for t in turns])
    plan = plan_sides(poses, start, C)
    for i, t in enumerate(turns):
        a = _facing_deg(poses[i])
        # The four ways to draw it: as it is, exchanged (a + 180), mirrored (180 - a),
        # both (-a); the plan takes the one nearest the start's angle, away from the
        # boundaries by more than the hysteresis.
        options = {(False, False): a, (True, False): a + 180, (False, True): 180 - a,
                   (True, True): -a}  # fmt: skip
        gap = {k: abs((v - a0 + 180) % 360 - 180) for k, v in options.items()}
        best = min(gap, key=gap.get)
        got = (bool(plan.exchanged[i]), bool(plan.mirrored[i]))
        cos_a, sin_a = np.cos(np.radians(a)), np.sin(np.radians(a))
        margin = np.sin(np.radians(HYSTERESIS_DEG))
        if min(abs(cos_a), abs(sin_a)) > margin + 0.05:
            assert got == best, (t, a, got, best)
        # Whatever it chose, the drawn pose keeps the start's side: its angle is within 90°.
        drawn = plan.part(i, i + 1).drawn_poses(poses[i : i + 1])[0]
        assert abs((_facing_deg(drawn) - a0 + 180) % 360 - 180) <= 90.0 + HYSTERESIS_DEG + 1
    assert plan.mirrored.any() and plan.exchanged.any() and not plan.mirrored.all()


def test_a_profile_start_turns_round_and_a_front_one_is_only_mirrored(standing):
    for start_deg, never in ((90.0, "exchange"), (0.0, "mirror")):
        start = _turned(standing, start_deg)
        a0 = _facing_deg(start)
        assert abs(np.cos(np.radians(a0)) if never == "exchange" else np.sin(np.radians(a0))) < (
            np.sin(np.radians(LEAST_START_DEG))
        )
        poses = np.stack([_turned(start, t) for t in np.arange(0.0, 360.0, 7.0)])
        plan = plan_sides(poses, start, C)
        exchanged_alone = plan.exchanged & ~plan.mirrored
        if never == "exchange":  # a profile has no left-right order to keep
            assert not exchanged_alone.any() and plan.mirrored.any()
            assert (plan.exchanged == plan.mirrored).all()
        else:  # a front view has no nearer shoulder to keep
            assert not plan.exchanged.any() and plan.mirrored.any()


def test_hysteresis_holds_a_sway_about_a_boundary(standing):
    start = _turned(standing, 40.0)
    # The turns where a test's boundary lies (the nearer shoulder or the order across the
    # picture changes): the angle's cosine or sine changes sign.
    turns = np.arange(-180.0, 180.0, 0.25)
    a = np.radians([_facing_deg(_turned(start, t)) for t in turns])
    crossings = [
        turns[i]
        for f in (np.cos(a), np.sin(a))
        for i in np.flatnonzero(np.sign(f[1:]) != np.sign(f[:-1]))
    ]
    assert len(crossings) == 4
    wobble = np.sin(np.linspace(0.0, 6.0 * np.pi, 90))
    for t in crossings:
        small = plan_sides(np.stack([_turned(start, t + 6.0 * w) for w in wobble]), start, C)
        big = plan_sides(np.stack([_turned(start, t + 25.0 * w) for w in wobble]), start, C)

        def changes(plan):
            flags = plan.exchanged.astype(int) + 2 * plan.mirrored.astype(int)
            return int((flags[1:] != flags[:-1]).sum())

        assert changes(small) <= 1  # within the hysteresis: at most the first switch
        assert 1 <= changes(big) <= 6  # swinging through it: once per swing across


def test_reflection_and_its_picture_homography(standing):
    rng = np.random.default_rng(3)
    poses = np.stack([_turned(standing, t) for t in (0.0, 100.0, 200.0)])
    poses[1] += [0.8, 0.0, -1.5]  # off the camera's axis: the plane is not the image's centre
    plan = plan_sides(poses, _turned(standing, 40.0), C)
    plan = type(plan)(np.zeros(3, bool), np.ones(3, bool), plan.normals, plan.C)
    pts = poses[:, None, INDEX["pelvis"]] + rng.normal(scale=0.6, size=(3, 50, 3))
    back = plan.reflect(plan.reflect(pts))
    np.testing.assert_allclose(back, pts, atol=1e-12)  # an involution
    np.testing.assert_allclose(
        np.linalg.norm(plan.reflect(pts) - C, axis=-1), np.linalg.norm(pts - C, axis=-1)
    )
    # The plane is vertical and holds the camera and each pelvis.
    assert np.allclose(plan.normals[:, 1], 0.0)
    assert np.allclose(((poses[:, INDEX["pelvis"]] - C) * plan.normals).sum(axis=1), 0.0)
    from charanim.animate.sides import map_points

    H = plan.image_maps(K, R)
    np.testing.assert_allclose(map_points(H, _project(pts)), _project(plan.reflect(pts)), atol=1e-7)
    np.testing.assert_allclose(H @ H, np.tile(np.eye(3), (3, 1, 1)), atol=1e-9)


def test_drawn_poses_and_foot_turns():
    rng = np.random.default_rng(5)
    n = 6
    X = rng.normal(size=(n, 16, 3)) + np.array([0.0, 1.0, 0.0])
    ex = np.array([0, 1, 0, 1, 0, 1], bool)
    mi = np.array([0, 0, 1, 1, 0, 0], bool)
    from charanim.animate.sides import Sides

    normals = np.tile([0.6, 0.0, 0.8], (n, 1))
    plan = Sides(ex, mi, normals, C)
    drawn = plan.drawn_poses(X)
    for f in range(n):
        want = X[f]
        if mi[f]:
            want = want - 2.0 * ((want - C) @ normals[f])[:, None] * normals[f]
        if ex[f]:
            want = want[list(MIRROR)]
        np.testing.assert_allclose(drawn[f], want, atol=1e-12)
    np.testing.assert_array_equal(plan.labelled(X)[ex], X[ex][:, list(MIRROR)])
    turns = rng.normal(scale=0.7, size=(n, 2, 3))
    got = rotation_matrices(plan.drawn_foot_turns(turns).reshape(-1, 3)).reshape(n, 2, 3, 3)
    F = np.diag([-1.0, 1.0, 1.0])  # the body frame's left-right axis reversed
    for f in range(n):
        for side in range(2):
            src = turns[f, 1 - side] if ex[f] else turns[f, side]
            want = rotation_matrices(src[None])[0]
            if mi[f]:
                want = F @ want @ F
            np.testing.assert_allclose(got[f, side], want, atol=1e-12)
    np.testing.assert_array_equal(plan.turned_round, ex ^ mi)


def test_each_drawn_foot_turns_from_its_own_reference():
    """With the reference feet known, a drawn foot that follows the other side's foot (or
    the mirror's) is turned from the picture's own foot onto that foot's direction."""
    rng = np.random.default_rng(8)
    n = 40
    ref = np.array([[0.2, -0.3, 0.93], [-0.35, -0.05, 0.94]])
    ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    # Turns that keep the feet well off the vertical (where the yaw fades out).
    turns = rng.normal(scale=[0.3, 0.6, 0.1], size=(n, 2, 3))
    ex, mi = rng.random(n) < 0.5, rng.random(n) < 0.5
    from charanim.animate.sides import Sides

    plan = Sides(ex, mi, np.tile([1.0, 0.0, 0.0], (n, 1)), C, foot_references=ref)
    drawn = rotation_matrices(plan.drawn_foot_turns(turns))
    physical = rotation_matrices(turns)
    for f in range(n):
        for side in range(2):
            src = 1 - side if ex[f] else side
            want = physical[f, src] @ ref[src]
            if mi[f]:
                want = want * np.array([-1.0, 1.0, 1.0])
            if np.hypot(want[0], want[2]) < 0.6:
                continue
            np.testing.assert_allclose(drawn[f, side] @ ref[side], want, atol=1e-9)
    same = ~(ex | mi)
    np.testing.assert_allclose(plan.drawn_foot_turns(turns)[same], turns[same])


def test_bad_input_is_refused(standing):
    with pytest.raises(InputError, match="poses"):
        plan_sides(np.zeros((3, 15, 3)), standing, C)
    bad = np.stack([standing] * 2)
    bad[1, 0, 0] = np.nan
    with pytest.raises(InputError, match="finite"):
        plan_sides(bad, standing, C)
