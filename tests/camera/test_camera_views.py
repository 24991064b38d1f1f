"""The staged camera search on the fidelity benchmark's ground-truth scenes: views from above
and below, where the level yaw starts alone lost the true start frame after the coarse pass."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from charanim.camera import fit_camera, project
from charanim.camera.fit import affine_rotation
from charanim.camera.model import rotation
from charanim.data import motion_path
from charanim.fidelity.runner import Case, noisy_joints
from charanim.fidelity.scene import Scene, View, make_scene
from charanim.motion import Motion, load_motion


@functools.cache
def _motion(clip: str) -> Motion:
    return load_motion(motion_path(clip))


def _scene(case: Case) -> Scene:
    """The benchmark's scene of ``case``, rendered for its start frame only."""
    motion = _motion(case.clip)
    return make_scene(motion, case.frames(motion)[:1], case.view, in_place=case.in_place)


def _angle_deg(Ra, Rb):
    """The angle of the rotation between two rotation matrices, in degrees."""
    c = (np.trace(Ra @ Rb.T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


@pytest.mark.parametrize(
    ("clip", "view", "start"),
    [
        # The benchmark's misses: frame 17 at 2.9 px / 2.5 px, frame 107 at 4.7 px.
        ("jumping_jacks_cmu14", View(yaw_deg=90, pitch_deg=30), 0.3),
        ("jumping_jacks_cmu14", View(yaw_deg=270, pitch_deg=30), 0.3),
        ("jumping_jacks_cmu14", View(yaw_deg=90, pitch_deg=20), 0.3),
        # Also lost by the level starts: the side views from above at 45° and of the jump,
        # the dab and the wave.
        ("jumping_jacks_cmu14", View(yaw_deg=90, pitch_deg=30, fov_deg=45), 0.7),
        ("jump_fair", View(yaw_deg=90, pitch_deg=30), 0.3),
        ("dab_fair", View(yaw_deg=270, pitch_deg=30), 0.3),
        ("wave_hello_fair", View(yaw_deg=90, pitch_deg=30), 0.3),
        # Nearly still neighbours (the wave at frames 414-418) the loose ranking cannot order:
        # with the affine start, three polished candidates took frame 417 at 0.8 px.
        ("wave_hello_fair", View(yaw_deg=180, pitch_deg=10, fov_deg=45), 0.7),
    ],
    ids=lambda v: f"y{v.yaw_deg:g}p{v.pitch_deg:g}f{v.fov_deg:g}" if isinstance(v, View) else v,
)
def test_the_staged_search_finds_the_true_frame_from_above(clip, view, start):
    scene = _scene(Case(clip, view, start=start))
    motion = _motion(clip)
    fit = fit_camera(scene.joints, motion, view.size, check_swap=False)
    assert fit.start_frame == scene.start_frame
    assert fit.rms_px < 1e-6
    assert fit.converged
    assert fit.fov_deg == pytest.approx(view.fov_deg, rel=1e-6)
    np.testing.assert_allclose(fit.R, scene.camera.R, atol=1e-6)
    np.testing.assert_allclose(fit.C, scene.camera.C, atol=1e-6 * motion.height())


def test_the_staged_search_matches_the_exhaustive_one_from_above():
    """The staged search keeps what running every (frame, start) pair to convergence finds."""
    case = Case("jumping_jacks_cmu14", View(yaw_deg=90, pitch_deg=20))
    scene = _scene(case)
    motion = _motion(case.clip)
    staged = fit_camera(scene.joints, motion, case.view.size, check_swap=False)
    full = fit_camera(scene.joints, motion, case.view.size, check_swap=False, exhaustive=True)
    assert staged.start_frame == full.start_frame == scene.start_frame
    assert staged.rms_px == pytest.approx(full.rms_px, abs=1e-6)


def test_the_back_view_under_noise_is_the_noise_not_the_staging():
    """At 2.5 % joint noise the jumping jacks from behind fit frame 74 better than the true
    frame 18 does with any camera (its own included): the exhaustive search agrees, so the
    staged search is not to blame; at 1 % the true frame wins."""
    motion = _motion("jumping_jacks_cmu14")
    fits = {}
    for noise in (0.025, 0.01):
        case = Case(motion.name, View(yaw_deg=180), noise=noise, seed=1)
        scene = _scene(case)
        joints, _ = noisy_joints(scene, case.noise, case.seed)
        size = case.view.size
        staged = fit_camera(joints, motion, size, check_swap=False)
        full = fit_camera(joints, motion, size, check_swap=False, exhaustive=True)
        assert staged.start_frame == full.start_frame
        assert staged.rms_px == pytest.approx(full.rms_px, rel=1e-4)
        own = fit_camera(joints, motion.positions[scene.start_frame], size, check_swap=False)
        true_px = project(scene.camera.P, motion.positions[scene.start_frame])
        truth = float(np.sqrt(np.mean(np.sum((true_px - joints) ** 2, axis=1))))
        fits[noise] = (staged, own, truth)
    staged, own, truth = fits[0.025]
    assert staged.start_frame != 18
    assert staged.rms_px < own.rms_px < truth
    staged, own, _ = fits[0.01]
    assert staged.start_frame == 18
    assert staged.rms_px == pytest.approx(own.rms_px, rel=1e-4)


@pytest.mark.parametrize("clip", ["jumping_jacks_cmu14", "walk_cmu131_01", "dab_fair"])
def test_affine_rotation_is_exact_for_an_orthographic_picture(clip):
    """A scaled orthographic picture of a pose is matched by its affine camera exactly: the
    angles come back from any side, above and below, rolled or not."""
    rng = np.random.default_rng(3)
    pose = _motion(clip).positions[40]
    for _ in range(20):
        angles = np.array([rng.uniform(-1.2, 1.2), rng.uniform(-np.pi, np.pi), rng.uniform(-1, 1)])
        R = rotation(*angles)
        obs = 90.0 * (pose @ R.T)[:, :2] + [160.0, 200.0]
        got = affine_rotation(obs, pose[None])[0]
        np.testing.assert_allclose(rotation(*got), R, atol=1e-7)  # the ridge's 1e-9 aside


def test_affine_rotation_of_a_perspective_scene_starts_near_the_truth():
    """Under the benchmark's perspective the affine start of the true pose lies within a few
    degrees of the truth camera, from every side and height."""
    motion = _motion("jumping_jacks_cmu14")
    for yaw in range(0, 360, 45):
        for pitch in (-20, 0, 30):
            scene = _scene(Case(motion.name, View(yaw_deg=yaw, pitch_deg=pitch)))
            pose = motion.positions[scene.start_frame]
            got = affine_rotation(scene.joints, pose[None])[0]
            assert _angle_deg(rotation(*got), scene.camera.R) < 10.0


def test_affine_rotation_of_a_degenerate_pose_is_a_level_start():
    """A pose that collapses to a point or a vertical line has no affine camera: the start is
    the paper's (finite angles, looking level)."""
    obs = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [5.0, 3.0]])
    point = np.zeros((1, 4, 3))
    line = np.zeros((1, 4, 3))
    line[0, :, 1] = [0.0, 1.0, 2.0, 3.0]
    got = affine_rotation(obs, np.concatenate([point, line]))
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, 0.0, atol=1e-12)
