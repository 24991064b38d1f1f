"""The ``charanim`` command end to end on bundled data (the README's first command)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from charanim.cli import main
from charanim.image import read_image

JSON_KEYS = {
    "start_frame",
    "P",
    "K",
    "R",
    "C",
    "focal_factor",
    "rms_px",
    "converged",
    "per_joint_px",
    "reprojected",
}


def _fit_json(capsys, *argv: str) -> dict:
    assert main(["fit", *argv, "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1, "--json prints exactly one JSON object on one line"
    return json.loads(out)


def test_fit_json_contract(capsys):
    # jump_fair has poses close to the drawing's spread legs; zombie_walk_fair has none (its
    # best plausible camera leaves 48 px, 8 % of the picture).
    doc = _fit_json(capsys, "ad_char1", "--motion", "jump_fair")
    assert doc.keys() >= JSON_KEYS
    P, K, R, C = (np.asarray(doc[k], float) for k in ("P", "K", "R", "C"))
    assert P.shape == (3, 4) and K.shape == (3, 3) and R.shape == (3, 3) and C.shape == (3,)
    # P = K R [I | -C], R a proper rotation.
    np.testing.assert_allclose(P, K @ R @ np.hstack([np.eye(3), -C[:, None]]), atol=1e-8)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert 0 <= doc["start_frame"] < doc["n_frames"] == 654
    assert set(doc["reprojected"]) >= {"pelvis", "head", "l_wrist", "r_ankle"}
    assert doc["converged"] is True
    # A plausible camera: the field of view across the picture's longer side (602 px) within
    # 8-80 degrees (the focal prior's default is on).
    assert doc["focal_prior"] > 0
    long_fov = 2 * np.degrees(np.arctan(602 / 2 / K[1, 1]))
    assert 8 < long_fov < 80
    # A child's drawing matches a real pose only roughly, but the fitted camera puts the joints
    # within 6 % of the 602-pixel-high picture (27.5 px); the same camera turned 17 degrees
    # about the figure already leaves 43 px.
    assert doc["rms_px"] < 0.06 * 602
    assert set(doc["per_joint_px"]) <= set(doc["reprojected"])


def test_fit_overlay_written(tmp_path, capsys):
    out = tmp_path / "fit.png"
    assert main(["fit", "ad_char2", "--motion", "jumping_jacks_cmu14", "--overlay", str(out)]) == 0
    text = capsys.readouterr().out
    assert "start pose: frame" in text and "RMS" in text
    img = read_image(out)
    assert min(img.shape[:2]) >= 392
    # The red error lines and coloured joints are drawn: some strongly red pixels exist.
    red = (img[..., 0] > 200) & (img[..., 1] < 80) & (img[..., 2] < 80)
    assert red.sum() > 20


def test_fit_fixed_fov_and_inactive(capsys):
    doc = _fit_json(
        capsys, "ad_char4", "--motion", "jump_fair", "--fov", "40", "--inactive", "r_wrist"
    )
    K = np.asarray(doc["K"])
    # The paper's K (§5, eq. 2): focal length = width / (2 tan(phi / 2)), phi fixed by --fov.
    assert K[0, 0] == pytest.approx(216 / (2 * np.tan(np.radians(40) / 2)), rel=1e-9)
    assert K[1, 1] == pytest.approx(K[0, 0])
    assert (K[0, 2], K[1, 2]) == pytest.approx(((216 - 1) / 2, (475 - 1) / 2))
    assert "r_wrist" not in doc["per_joint_px"]
    assert "r_wrist" in doc["reprojected"]


def test_fit_errors_are_messages_not_tracebacks(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "none.png"), "--motion", "walk_cmu131_01"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("charanim: error: ") and "none.png: no such picture file" in err
    assert main(["fit", "ad_char1", "--motion", "nosuchclip"]) == 2
    assert "nosuchclip" in capsys.readouterr().err
    assert main(["fit", "ad_char1", "--motion", "walk_cmu131_01", "--inactive", "tail"]) == 2
    assert "--inactive: unknown joint(s) tail" in capsys.readouterr().err


def test_console_script_installed():
    proc = subprocess.run(
        [sys.executable, "-m", "charanim.cli", "data"], capture_output=True, text=True, check=True
    )
    assert "zombie_walk_fair" in proc.stdout and "ad_char1" in proc.stdout


def test_python_dash_m_charanim_runs_the_command():
    proc = subprocess.run(
        [sys.executable, "-m", "charanim", "data"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert "jumping_jacks_cmu14" in proc.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "charanim", "fit", "nowhere.png"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
