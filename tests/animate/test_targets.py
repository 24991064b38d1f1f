"""The targets f' of paper §7 against independent oracles (synthetic ground truth)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synth import clip, limb_character, strip_figure

from charanim.animate import TargetBuilder, bone_frames
from charanim.animate.targets import BONE_CHILD, BONE_PARENT, guard_targets
from charanim.camera.model import project
from charanim.errors import InputError
from charanim.skeleton import BONES, INDEX

BONES_INDEX = {b: k for k, b in enumerate(BONES)}


def builder(char, inflate="ray", inflation=True, feet=False):
    return TargetBuilder(
        char.start_vertices,
        char.start_pose,
        char.K,
        char.R,
        char.C,
        char.vertex_bone_weights,
        char.inflation if inflation else None,
        inflate=inflate,
        feet=feet,
    )


@pytest.fixture(scope="module")
def figure():
    return strip_figure(clip("walk_cmu131_01"), 0)


def oracle_lift(char):
    """Slow, independent unprojection without inflation: per vertex and bone, cut the
    pixel's ray with the plane through the child joint that holds the bone and is
    perpendicular to the bone-to-camera direction; average with the weights."""
    Kinv = np.linalg.inv(char.K)
    out = np.zeros((len(char.start_vertices), 3))
    X = char.start_pose
    for v, (u, w) in enumerate(char.start_vertices):
        d = char.R.T @ Kinv @ np.array([u, w, 1.0])
        for k in np.flatnonzero(char.vertex_bone_weights[v]):
            a, b = X[BONE_PARENT[k]], X[BONE_CHILD[k]]
            axis = (b - a) / np.linalg.norm(b - a)
            n = (char.C - b) - np.dot(char.C - b, axis) * axis
            s = np.dot(b - char.C, n) / np.dot(d, n)
            out[v] += char.vertex_bone_weights[v, k] * (char.C + s * d)
    return out


def test_start_pose_reproduces_t_o_exactly(figure):
    used = np.unique(figure.triangles)
    for inflation in (False, True):
        f = builder(figure, inflation=inflation).targets(figure.start_pose[None], figure.triangles)
        np.testing.assert_allclose(f[0], figure.start_vertices[figure.triangles], atol=1e-8)
    # The paper-literal offset along l_z moves inflated vertices by parallax only.
    lifted = builder(figure, inflate="normal").lift(figure.start_pose[None])[0]
    shift = np.linalg.norm(project(figure.P, lifted)[used] - figure.start_vertices[used], axis=1)
    assert 0 < shift.max() < 0.5 * figure.inflation.max()


def test_lift_matches_the_slow_oracle(figure):
    lifted = builder(figure, inflation=False).lift(figure.start_pose[None])[0]
    np.testing.assert_allclose(lifted, oracle_lift(figure), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_similarity_about_the_camera_carries_f_prime_exactly(figure, seed):
    """Turning and scaling the whole pose about the camera centre C keeps every bone's
    relation to the camera, so f' is the exact projection of the rigidly carried 3D points
    (with inflation too); a scaling alone is invisible."""
    rng = np.random.default_rng(seed)
    rot = Rotation.from_rotvec(rng.normal(size=3) * 0.15).as_matrix()
    scale = rng.uniform(0.7, 1.4)
    b = builder(figure)
    start = b.lift(figure.start_pose[None])[0]
    C = figure.C

    def move(P):
        return C + scale * (P - C) @ rot.T

    f = b.targets(move(figure.start_pose)[None], figure.triangles)[0]
    truth = project(figure.P, move(start))[figure.triangles]
    np.testing.assert_allclose(f, truth, atol=1e-7)
    scaled = C + scale * (figure.start_pose - C)
    f = b.targets(scaled[None], figure.triangles)[0]
    np.testing.assert_allclose(f, figure.start_vertices[figure.triangles], atol=1e-7)


def test_translation_carries_the_bone_axes_exactly(figure):
    """Under any rigid motion, uninflated points on a bone's axis follow it exactly (only
    the plane's turn about the axis, towards the new camera direction, is not rigid)."""
    rot = Rotation.from_rotvec([0.1, 0.5, -0.2]).as_matrix()
    shift = np.array([3.0, -1.0, 4.0])
    X = figure.start_pose @ rot.T + shift
    b = builder(figure, inflation=False)
    axis_vertices = np.asarray(figure.bone_vertex)
    start = b.lift(figure.start_pose[None])[0][axis_vertices]
    k = figure.bone_vertex_bone
    a, c = figure.start_pose[BONE_PARENT[k]], figure.start_pose[BONE_CHILD[k]]
    cross = np.cross(start - a, c - a)  # the lifted points lie on the 3D axes ...
    assert np.abs(cross).max() < 1e-9 * np.abs(c - a).max() ** 2
    got = project(figure.P, b.lift(X[None])[0][axis_vertices])
    truth = project(figure.P, start @ rot.T + shift)  # ... and follow them rigidly
    np.testing.assert_allclose(got, truth, atol=1e-7)


