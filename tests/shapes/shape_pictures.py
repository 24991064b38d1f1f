"""A synthetic character with a known silhouette, for the shape-fitting tests.

A 3D pose (Y up, facing +Z, its left towards +X) is seen by a known camera; the picture is
a humanoid of filled capsules and a torso ellipse around the projected joints, with widths
unlike the templates' defaults, over a smoothly textured background.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np
from numpy.typing import NDArray

from charanim.camera import project
from charanim.camera.fit import CameraFit
from charanim.joints import Joints2D
from charanim.skeleton import BONES, INDEX, JOINTS

#: A standing pose, metres, Y up, facing +Z (arms a little away from the body).
POSE = {
    "pelvis": (0.0, 1.0, 0.0),
    "spine": (0.0, 1.25, 0.0),
    "neck": (0.0, 1.5, 0.0),
    "head": (0.0, 1.68, 0.02),
    "l_shoulder": (0.19, 1.46, 0.0),
    "l_elbow": (0.36, 1.22, 0.03),
    "l_wrist": (0.47, 0.98, 0.06),
    "r_shoulder": (-0.19, 1.46, 0.0),
    "r_elbow": (-0.35, 1.21, 0.03),
    "r_wrist": (-0.45, 0.97, 0.06),
    "l_hip": (0.1, 0.96, 0.0),
    "l_knee": (0.15, 0.52, 0.02),
    "l_ankle": (0.18, 0.08, 0.0),
    "r_hip": (-0.1, 0.96, 0.0),
    "r_knee": (-0.15, 0.52, 0.02),
    "r_ankle": (-0.18, 0.08, 0.0),
}

#: The same figure with its arms hanging against the body (the front template's hard case:
#: in the picture the arms overlap the trunk).
POSE_ARMS_DOWN = {
    **POSE,
    "l_elbow": (0.21, 1.2, 0.03),
    "l_wrist": (0.22, 0.95, 0.06),
    "r_elbow": (-0.21, 1.2, 0.03),
    "r_wrist": (-0.22, 0.95, 0.06),
}

#: Half-widths of the drawn parts, as fractions of the figure's pixel height.
WIDTHS = {
    "torso": 0.1,
    "head": 0.07,
    "upper_arm": 0.03,
    "forearm": 0.027,
    "thigh": 0.05,
    "shin": 0.038,
}


class Synthetic(NamedTuple):
    picture: NDArray[np.uint8]
    silhouette: NDArray[np.bool_]
    joints: Joints2D
    fit: CameraFit
    start_pose: NDArray[np.float64]
    true_joints: NDArray[np.float64]


def camera_matrix(
    yaw_deg: float, distance: float = 6.0, focal: float = 900.0, size: tuple[int, int] = (480, 560)
) -> tuple:
    """``(K, R, C, P)`` of a camera at ``yaw_deg`` about +Y, looking at the body."""
    w, h = size
    t = np.radians(yaw_deg)
    C = np.array([distance * np.sin(t), 0.95, distance * np.cos(t)])
    target = np.array([0.0, 0.9, 0.0])
    z = target - C
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    K = np.array([[focal, 0, (w - 1) / 2], [0, focal, (h - 1) / 2], [0, 0, 1.0]])
    P = K @ R @ np.hstack([np.eye(3), -C[:, None]])
    return K, R, C, P


def pose_array(pose: dict | None = None) -> NDArray[np.float64]:
    pose = POSE if pose is None else pose
    return np.array([pose[n] for n in JOINTS], dtype=np.float64)


def draw_figure(joints2d: NDArray[np.float64], size: tuple[int, int]) -> NDArray[np.bool_]:
    """The silhouette of the humanoid around 2D joints (capsules and a torso ellipse)."""
    w, h = size
    j = joints2d
    fig_h = float(j[:, 1].max() - j[:, 1].min())
    img = np.zeros((h, w), np.uint8)

    def cap(a, b, r):
        a16 = tuple(int(v) for v in np.round(a * 16))
        b16 = tuple(int(v) for v in np.round(b * 16))
        cv2.line(img, a16, b16, 255, max(1, round(2 * r)), cv2.LINE_8, 4)
        for p in (a16, b16):
            cv2.circle(img, p, round(r * 16), 255, -1, cv2.LINE_8, 4)

    part = {
        "elbow": "upper_arm",
        "wrist": "forearm",
        "knee": "thigh",
        "ankle": "shin",
        "shoulder": "upper_arm",
        "hip": "thigh",
    }
    for p, c in BONES:
        kind = part.get(c.split("_")[-1])
        if kind:
            cap(j[INDEX[p]], j[INDEX[c]], WIDTHS[kind] * fig_h)
    centre = (j[INDEX["neck"]] + j[INDEX["pelvis"]]) / 2
    half_h = 0.55 * np.linalg.norm(j[INDEX["neck"]] - j[INDEX["pelvis"]]) + 0.04 * fig_h
    cv2.ellipse(
        img,
        tuple(int(v) for v in np.round(centre)),
        (int(WIDTHS["torso"] * fig_h), int(half_h)),
        0,
        0,
        360,
        255,
        -1,
    )
    cap(j[INDEX["neck"]], j[INDEX["head"]], 0.03 * fig_h)
    for k in "lr":  # hands: a little wider than the wrists
        cap(j[INDEX[f"{k}_wrist"]], j[INDEX[f"{k}_wrist"]], 1.3 * WIDTHS["forearm"] * fig_h)
    cv2.circle(
        img, tuple(int(v) for v in np.round(j[INDEX["head"]])), int(WIDTHS["head"] * fig_h), 255, -1
    )
    return img > 0


def make_synthetic(
    seed: int = 0,
    noise_px: float = 2.0,
    yaw_deg: float = 0.0,
    contrast: float = 1.0,
    pose: dict | None = None,
) -> Synthetic:
    """A synthetic picture, its true silhouette, noisy joints and the camera fit (of
    ``pose``, default :data:`POSE`)."""
    rng = np.random.default_rng(seed)
    size = (480, 560)
    X = pose_array(pose)
    _, _, _, P = camera_matrix(yaw_deg, size=size)
    true2d = project(P, X)
    sil = draw_figure(true2d, size)
    w, h = size
    # A smooth, textured background and a figure of another colour, a little textured.
    noise = cv2.GaussianBlur(rng.random((h, w, 3)).astype(np.float32), (0, 0), 6)
    noise = (noise - noise.min()) / (noise.max() - noise.min())
    bg = 60 + 120 * noise * np.array([0.6, 1.0, 0.7], np.float32)
    fg_tex = cv2.GaussianBlur(rng.random((h, w, 3)).astype(np.float32), (0, 0), 3)
    fg = np.array([200, 70, 50], np.float32) * contrast + 40 * fg_tex + bg * (1 - contrast)
    img = np.where(sil[..., None], fg, bg)
    pic = np.dstack([np.clip(img, 0, 255).astype(np.uint8), np.full((h, w), 255, np.uint8)])
    noisy = true2d + rng.normal(0.0, noise_px, true2d.shape)
    joints = Joints2D(
        w, h, {n: (float(x), float(y)) for n, (x, y) in zip(JOINTS, noisy, strict=True)}
    )
    return Synthetic(pic, sil, joints, known_fit(yaw_deg, X, size), X, true2d)


def known_fit(yaw_deg: float, X: NDArray[np.float64], size: tuple[int, int]) -> CameraFit:
    """The CameraFit of the known camera (the tests need no camera fit to agree)."""
    K, R, C, P = camera_matrix(yaw_deg, size=size)
    reproj = project(P, X)
    return CameraFit(
        K=K,
        R=R,
        C=C,
        P=P,
        focal_factor=1.0,
        fov_deg=45.0,
        start_frame=0,
        rms_px=0.0,
        per_joint_px={n: 0.0 for n in JOINTS},
        converged=True,
        iterations=0,
        frame_rms_px=np.zeros(1),
        swap_suspected=False,
        swapped_rms_px=None,
        joints_used=JOINTS,
        reprojected={n: (float(x), float(y)) for n, (x, y) in zip(JOINTS, reproj, strict=True)},
    )
