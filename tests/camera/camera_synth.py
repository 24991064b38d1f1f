"""Random plausible cameras for the camera tests."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from charanim.camera import project
from charanim.skeleton import MIRROR


def look_at(eye, target, roll=0.0):
    """World-to-camera R (camera +z forward, +y down the picture) for a camera at ``eye``."""
    eye = np.asarray(eye, float)
    fwd = np.asarray(target, float) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    R = np.stack([right, down, fwd])
    c, s = np.cos(roll), np.sin(roll)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ R


def random_camera(rng, pose, width=640, height=480, yaw=None):
    """A plausible camera for ``pose (J, 3)``: any yaw, pitch within ±30°, small roll,
    horizontal FOV 20–60°, the figure filling 40–80 % of the picture height.

    Returns ``(P, info)`` with info holding yaw, pitch, roll, fov and the camera centre.
    """
    yaw = rng.uniform(0, 2 * np.pi) if yaw is None else yaw
    pitch = np.radians(rng.uniform(-30, 30))
    roll = np.radians(rng.uniform(-5, 5))
    fov = rng.uniform(20, 60)
    fill = rng.uniform(0.4, 0.8)
    centre = 0.5 * (pose.min(0) + pose.max(0))
    h3 = pose[:, 1].max() - pose[:, 1].min()
    delta = width / (2 * np.tan(np.radians(fov) / 2))
    dist = delta * h3 / (fill * height) + 0.3 * h3
    dirn = np.array([np.sin(yaw) * np.cos(pitch), np.sin(pitch), np.cos(yaw) * np.cos(pitch)])
    eye = centre + dist * dirn
    target = centre + rng.uniform(-0.1, 0.1, 3) * h3
    R = look_at(eye, target, roll)
    K = np.array([[delta, 0, (width - 1) / 2], [0, delta, (height - 1) / 2], [0, 0, 1]])
    P = K @ np.hstack([R, -(R @ eye)[:, None]])
    return P, {"yaw": yaw, "pitch": pitch, "roll": roll, "fov": fov, "C": eye, "K": K, "R": R}


MOTIONS = Path(__file__).resolve().parents[2] / "python/charanim/data/motions"


@functools.cache
def clips(step: int = 4) -> dict[str, np.ndarray]:
    """Every bundled clip's (F, 16, 3) positions, every ``step``-th frame."""
    from charanim.motion import load_motion

    return {p.stem: load_motion(p).positions[::step] for p in sorted(MOTIONS.glob("*.bvh"))}


def picture(rng, pose, noise_frac=None, width=640, height=480, yaw=None):
    """``pose`` seen by :func:`random_camera` with Gaussian pixel noise of ``noise_frac``
    (default 1–3 %) of the figure's pixel height per coordinate.

    Returns ``(obs (J, 2), P, noise_rms, fig_px)``; ``noise_rms`` is the RMS over joints of the
    noise vectors' length.
    """
    P, _ = random_camera(rng, pose, width, height, yaw=yaw)
    x = project(P, pose)
    fig_px = float(np.ptp(x[:, 1]))
    frac = rng.uniform(0.01, 0.03) if noise_frac is None else noise_frac
    noise = rng.normal(size=x.shape) * frac * fig_px
    return x + noise, P, float(np.sqrt(np.mean(np.sum(noise**2, axis=1)))), fig_px


def pose_error(a, b):
    """Mean joint distance between poses ``a`` and ``b`` (J, 3) after removing translation,
    as a fraction of ``b``'s height."""
    d = (a - a.mean(0)) - (b - b.mean(0))
    return float(np.mean(np.linalg.norm(d, axis=1)) / np.ptp(b[:, 1]))


def mirror_distance(pose, clip):
    """How far the mirror image of ``pose`` (left and right exchanged) is from every frame of
    ``clip`` after the best rigid alignment: mean joint distance / height, minimised over the
    clip. Under (weak) perspective a picture with left and right swapped is explained by the
    mirror pose under another camera, so a swap is distinguishable only when this is large."""
    m = pose[list(MIRROR)] * [-1.0, 1.0, 1.0]
    m = m - m.mean(0)
    c = clip - clip.mean(1, keepdims=True)
    U, _, Vt = np.linalg.svd(np.einsum("fji,jk->fik", c, m))
    D = np.ones((len(clip), 3))
    D[:, 2] = np.sign(np.linalg.det(U @ Vt))
    R = np.einsum("fij,fj,fjk->fik", U, D, Vt)
    dist = np.mean(np.linalg.norm(m @ R.transpose(0, 2, 1) - c, axis=2), axis=1)
    return float(dist.min() / np.ptp(pose[:, 1]))
