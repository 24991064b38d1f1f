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
from charanim.skeleton import INDEX


def builder(char, inflate="ray", inflation=True):
    return TargetBuilder(
        char.start_vertices,
        char.start_pose,
        char.K,
        char.R,
        char.C,
        char.vertex_bone_weights,
        char.inflation if inflation else None,
        inflate=inflate,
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
        p = builder(char).targets(X[None], char.triangles)[0]
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        areas[inflate] = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    rest = char.start_vertices[char.triangles]
    e1, e2 = rest[:, 1] - rest[:, 0], rest[:, 2] - rest[:, 0]
    rest_area = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    assert areas[False] < 0.15 * rest_area
    assert areas[True] > 2 * areas[False]  # measured: 0.07 vs 0.16 of the rest area


def test_guard_replaces_mirrored_and_blown_up_targets():
    rest = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]] * 3)
    f = rest[None].copy()
    f[0, 1] = f[0, 1, [0, 2, 1]]  # mirrored
    f[0, 2] *= 10.0  # 100 times the area
    g = guard_targets(f, rest)
    np.testing.assert_array_equal(g[0, 0], f[0, 0])
    np.testing.assert_array_equal(g[0, 1:], rest[1:])
    # A usable fallback (the flat template's targets) comes before the rest triangle.
    flat = 2.0 * rest[None]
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