def test_frames_are_similarities_facing_the_camera(figure):
    X = clip("jump_fair").positions[::20]
    frames, origins = bone_frames(X, figure.C, figure.R)
    length = np.linalg.norm(frames[..., 1], axis=-1)
    gram = np.einsum("fbki,fbkj->fbij", frames, frames) / length[..., None, None] ** 2
    np.testing.assert_allclose(gram, np.broadcast_to(np.eye(3), gram.shape), atol=1e-12)
    np.testing.assert_allclose(frames[..., 1], X[:, BONE_CHILD] - X[:, BONE_PARENT])
    toward = np.einsum("fbk,fbk->fb", frames[..., 2], figure.C - origins)
    assert (toward > 0).all()


def test_bone_pointing_at_the_camera_falls_back_to_a_stable_frame(figure):
    X = figure.start_pose.copy()
    k = 5  # l_elbow -> l_wrist
    X[BONE_CHILD[k]] = X[BONE_PARENT[k]] + 0.3 * (figure.C - X[BONE_PARENT[k]])
    frames, _ = bone_frames(X[None], figure.C, figure.R)
    assert np.isfinite(frames).all()
    f = frames[0, k] / np.linalg.norm(frames[0, k, :, 1])
    np.testing.assert_allclose(f.T @ f, np.eye(3), atol=1e-12)
    assert np.isfinite(builder(figure).targets(X[None], figure.triangles)).all()


def test_inflation_avoids_the_cardboard_effect():
    """A forearm turned 85 degrees towards the camera: the flat template's targets collapse
    to slivers (area ~ cos 85° of the rest), the inflated one's bulge stays visible, so its
    targets keep more than twice the area (paper Fig. 5, right)."""
    areas = {}
    for inflate in (False, True):
        char, _ = limb_character(inflate=inflate)
        X = char.start_pose.copy()
        e, w = INDEX["l_elbow"], INDEX["l_wrist"]
        th = np.radians(85.0)
        rot = np.array([[np.cos(th), 0, -np.sin(th)], [0, 1, 0], [np.sin(th), 0, np.cos(th)]])
        X[w] = X[e] + rot @ (X[w] - X[e])
        b = TargetBuilder(
            char.start_vertices,
            char.start_pose,
            char.K,
            char.R,
            char.C,
            char.vertex_bone_weights,
            char.inflation,
            inflation_scale=1.0,  # the shapes' round cross-section, as the paper's
            inflation_cap=np.inf,
        )
        p = b.targets(X[None], char.triangles)[0]
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        areas[inflate] = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    rest = char.start_vertices[char.triangles]
    e1, e2 = rest[:, 1] - rest[:, 0], rest[:, 2] - rest[:, 0]
    rest_area = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    assert areas[False] < 0.15 * rest_area
    assert areas[True] > 2 * areas[False]  # measured: 0.07 vs 0.16 of the rest area


