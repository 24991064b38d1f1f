"""The fidelity benchmark's regression guard: two small ground-truth cases through the real
commands (``charanim fit``, ``prepare``, ``animate --deformer asap|arap``), with floors on the
camera recovery and the silhouette IoU that the current code clears with margin.

The full grid is ``python benches/bench_fidelity.py`` (docs/fidelity.md).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from charanim.data import motion_path
from charanim.fidelity.metrics import camera_error, coverage, iou
from charanim.fidelity.runner import (
    Case,
    cli,
    load_clip,
    noisy_joints,
    read_frames,
    run_case,
    write_inputs,
)
from charanim.fidelity.scene import View, make_scene

SIZE = (200, 250)
JACKS = Case(
    str(motion_path("jumping_jacks_cmu14")), View(yaw_deg=0.0, size=SIZE), n_frames=6, seconds=1.5
)
#: With its root motion kept (``--root-motion keep``; by default the view would follow the
#: figure): the walker comes nearer the camera, which ASAP's scaled targets follow and ARAP's
#: rest-size triangles cannot.
ZOMBIE = Case(
    str(motion_path("zombie_walk_fair")),
    View(yaw_deg=45.0, size=SIZE),
    n_frames=6,
    seconds=1.5,
    in_place=False,
    root_motion="keep",
)

#: Mean IoU floors over the frames after the start frame. Measured when written:
#: jumping jacks from the front (pelvis pinned) ASAP 0.910, ARAP 0.915, baseline 0.484; the
#: zombie walk at 45° (root motion) ASAP 0.897, ARAP 0.843, baseline 0.536.
ASAP_FLOOR = 0.85
ARAP_FLOOR = 0.78
#: ASAP must beat the do-nothing baseline by this much (measured: 0.43 and 0.36) ...
OVER_BASELINE = 0.25
#: ... and ARAP on the zombie walk, whose figure grows as it walks towards the camera
#: (measured: +0.054).
ZOMBIE_ASAP_OVER_ARAP = 0.02


@pytest.fixture(scope="module", params=[JACKS, ZOMBIE], ids=["jacks_front", "zombie_45"])
def measured(request, tmp_path_factory):
    case = request.param
    folder = tmp_path_factory.mktemp("fidelity")
    return case, run_case(case, workdir=folder, backend="cpu"), folder


def test_the_commands_recover_the_truth_camera_and_start_frame(measured):
    _, result, _ = measured
    assert result.error is None
    cam = result.camera
    assert cam.start_frame == cam.true_start_frame
    assert cam.pose_error == 0.0
    assert cam.rms_px < 0.05  # exact joints: measured ~1e-12 px
    assert cam.truth_px < 0.05
    assert cam.rotation_deg < 0.05
    assert cam.centre_error < 1e-3
    assert cam.fov_deg == pytest.approx(cam.true_fov_deg, abs=0.05)


def test_silhouettes_follow_the_truth_with_margin(measured):
    case, result, _ = measured
    asap, arap, base = (result.mean_iou(m) for m in ("asap", "arap", "baseline"))
    assert asap > ASAP_FLOOR, result.iou
    assert arap > ARAP_FLOOR, result.iou
    assert asap > base + OVER_BASELINE, result.iou
    # The start frame is the picture itself: only the template's fit to the mask is lost.
    assert result.iou["asap"][0] > 0.9
    if case is ZOMBIE:
        assert asap > arap + ZOMBIE_ASAP_OVER_ARAP, result.iou


def test_a_wrong_truth_scores_far_below_the_floor(measured):
    # The guard can fail: the same rendered frames against the truth of a camera turned by
    # 30°, or of the clip's frames in another order, score well under the floor.
    case, result, folder = measured
    motion = load_clip(case.clip)
    rendered = coverage(read_frames(folder / "asap"))
    frames = case.frames(motion)
    turned = View(yaw_deg=case.view.yaw_deg + 30.0, size=SIZE)
    wrong_camera = make_scene(motion, frames, turned, in_place=case.in_place).silhouettes
    shuffled = frames.copy()
    shuffled[1:] = frames[1:][::-1] + (frames[1] - frames[0]) // 2
    wrong_order = make_scene(motion, shuffled, case.view, in_place=case.in_place).silhouettes
    right = result.mean_iou("asap")
    for wrong in (wrong_camera, wrong_order):
        score = float(np.mean(iou(rendered, wrong)[1:]))
        assert score < ASAP_FLOOR - 0.08, score
        assert score < right - 0.1, (score, right)


def test_noisy_joints_still_give_a_close_camera(tmp_path):
    # 1.5 % of the figure's height of noise per coordinate (~3 px here): the fit keeps a
    # start pose within 2 % of the height and the camera within a few degrees.
    # Measured: pose error 0 (the true frame), rotation 1.7°, truth reprojection 1.2 px, fit
    # RMS 2.5 px against 2.8 px of noise, field of view 17.7° for 20°.
    case = Case(str(motion_path("jumping_jacks_cmu14")), View(yaw_deg=45.0, size=SIZE), noise=0.015)
    motion = load_clip(case.clip)
    scene = make_scene(motion, case.frames(motion), case.view)
    joints, noise_px = noisy_joints(scene, case.noise, case.seed)
    assert noise_px > 2.0
    picture, _, jfile = write_inputs(scene, tmp_path, joints)
    code, out, err = cli(["fit", picture, "--joints", jfile, "--motion", case.clip, "--json"])
    assert code == 0, err
    cam = camera_error(
        json.loads(out), motion.positions, scene.start_frame, scene.camera, motion.height()
    )
    assert cam.pose_error < 0.02
    assert cam.rotation_deg < 8.0
    assert cam.truth_px < 5.0
    assert cam.rms_px < 2.0 * noise_px
