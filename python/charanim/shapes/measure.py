"""What the template's shape takes from the picture before it is built (paper §6): the
parts' widths measured on the silhouette (:func:`measure_widths`, so the proportions follow
the character), and where the toes point (:func:`toe_offsets`, the feet taken to point
forward in the 3D start pose), kept where the silhouette bears them out
(:func:`supported_toes`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from charanim.shapes.templates import figure_height
from charanim.skeleton import BONES, INDEX

if TYPE_CHECKING:
    from charanim.camera import CameraFit

__all__ = ["TOE_REACH", "TOE_SUPPORT", "measure_widths", "supported_toes", "toe_offsets"]


F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


_PARENT_IDX = np.array([INDEX[p] for p, _ in BONES])
_CHILD_IDX = np.array([INDEX[c] for _, c in BONES])


#: Which bones measure which part's width on the silhouette.
_WIDTH_BONES = {
    "upper_arm": ("l_elbow", "r_elbow"),
    "forearm": ("l_wrist", "r_wrist"),
    "thigh": ("l_knee", "r_knee"),
    "shin": ("l_ankle", "r_ankle"),
    "neck": ("head",),
    "torso": ("spine", "neck"),
}


def measure_widths(
    silhouette: NDArray[np.float32], joints: F64, apart: tuple[str, ...] = ()
) -> dict[str, float]:
    """Part radii measured on the silhouette, as fractions of the figure height.

    The half-width of a part is the median distance to the silhouette's edge along the
    middle half of its bones (the distance transform of the silhouette); the template's
    proportions then follow the character (a child's drawing's thin stick arms or round
    belly). Each is kept within 0.3 to 3 times the default of :data:`PART_RADIUS`.

    Parameters
    ----------
    silhouette : (H, W) float32 array
    joints : (16, 2) float array
    apart : tuple of str
        Arms with a layer of their own (``"l_arm"``, ``"r_arm"``,
        :func:`charanim.shapes.limbs.front_layers`): the trunk is measured on the
        silhouette less their capsules, so an arm pressed against the trunk does not widen
        it (the trunk's outline under the arm then follows the arm's inner edge).

    Returns
    -------
    dict of str to float
    """
    from scipy import ndimage

    from charanim.shapes.templates import PART_RADIUS

    fg = silhouette > 0.5
    edt = ndimage.distance_transform_edt(fg)
    h = figure_height(joints)
    hgt, wid = fg.shape
    t = np.linspace(0.25, 0.75, 11)

    def sample(pts: F64) -> F64:
        ij = np.round(pts).astype(np.int64)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < wid) & (ij[:, 1] >= 0) & (ij[:, 1] < hgt)
        out = np.zeros(len(pts))
        out[ok] = edt[ij[ok, 1], ij[ok, 0]]
        return out

    out: dict[str, float] = {}
    for part, children in _WIDTH_BONES.items():
        bones = [b for b, (_, c) in enumerate(BONES) if c in children]
        a, b = joints[_PARENT_IDX[bones]], joints[_CHILD_IDX[bones]]
        pts = (a[:, None] + t[None, :, None] * (b - a)[:, None]).reshape(-1, 2)
        r = float(np.median(sample(pts))) / h
        out[part] = float(np.clip(r, 0.3 * PART_RADIUS[part], 3.0 * PART_RADIUS[part]))
    head = float(sample(joints[[INDEX["head"]]])[0]) / h
    out["head"] = float(np.clip(head, 0.3 * PART_RADIUS["head"], 3.0 * PART_RADIUS["head"]))
    out["hand"] = out["forearm"] * PART_RADIUS["hand"] / PART_RADIUS["forearm"]
    out["foot"] = out["shin"] * PART_RADIUS["foot"] / PART_RADIUS["shin"]
    arms = [k for k in "lr" if f"{k}_arm" in apart]
    if arms:
        cover = np.zeros(fg.shape, dtype=np.uint8)
        for k in arms:
            for (p, c), part in (
                ((f"{k}_shoulder", f"{k}_elbow"), "upper_arm"),
                ((f"{k}_elbow", f"{k}_wrist"), "forearm"),
            ):
                a16 = np.round(joints[INDEX[p]] * 16).astype(np.int64)
                c16 = np.round(joints[INDEX[c]] * 16).astype(np.int64)
                thick = max(1, round(2 * out[part] * h))
                cv2.line(cover, tuple(map(int, a16)), tuple(map(int, c16)), 1, thick, cv2.LINE_8, 4)
        edt_trunk = ndimage.distance_transform_edt(fg & (cover == 0))
        bones = [b for b, (_, c) in enumerate(BONES) if c in _WIDTH_BONES["torso"]]
        a, b = joints[_PARENT_IDX[bones]], joints[_CHILD_IDX[bones]]
        pts = (a[:, None] + t[None, :, None] * (b - a)[:, None]).reshape(-1, 2)
        ij = np.round(pts).astype(np.int64)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < wid) & (ij[:, 1] >= 0) & (ij[:, 1] < hgt)
        ij = ij[ok]
        d = edt_trunk[ij[:, 1], ij[:, 0]]
        if (d > 0).any():
            r = float(np.median(d[d > 0])) / h
            lo, hi = 0.3 * PART_RADIUS["torso"], 3.0 * PART_RADIUS["torso"]
            out["torso"] = float(np.clip(r, lo, hi))
    return out


#: The toe tip's distance in front of the ankle, as a fraction of the leg (hip to ankle):
#: a foot is ~0.15 of the stature and the leg ~0.47, the ankle a quarter of the way from
#: the heel.
TOE_REACH = 0.24


def toe_offsets(fit: CameraFit, start_pose: ArrayLike) -> dict[str, F64]:
    """Where each toe tip lies from its ankle in the picture, pixels: ``{"l_ankle": (2,),
    "r_ankle": (2,)}`` (see ``toes`` of :func:`~charanim.shapes.templates.build_template`).

    The skeleton has no toes: the foot is taken to point straight forward from the ankle,
    along ``(left hip - right hip) x (neck - pelvis)`` of the 3D start pose, :data:`TOE_REACH`
    of the leg long, and both ends are projected with the fitted camera.
    """
    X = np.asarray(start_pose, dtype=np.float64)
    j = {n: X[INDEX[n]] for n in ("l_hip", "r_hip", "neck", "pelvis")}
    forward = np.cross(j["l_hip"] - j["r_hip"], j["neck"] - j["pelvis"])
    forward = forward / max(float(np.linalg.norm(forward)), 1e-12)
    out = {}
    for side in ("l", "r"):
        hip, knee, ankle = (X[INDEX[f"{side}_{n}"]] for n in ("hip", "knee", "ankle"))
        leg = float(np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee))
        ends = fit.project(np.stack([ankle, ankle + TOE_REACH * leg * forward]))
        out[f"{side}_ankle"] = ends[1] - ends[0]
    return out


#: A toe is kept where at least this share of its foot's axis lies on the silhouette.
TOE_SUPPORT = 0.7


def supported_toes(toes: dict[str, F64], joints: F64, silhouette: ArrayLike) -> dict[str, F64]:
    """The toes of :func:`toe_offsets` that the silhouette bears out.

    A foot's axis from a quarter to two thirds of the way to the toe tip (16 samples; the
    tip itself lies lower than the ankle and may miss) must lie on the silhouette (> 0.5)
    for at least :data:`TOE_SUPPORT` of its samples, else the toe is left out and that foot
    is the plain disc beyond the ankle (a raised or turned foot, a wrong start pose).
    """
    sil = np.asarray(silhouette)
    h, w = sil.shape[:2]
    out = {}
    for name, offset in toes.items():
        pts = joints[INDEX[name]] + np.linspace(0.25, 2 / 3, 16)[:, None] * offset
        xy = np.round(pts).astype(np.int64)
        ok = (xy[:, 0] >= 0) & (xy[:, 0] < w) & (xy[:, 1] >= 0) & (xy[:, 1] < h)
        on = np.zeros(len(pts), dtype=bool)
        on[ok] = sil[xy[ok, 1], xy[ok, 0]] > 0.5
        if on.mean() >= TOE_SUPPORT:
            out[name] = offset
    return out
