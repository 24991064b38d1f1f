"""Camera and start-pose determination (paper §5) on synthetic ground truth from real clips."""

from __future__ import annotations

import json

import numpy as np
import pytest
from camera_synth import clips, look_at, mirror_distance, picture, pose_error, random_camera

from charanim.camera import CameraFit, fit_camera, project
from charanim.camera.fit import DEFAULT_FOCAL_PRIOR, _focal_prior
from charanim.camera.model import (
    base_focal,
    effective_fov_deg,
    euler_from_rotation,
    residuals_and_jacobian,
)
from charanim.errors import InputError
from charanim.skeleton import INDEX, JOINTS, MIRROR

SIZE = (640, 480)


def _clip(name="walk_cmu131_01"):
    return clips()[name]


def _cost(fit):
    """The (linear-loss) cost the fit minimised: squared error times the focal prior's factor
    (a landscape picture, so the prior's centre is f = 1)."""
    sq = len(fit.joints_used) * fit.rms_px**2
    return sq * (1 + fit.focal_prior**2 * np.log(fit.focal_factor) ** 2)


@pytest.mark.parametrize("focal_prior", [DEFAULT_FOCAL_PRIOR, 0.0])
def test_noise_free_single_frame_recovers_p_exactly(focal_prior):
    """The focal prior is relative to the squared error, so it vanishes on an exact fit: the
    field of view (20–60°) is recovered exactly with it and without it."""
    rng = np.random.default_rng(0)
    for name in ("walk_cmu131_01", "dab_fair", "jump_fair"):
        clip = _clip(name)
        pose = clip[len(clip) // 3]
        P, info = random_camera(rng, pose)
        x = project(P, pose)
        fit = fit_camera(x, pose, SIZE, focal_prior=focal_prior)
        assert isinstance(fit, CameraFit)
        assert fit.converged
        assert fit.rms_px < 1e-6
        assert fit.start_frame == 0
        # Same projection matrix up to scale, same K, R, C.
        np.testing.assert_allclose(fit.P / fit.P[2, 3], P / P[2, 3], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(fit.K, info["K"], rtol=1e-6)
        np.testing.assert_allclose(fit.R, info["R"], atol=1e-6)
        np.testing.assert_allclose(fit.C, info["C"], atol=1e-6 * np.ptp(pose[:, 1]))
        assert np.linalg.det(fit.R) == pytest.approx(1.0)
        assert fit.fov_deg == pytest.approx(info["fov"], rel=1e-6)


def test_200_random_cameras_recover_pose_and_reach_the_noise_level():
    """Any yaw, pitch ±30°, roll ±5°, FOV 20–60°, the figure 40–80 % of a 640 x 480 picture,
    1–3 % pixel noise; clips subsampled to every 4th frame. Success: the chosen frame's pose is
    within 10 % of the figure height of the true pose (mean joint distance, translation
    removed) and the RMS is at most 1.5x the noise RMS."""
    rng = np.random.default_rng(2007)
    all_clips = list(clips().values())
    ok = 0
    n = 200
    for case in range(n):
        clip = all_clips[case % len(all_clips)]
        frame = int(rng.integers(len(clip)))
        obs, _, noise_rms, _ = picture(rng, clip[frame])
        fit = fit_camera(obs, clip, SIZE, check_swap=False)
        good = pose_error(clip[fit.start_frame], clip[frame]) < 0.10
        ok += good and fit.rms_px <= 1.5 * noise_rms
    assert ok >= 0.95 * n, f"{ok}/{n} recovered"


def test_start_frame_is_the_argmin_of_frame_rms():
    """Without the focal prior the start frame is the arg-min of the RMS; with it, the frame
    of least cost (the RMS leaves the prior out, so only their RMS values are compared)."""
    rng = np.random.default_rng(5)
    clip = _clip("dab_fair")
    obs, *_ = picture(rng, clip[40])
    fit = fit_camera(obs, clip, SIZE, check_swap=False, focal_prior=0.0)
    assert fit.frame_rms_px.shape == (len(clip),)
    assert fit.start_frame == int(np.argmin(fit.frame_rms_px))
    assert fit.frame_rms_px[fit.start_frame] == pytest.approx(fit.rms_px)
    fit = fit_camera(obs, clip, SIZE, check_swap=False)
    assert fit.frame_rms_px[fit.start_frame] == pytest.approx(fit.rms_px)
    np.testing.assert_allclose(
        fit.rms_px, np.sqrt(np.mean(np.square(list(fit.per_joint_px.values())))), rtol=1e-9
    )


def test_staged_search_finds_the_exhaustive_optimum():
    """The staged search (the default) against every (frame, start) pair run to convergence
    (the paper's search over all frames, with the yaw starts): the same RMS within 1 % in at
    least 90 % of the cases, and the exhaustive frame is the arg-min over frames."""
    rng = np.random.default_rng(21)
    all_clips = [c[::2] for c in clips().values()]  # every 8th frame of the clips
    n = 21
    agree = 0
    for case in range(n):
        clip = all_clips[case % len(all_clips)]
        obs, *_ = picture(rng, clip[int(rng.integers(len(clip)))])
        fast = fit_camera(obs, clip, SIZE, check_swap=False)
        full = fit_camera(obs, clip, SIZE, check_swap=False, exhaustive=True)
        assert full.frame_rms_px[full.start_frame] == pytest.approx(full.rms_px)
        # Both minimise the squared error times the focal prior's factor.
        assert _cost(full) <= _cost(fast) * (1 + 1e-6) + 1e-9
        agree += _cost(fast) <= 1.01**2 * _cost(full)
    assert agree >= 0.9 * n, f"{agree}/{n}"


def test_focal_prior_jacobian_matches_finite_differences():
    """The prior's residual κ log(f / f0) √D depends on every parameter through the data cost
    D; its analytic Jacobian against central differences."""
    rng = np.random.default_rng(15)
    clip = _clip("jump_fair")
    pose = clip[10]
    obs = picture(rng, pose)[0]
    d0, pp = base_focal(SIZE[0]), ((SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2)
    _, info = random_camera(rng, pose)
    p = np.array([[1.7, *euler_from_rotation(info["R"]), *info["C"]]])
    X = pose[None]
    prior = _focal_prior(0.5, 1.3)

    def data(q):
        r, jac, _ = residuals_and_jacobian(q, X, obs, d0, pp)
        return np.sum(r * r, axis=(1, 2)), np.einsum("bkij,bij->bk", jac, r)

    D, g = data(p)
    rp, Jp = prior(p, D, g)
    assert rp[0, 0] == pytest.approx(0.5 * np.log(1.7 / 1.3) * np.sqrt(D[0]))
    for k in range(7):
        h = 1e-6 * max(1.0, abs(p[0, k]))
        hi, lo = p.copy(), p.copy()
        hi[0, k] += h
        lo[0, k] -= h
        fd = (prior(hi, data(hi)[0], None)[0] - prior(lo, data(lo)[0], None)[0]) / (2 * h)
        assert Jp[0, k, 0] == pytest.approx(fd[0, 0], rel=1e-5, abs=1e-6 * np.abs(Jp).max())


def test_focal_prior_settles_the_depth_focal_ambiguity():
    """A figure 20 heights away (true field of view 6°) with 2 % noise: perspective is too weak
    to tell the focal length, so the free fit wanders along the depth/focal ambiguity (it may
    not converge); with the prior it converges near the paper's 22.5° and fits as well."""
    rng = np.random.default_rng(14)
    clip = _clip()
    W, H = SIZE
    for _ in range(6):
        frame = int(rng.integers(len(clip)))
        pose = clip[frame]
        delta = W / (2 * np.tan(np.radians(6.0) / 2))
        h3 = np.ptp(pose[:, 1])
        centre = 0.5 * (pose.min(0) + pose.max(0))
        yaw = rng.uniform(0, 2 * np.pi)
        eye = centre + delta * h3 / (0.5 * H) * np.array([np.sin(yaw), 0.1, np.cos(yaw)])
        R = look_at(eye, centre)
        K = np.array([[delta, 0, (W - 1) / 2], [0, delta, (H - 1) / 2], [0, 0, 1]])
        x = project(K @ np.hstack([R, -(R @ eye)[:, None]]), pose)
        noise = rng.normal(size=x.shape) * 0.02 * np.ptp(x[:, 1])
        fit = fit_camera(x + noise, clip, SIZE, check_swap=False)
        assert fit.converged
        assert 15.0 < fit.fov_deg < 30.0
        assert fit.rms_px <= 1.5 * np.sqrt(np.mean(np.sum(noise**2, axis=1)))
        assert pose_error(clip[fit.start_frame], pose) < 0.10


CHARACTERS = (
    "ad_char1",
    "ad_char2",
    "ad_char4",
    "photo_skier_coco785",
    "photo_street_man_usgov",
)


@pytest.mark.parametrize("clip_name", ["zombie_walk_fair", "jumping_jacks_cmu14", "dab_fair"])
@pytest.mark.parametrize("character", CHARACTERS)
def test_bundled_characters_get_plausible_cameras(character, clip_name):
    """The bundled pictures with their hand-placed joints: the fit converges to a camera whose
    field of view across the picture's longer side is 8–80°, with the figure in front of it
    no nearer than half its height and no farther than 50 heights. (Without the focal prior
    these include a 4° camera 70 heights away that does not converge, a 113° fisheye and a
    camera 0.16 heights from the nearest joint.)"""
    from charanim import data
    from charanim.joints import read_joints
    from charanim.motion import load_motion

    joints = read_joints(data.character_joints(character))
    motion = load_motion(data.motion_path(clip_name))
    fit = fit_camera(joints, motion, check_swap=False)
    assert fit.converged
    W, H = joints.width, joints.height
    long_fov = effective_fov_deg(fit.focal_factor * W / max(W, H), 22.5)
    assert 8.0 <= long_fov <= 80.0
    pose = motion.positions[fit.start_frame]
    height = np.ptp(pose[:, 1])
    depth = (pose - fit.C) @ fit.R[2]
    assert depth.min() >= 0.5 * height
    assert np.linalg.norm(fit.C - pose.mean(0)) <= 50 * height


def test_left_right_swap_is_suspected():
    """Swapped labels are distinguishable only when the mirror image of the pose is not in
    the clip (under weak perspective the mirror pose explains a swapped picture from another
    camera), so the cases are frames whose mirror pose is at least 8 % of the height away
    from every frame of the clip (see camera_synth.mirror_distance); any yaw."""
    rng = np.random.default_rng(11)
    pool = []
    for clip in clips().values():
        for f in range(len(clip)):
            if mirror_distance(clip[f], clip) >= 0.08:
                pool.append((clip, f))
    n = 100
    hits = 0
    for _ in range(n):
        clip, f = pool[int(rng.integers(len(pool)))]
        obs, _, _, _ = picture(rng, clip[f])
        fit = fit_camera(obs[list(MIRROR)], clip, SIZE)
        hits += fit.swap_suspected
        assert fit.swapped_rms_px is not None
    assert hits >= 0.95 * n, f"{hits}/{n} swaps suspected"


def test_swap_check_does_not_change_the_fit():
    """The fit is the one without the check, and the swapped RMS (from a leaner search, see
    SWAP_COARSE_STARTS) is that of fitting the swapped labels on their own."""
    rng = np.random.default_rng(16)
    clip = _clip("dab_fair")
    obs, *_ = picture(rng, clip[25])
    both = fit_camera(obs, clip, SIZE)
    alone = fit_camera(obs, clip, SIZE, check_swap=False)
    mirrored = fit_camera(obs[list(MIRROR)], clip, SIZE, check_swap=False)
    assert both.start_frame == alone.start_frame
    np.testing.assert_allclose(both.P, alone.P, rtol=1e-12)
    assert both.swapped_rms_px == pytest.approx(mirrored.rms_px, rel=0.02)


def test_correct_labels_are_not_suspected():
    rng = np.random.default_rng(12)
    clip = _clip()
    false = 0
    for _ in range(20):
        f = int(rng.integers(len(clip)))
        obs, *_ = picture(rng, clip[f])
        fit = fit_camera(obs, clip, SIZE)
        false += fit.swap_suspected
    assert false == 0


def test_fixed_fov_is_honoured_exactly():
    rng = np.random.default_rng(3)
    clip = _clip("jump_fair")
    obs, *_ = picture(rng, clip[20])
    fit = fit_camera(obs, clip, SIZE, fov_deg=35.0, check_swap=False)
    assert fit.fov_deg == 35.0
    assert fit.focal_factor == 1.0
    assert fit.focal_prior == 0.0
    assert fit.K[0, 0] == SIZE[0] / (2 * np.tan(np.radians(35.0) / 2))
    # Noise-free with the true FOV: exact again, with 6 unknowns.
    pose = clip[20]
    P, info = random_camera(rng, pose)
    fit = fit_camera(project(P, pose), pose, SIZE, fov_deg=info["fov"], check_swap=False)
    assert fit.rms_px < 1e-6
    assert fit.fov_deg == info["fov"]


@pytest.mark.parametrize("how", ["mask", "names", "nan"])
def test_inactive_joints_are_ignored(how):
    rng = np.random.default_rng(4)
    clip = _clip("wave_hello_fair")
    obs, *_ = picture(rng, clip[30])
    dropped = ("l_wrist", "r_ankle")
    mask = np.array([n not in dropped for n in JOINTS])
    kwargs = {
        "mask": {"active": mask},
        "names": {"active": [n for n in JOINTS if n not in dropped]},
        "nan": {},
    }[how]
    fits = []
    for shift in (0.0, 500.0):
        moved = obs.copy()
        for n in dropped:
            moved[INDEX[n]] += shift
            if how == "nan":
                moved[INDEX[n]] = np.nan
        fits.append(fit_camera(moved, clip, SIZE, check_swap=False, **kwargs))
    a, b = fits
    assert a.start_frame == b.start_frame
    np.testing.assert_allclose(a.P, b.P)
    assert set(a.joints_used) == set(JOINTS) - set(dropped)
    assert set(a.per_joint_px) == set(a.joints_used)
    assert set(a.reprojected) == set(JOINTS)


@pytest.mark.parametrize("focal_prior", [0.0, DEFAULT_FOCAL_PRIOR])
@pytest.mark.parametrize("loss", ["huber", "soft_l1"])
def test_robust_loss_survives_a_misplaced_joint(loss, focal_prior):
    """Without the focal prior the robust fit reaches the noise level (1.5x) on the other
    joints. The prior, relative to the robust cost that the misplaced joint inflates, pulls
    these low-noise (1 %) pictures taken at 20–60° towards 22.5°, so there the bound is 2.5x;
    either way the robust loss must beat the linear one."""
    bound = 1.5 if focal_prior == 0 else 2.5
    rng = np.random.default_rng(6)
    clip = _clip("dance_rokoko_jesse")
    wins = 0
    cases = 10
    for _ in range(cases):
        f = int(rng.integers(len(clip)))
        obs, _, noise_rms, fig_px = picture(rng, clip[f], noise_frac=0.01)
        bad = obs.copy()
        bad[INDEX["l_wrist"]] += [0.3 * fig_px, 0.0]
        kw = {"check_swap": False, "focal_prior": focal_prior}
        lin = fit_camera(bad, clip, SIZE, **kw)
        rob = fit_camera(bad, clip, SIZE, loss=loss, **kw)
        assert rob.loss == loss

        def rest(fit):
            return np.sqrt(np.mean([v**2 for k, v in fit.per_joint_px.items() if k != "l_wrist"]))

        recovered = pose_error(clip[rob.start_frame], clip[f]) < 0.10
        wins += recovered and rest(rob) < rest(lin) and rest(rob) <= bound * noise_rms
    assert wins >= 0.9 * cases, f"{wins}/{cases}"


def test_non_convergence_is_reported_not_raised():
    rng = np.random.default_rng(7)
    clip = _clip()
    obs, *_ = picture(rng, clip[10])
    fit = fit_camera(obs, clip, SIZE, max_iter=1, check_swap=False)
    assert fit.converged is False
    assert fit.iterations == 1
    assert np.isfinite(fit.rms_px)


def test_points_stay_in_front_of_the_camera():
    rng = np.random.default_rng(8)
    clip = _clip("zombie_walk_fair")
    for _ in range(10):
        obs, *_ = picture(rng, clip[int(rng.integers(len(clip)))])
        fit = fit_camera(obs, clip, SIZE, check_swap=False)
        pose = clip[fit.start_frame]
        depth = (pose - fit.C) @ fit.R[2]
        assert np.all(depth > 0)


def test_to_json_contract():
    rng = np.random.default_rng(9)
    clip = _clip()
    obs, *_ = picture(rng, clip[5])
    fit = fit_camera(obs, clip, SIZE)
    out = fit.to_json()
    for key in ("start_frame", "P", "K", "R", "C", "focal_factor", "rms_px", "converged",
                "per_joint_px", "reprojected", "focal_prior"):  # fmt: skip
        assert key in out
    assert out["focal_prior"] == DEFAULT_FOCAL_PRIOR
    json.dumps(out)
    assert np.array(out["P"]).shape == (3, 4)
    np.testing.assert_allclose(out["reprojected"]["head"], project(fit.P, clip[fit.start_frame])[3])
    np.testing.assert_allclose(
        fit.project(clip[fit.start_frame]), project(fit.P, clip[fit.start_frame])
    )


def test_duck_typed_joints_and_motion():
    rng = np.random.default_rng(10)
    clip = _clip()
    obs, *_ = picture(rng, clip[12])

    class Joints:
        width, height = SIZE

        def to_array(self, names):
            return np.array([obs[INDEX[n]] for n in names])

        def active_mask(self, names):
            return np.array([n != "head" for n in names])

    class Motion:
        positions = clip

    fit = fit_camera(Joints(), Motion(), check_swap=False)
    ref = fit_camera(obs, clip, SIZE, active=[n != "head" for n in JOINTS], check_swap=False)
    assert "head" not in fit.joints_used
    np.testing.assert_allclose(fit.P, ref.P)
    sub = ("pelvis", "neck", "head", "l_wrist", "r_wrist", "l_ankle", "r_ankle")
    fit = fit_camera(Joints(), Motion(), names=sub, check_swap=False)
    assert set(fit.reprojected) == set(sub)


def test_real_joints2d_if_available():
    joints = pytest.importorskip("charanim.joints")
    rng = np.random.default_rng(13)
    clip = _clip()
    obs, *_ = picture(rng, clip[40])
    j2d = joints.Joints2D(
        width=SIZE[0],
        height=SIZE[1],
        joints={n: (float(x), float(y)) for n, (x, y) in zip(JOINTS, obs, strict=True)},
        inactive=frozenset({"head"}),
    )
    fit = fit_camera(j2d, clip, check_swap=False)
    assert "head" not in fit.joints_used


def _good():
    clip = _clip()
    obs = project(random_camera(np.random.default_rng(0), clip[0])[0], clip[0])
    return obs, clip


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"joints_2d": np.zeros((15, 2))}, r"joints_2d must have shape \(16, 2\) for 16 names"),
        ({"poses": np.zeros((3, 15, 3))}, r"poses must have shape \(F, 16, 3\) or \(16, 3\)"),
        ({"poses": np.zeros((0, 16, 3))}, r"poses must have shape \(F, 16, 3\)"),
        ({"poses": "nan"}, r"poses contains NaN or inf"),
        ({"poses": np.ones((2, 16, 3))}, r"poses are degenerate: the used joints coincide"),
        ({"image_size": None}, r"image_size is required"),
        ({"image_size": (640,)}, r"image_size must be \(width, height\) >= 1 pixel"),
        ({"image_size": (0, 480)}, r"image_size must be \(width, height\) >= 1 pixel"),
        ({"image_size": ("a", "b")}, r"image_size must be \(width, height\)"),
        ({"joints_2d": "three"}, r"joints_2d: need at least 4 usable joints .* got 3"),
        ({"active": JOINTS[:3]}, r"joints_2d: need at least 4 usable joints .* got 3"),
        ({"joints_2d": "line"}, r"joints_2d are collinear or coincident"),
        ({"joints_2d": "point"}, r"joints_2d are collinear or coincident"),
        ({"active": ["elbow"]}, r"active names unknown joints: \['elbow'\]"),
        ({"active": [True] * 3}, r"active must be a \(16,\) bool mask or a collection of joint"),
        ({"active": "pelvis"}, r"active must be a \(16,\) bool mask or a collection"),
        ({"fov_deg": 0.0}, r"fov_deg must be in \(0, 180\) degrees, got 0.0"),
        ({"fov_deg": 180.0}, r"fov_deg must be in \(0, 180\) degrees"),
        ({"loss": "cauchy"}, r"loss must be one of \('linear', 'huber', 'soft_l1'\), got 'cauchy'"),
        ({"loss_scale_px": -1.0}, r"loss_scale_px must be positive, got -1.0"),
        ({"yaw_starts": 0}, r"yaw_starts must be a positive integer, got 0"),
        ({"yaw_starts": 2.5}, r"yaw_starts must be a positive integer, got 2.5"),
        ({"max_iter": 0}, r"max_iter must be a positive integer, got 0"),
        ({"focal_prior": -0.5}, r"focal_prior must be a finite number >= 0, got -0.5"),
        ({"focal_prior": np.nan}, r"focal_prior must be a finite number >= 0, got nan"),
        ({"focal_prior": "strong"}, r"focal_prior must be a finite number >= 0, got 'strong'"),
        ({"names": "pelvis"}, r"names must be a sequence of joint names, not a string"),
        ({"names": ()}, r"names must be a non-empty sequence of joint names"),
        ({"names": ("pelvis",) * 16}, r"names must not repeat a joint"),
    ],
)
def test_bad_input_raises_input_error(change, message):
    obs, clip = _good()
    args = {"joints_2d": obs, "poses": clip[:10], "image_size": SIZE}
    args.update(change)
    if isinstance(args["poses"], str):
        args["poses"] = clip[:10].copy()
        args["poses"][3, 2, 1] = np.nan
    if isinstance(args["joints_2d"], str):
        kind = args["joints_2d"]
        args["joints_2d"] = obs.copy()
        if kind == "three":
            args["joints_2d"][3:] = np.nan
        elif kind == "line":
            t = np.linspace(0, 1, 16)[:, None]
            args["joints_2d"] = [100.0, 50.0] + t * [10.0, 300.0]
        else:
            args["joints_2d"][:] = [320.0, 240.0]
    with pytest.raises(InputError, match=message):
        fit_camera(args.pop("joints_2d"), args.pop("poses"), args.pop("image_size"), **args)


def test_motion_with_non_canonical_names_is_rejected():
    class Motion:
        positions = np.zeros((2, 16, 3))

    with pytest.raises(InputError, match=r"poses: a Motion holds canonical joints only"):
        fit_camera(np.zeros((4, 2)), Motion(), SIZE, names=("pelvis", "neck", "head", "l_toe"))