def _turned(X, deg):
    """The wrist turned ``deg`` degrees about the vertical through the elbow (positive:
    towards the camera)."""
    e, w = INDEX["l_elbow"], INDEX["l_wrist"]
    X = X.copy()
    th = np.radians(deg)
    rot = np.array([[np.cos(th), 0, -np.sin(th)], [0, 1, 0], [np.sin(th), 0, np.cos(th)]])
    X[w] = X[e] + rot @ (X[w] - X[e])
    return X


def test_a_bone_pointing_at_the_camera_in_the_start_pose_gives_bounded_targets():
    """X_o's forearm at 80 degrees to the image plane under a drawn 120 px limb (a drawing
    that does not show the start pose's foreshortening): on the paper's plane through the
    bone a pixel along the limb is 1 / cos 80° = 5.8 pixels deep, and when the clip turns
    the forearm back into the image plane the targets grow eightfold. The tilted plane
    (MAX_TILT) keeps them within twice the rest area."""
    char, _ = limb_character()
    start = _turned(char.start_pose, 80.0)
    poses = np.array([_turned(char.start_pose, d) for d in np.linspace(80.0, 0.0, 9)])
    rest = char.start_vertices[char.triangles]

    def area_ratio(**options):
        b = TargetBuilder(
            char.start_vertices, start, char.K, char.R, char.C, char.vertex_bone_weights, **options
        )
        f = b.targets(poses, char.triangles)
        np.testing.assert_allclose(f[0], rest, atol=1e-8)  # T_o itself, still
        return _area(f) / _area(rest)

    paper, tilted = area_ratio(max_tilt=90.0), area_ratio()
    assert paper.max() > 6.0
    assert tilted.max() < 2.0, tilted.max()
    # Far beyond the wrist (five bone lengths) the depth clamp lets a few targets fold; the
    # guard catches them.
    assert (tilted > 0.2).mean() > 0.97, (tilted > 0.2).mean()


def test_another_skeletons_proportions_do_not_resize_the_targets(figure):
    """A clip whose neck-head bone is 0.77 of the start pose's (CMU against FAIR) moves the
    head's handle, but the head's targets keep their size: only the pose's overall scale
    and perspective resize a bone's triangles."""
    X = figure.start_pose.copy()
    neck, head = INDEX["neck"], INDEX["head"]
    X[head] = X[neck] + 0.77 * (X[head] - X[neck])
    b = builder(figure, inflation=False)
    k = next(i for i in range(len(BONE_CHILD)) if BONE_CHILD[i] == head)
    tris = figure.triangles[(figure.vertex_bone_weights[figure.triangles, k] == 1).all(axis=1)]
    assert len(tris) > 0
    before = _area(b.targets(figure.start_pose[None], tris)[0])
    after = _area(b.targets(X[None], tris)[0])
    np.testing.assert_allclose(after / before, 1.0, atol=0.05)
    # The whole pose scaled about the pelvis scales them with it.
    pelvis = X[INDEX["pelvis"]]
    grown = _area(b.targets((pelvis + 1.1 * (figure.start_pose - pelvis))[None], tris)[0])
    assert (grown / before > 1.1).all()


def _area(p):
    e1, e2 = p[..., 1, :] - p[..., 0, :], p[..., 2, :] - p[..., 0, :]
    return e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]


def test_guard_replaces_mirrored_and_blown_up_targets():
    rest = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]] * 3)
    f = rest[None].copy()
    f[0, 1] = f[0, 1, [0, 2, 1]]  # mirrored
    f[0, 2] *= 10.0  # 100 times the area
    g = guard_targets(f, rest)
    np.testing.assert_array_equal(g[0, 0], f[0, 0])
    np.testing.assert_array_equal(g[0, 1:], rest[1:])
    # A usable fallback (the flat template's targets) comes before the rest triangle.
    flat = 1.5 * rest[None]
    flat[0, 2] = flat[0, 2, [0, 2, 1]]  # unusable too
    g = guard_targets(f, rest, flat)
    np.testing.assert_array_equal(g[0, 0], f[0, 0])
    np.testing.assert_array_equal(g[0, 1], flat[0, 1])
    np.testing.assert_array_equal(g[0, 2], rest[2])


