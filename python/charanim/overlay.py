"""The fit overlay (the paper's Fig. 2): the user's joints and the re-projected start pose.

Drawn over the picture: the clip's best-matching pose projected by the fitted camera
(white), a red line from each placed joint to where the fitted pose puts it, the
placed joints in their side colours on top, and a caption with the start frame and
the RMS reprojection error.
"""

from __future__ import annotations

import cv2
import numpy as np

from charanim.camera import CameraFit
from charanim.joints import Joints2D, draw_joints

#: Small pictures are enlarged so that labels stay legible (longer side at least this).
MIN_OVERLAY_SIDE = 900


def fit_overlay(picture: np.ndarray, joints: Joints2D, fit: CameraFit) -> np.ndarray:
    """Draw the fit over the picture.

    Parameters
    ----------
    picture : (H, W, 3) or (H, W, 4) uint8 array
        The picture the joints were placed on (RGB(A)); transparent parts are shown
        over a light checkerboard.
    joints : Joints2D
        The user's joints.
    fit : CameraFit
        The camera fit of those joints.

    Returns
    -------
    (H', W', 3) uint8 array
        The overlay, enlarged by an integer factor for small pictures.
    """
    h, w = picture.shape[:2]
    rgb = _flatten(picture)
    scale = max(1, int(np.ceil(MIN_OVERLAY_SIDE / max(w, h))))
    if scale > 1:
        rgb = cv2.resize(rgb, (w * scale, h * scale), interpolation=cv2.INTER_CUBIC)
    # Dim the picture a little so the drawing reads on busy photos.
    rgb = (rgb.astype(np.float32) * 0.75).astype(np.uint8)

    def up(xy: tuple[float, float]) -> tuple[float, float]:
        # Pixel centres sit at integers: pixel i spans [i - 0.5, i + 0.5].
        return ((xy[0] + 0.5) * scale - 0.5, (xy[1] + 0.5) * scale - 0.5)

    big_w, big_h = w * scale, h * scale
    placed = {k: up(v) for k, v in joints.joints.items()}
    user = Joints2D(big_w, big_h, placed, joints.inactive)
    margin = 0.45 * max(big_w, big_h)
    fitted = {
        k: up(v)
        for k, v in fit.reprojected.items()
        if -margin < up(v)[0] < big_w + margin and -margin < up(v)[1] < big_h + margin
    }
    pose = Joints2D(big_w, big_h, fitted, frozenset())
    white = (245, 245, 245)
    out = draw_joints(
        rgb, pose, color_left=white, color_right=white, color_centre=white, labels=False
    )
    thickness = max(1, round(max(big_w, big_h) / 500))
    for name, xy in placed.items():
        if name in fitted and name in fit.per_joint_px:
            a = tuple(round(float(v) * 16) for v in xy)
            b = tuple(round(float(v) * 16) for v in fitted[name])
            cv2.line(out, a, b, (255, 40, 40), thickness, cv2.LINE_AA, 4)
    out = draw_joints(out, user)
    caption = (
        f"start frame {fit.start_frame}   RMS {fit.rms_px:.1f} px   "
        f"fov {fit.fov_deg:.0f} deg" + ("" if fit.converged else "   NOT CONVERGED")
    )
    font, font_scale = cv2.FONT_HERSHEY_SIMPLEX, max(0.5, max(big_w, big_h) / 1600)
    weight = max(1, round(font_scale * 1.5))
    (tw, th), base = cv2.getTextSize(caption, font, font_scale, weight)
    bar = min(big_h, th + base + 12)
    out[:bar, : min(big_w, tw + 16)] = (out[:bar, : min(big_w, tw + 16)] * 0.3).astype(np.uint8)
    cv2.putText(out, caption, (8, th + 6), font, font_scale, (255, 255, 255), weight, cv2.LINE_AA)
    return out


def _flatten(picture: np.ndarray) -> np.ndarray:
    """Composite an RGBA picture over a light checkerboard; RGB passes through."""
    if picture.shape[2] == 3:
        return np.ascontiguousarray(picture)
    h, w = picture.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    checker = np.where(((yy // 16) + (xx // 16)) % 2 == 0, 235, 205).astype(np.float32)
    alpha = picture[..., 3:4].astype(np.float32) / 255.0
    out = picture[..., :3].astype(np.float32) * alpha + checker[..., None] * (1.0 - alpha)
    return np.ascontiguousarray(np.clip(out + 0.5, 0, 255).astype(np.uint8))


__all__ = ["MIN_OVERLAY_SIDE", "fit_overlay"]