def test_builder_rejects_bad_input(figure):
    with pytest.raises(InputError, match=r"start_pose must have shape \(16, 3\)"):
        TargetBuilder(
            figure.start_vertices,
            figure.start_pose[:3],
            figure.K,
            figure.R,
            figure.C,
            figure.vertex_bone_weights,
        )
    w = figure.vertex_bone_weights.copy()
    w[7] *= 2
    with pytest.raises(InputError, match="vertex_bone_weights row 7 sums to 2"):
        TargetBuilder(figure.start_vertices, figure.start_pose, figure.K, figure.R, figure.C, w)
    with pytest.raises(InputError, match="inflate must be 'ray' or 'normal'"):
        builder(figure, inflate="up")
    X = figure.start_pose.copy()
    X[5] = X[4]
    with pytest.raises(InputError, match="pose 0: bone l_shoulder-l_elbow has zero length"):
        bone_frames(X[None], figure.C, figure.R)


def test_guard_allows_for_the_change_of_depth():
    """A triangle that came twice as near grows fourfold by perspective alone: the guard
    measures its growth against that."""
    rest = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    f = 3.0 * rest[None]  # 9 times the area
    np.testing.assert_array_equal(guard_targets(f, rest)[0], rest)
    np.testing.assert_array_equal(guard_targets(f, rest, expected=np.full((1, 1), 4.0)), f)


def _yaw_about(X, centre, theta):
    c, s = np.cos(theta), np.sin(theta)
    M = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return (X - centre) @ M.T + centre


def test_feet_ride_a_flat_frame_that_turns_with_the_heading(figure):
    """Foot frames (``feet=True``): the start pose lifts as without them; a pose turned
    rigidly about the vertical carries the vertices at the ankles exactly as the turn does
    (the shin frames, which face the camera, do not); a shin swung about the knee carries
    them by the ankle's move alone, flat (the oracles are the rigid motions themselves)."""
    from charanim.animate.targets import FOOT_RAMP, foot_weights

    X_o = np.asarray(figure.start_pose, np.float64)
    plain, feet = builder(figure), builder(figure, feet=True)
    start = feet.lift(X_o[None])[0]
    np.testing.assert_allclose(start, plain.lift(X_o[None])[0], atol=1e-9)
    # The vertices carried by the shins alone, all at the ankle end: their foot share is ~1.
    shin = [BONES_INDEX[(f"{s}_knee", f"{s}_ankle")] for s in ("l", "r")]
    W = np.asarray(figure.vertex_bone_weights)
    only = [np.flatnonzero(W[:, k] == 1.0) for k in shin]
    at_ankle = []
    for side, verts in zip(("l", "r"), only, strict=True):
        share = foot_weights(start[verts], X_o, side)
        at_ankle.append(verts[share > 1 - 1e-6])
        # ... and the ramp: the shin's upper part keeps its frame.
        assert (share == 0).any() and (share > 1 - 1e-6).any()
    at_ankle = np.concatenate(at_ankle)
    assert len(at_ankle) >= 4
    pelvis = X_o[INDEX["pelvis"]]
    theta = np.radians(60.0)
    turned = _yaw_about(X_o, pelvis, theta)[None]
    want = _yaw_about(start[at_ankle], pelvis, theta)
    np.testing.assert_allclose(feet.lift(turned)[0, at_ankle], want, atol=1e-9)
    px = np.linalg.norm(
        plain.project(plain.lift(turned)[0, at_ankle]) - plain.project(want), axis=-1
    )
    assert px.max() > 1.0, px  # the shin frames do not turn the feet with the body
    # Swing the left shin forward by 30 degrees about the knee: the foot keeps flat.
    swung = X_o.copy()
    knee, ankle = INDEX["l_knee"], INDEX["l_ankle"]
    axis = X_o[INDEX["l_hip"]] - X_o[INDEX["r_hip"]]
    rot = Rotation.from_rotvec(np.radians(30.0) * axis / np.linalg.norm(axis))
    swung[ankle] = X_o[knee] + rot.apply(X_o[ankle] - X_o[knee])
    left = at_ankle[foot_weights(start[at_ankle], X_o, "l") > 1 - 1e-6]
    left = left[np.isin(left, only[0])]
    got = feet.lift(swung[None])[0, left]
    np.testing.assert_allclose(got, start[left] + swung[ankle] - X_o[ankle], atol=1e-9)
    assert FOOT_RAMP > 0


def test_foot_turns_pitch_and_turn_the_foot_about_its_ankle(figure):
    """``foot_turns`` (the clip's toes, :mod:`charanim.animate.feet`): a pitch of 40° about
    the body's left-right axis and a turn of 25° about the vertical, in the body's frame,
    carry the vertices at the ankle by exactly that rotation about the ankle in the world
    (the oracle: scipy's rotations about the start pose's own left and +Y); the start pose
    with no turn lifts as without them; and the foot tips, the farthest such vertices, are
    one per foot."""
    from charanim.animate.targets import foot_weights

    X_o = np.asarray(figure.start_pose, np.float64)
    feet = builder(figure, feet=True)
    start = feet.lift(X_o[None])[0]
    np.testing.assert_allclose(feet.lift(X_o[None], foot_turns=np.zeros((1, 2, 3)))[0], start)
    W = np.asarray(figure.vertex_bone_weights)
    k = BONES_INDEX[("l_knee", "l_ankle")]
    only = np.flatnonzero(W[:, k] == 1.0)
    at_ankle = only[foot_weights(start[only], X_o, "l") > 1 - 1e-9]
    assert len(at_ankle) >= 2
    pitch, yaw = np.radians(40.0), np.radians(25.0)
    # In the body's frame (heading zero) the left is +x: pitch about it, then yaw about +Y.
    body = Rotation.from_rotvec([0.0, yaw, 0.0]) * Rotation.from_rotvec([pitch, 0.0, 0.0])
    turns = np.zeros((1, 2, 3))
    turns[0, 0] = body.as_rotvec()
    got = feet.lift(X_o[None], foot_turns=turns)[0]
    left = X_o[INDEX["l_hip"]] - X_o[INDEX["r_hip"]] + X_o[INDEX["l_shoulder"]]
    left = left - X_o[INDEX["r_shoulder"]]
    left[1] = 0.0
    left /= np.linalg.norm(left)
    world = Rotation.from_rotvec(yaw * np.array([0.0, 1.0, 0.0])) * Rotation.from_rotvec(
        pitch * left
    )
    ankle = X_o[INDEX["l_ankle"]]
    np.testing.assert_allclose(
        got[at_ankle], world.apply(start[at_ankle] - ankle) + ankle, atol=1e-9
    )
    # A positive pitch brings the foot's forward side down: forward = left x up.
    forward = np.cross(left, [0.0, 1.0, 0.0])
    assert world.apply(forward)[1] < -0.5
    # The right foot is untouched by the left's turn.
    r_only = np.flatnonzero(W[:, BONES_INDEX[("r_knee", "r_ankle")]] == 1.0)
    np.testing.assert_allclose(got[r_only], start[r_only], atol=1e-9)
    tips = feet.foot_tips(figure.handle_indices)
    assert len(tips) == 2 and not np.isin(tips, figure.handle_indices).any()
    assert builder(figure).foot_tips().size == 0
    with pytest.raises(InputError, match="foot_turns must be finite"):
        feet.lift(X_o[None], foot_turns=np.zeros((1, 2, 2)))
