"""Draw the stylised skeleton over a picture (the ``charanim fit --overlay`` picture)."""

from __future__ import annotations

import numpy as np

from charanim.errors import ImageError, JointsError
from charanim.joints.model import Joints2D
from charanim.skeleton import PARENT

_SHIFT = 4  # OpenCV fixed-point bits: joints are drawn at 1/16 pixel precision
_ONE = 1 << _SHIFT


def _side(name: str) -> str:
    return name[0] if name[:2] in ("l_", "r_") else "c"


def _fixed(xy: tuple[float, float]) -> tuple[int, int]:
    return round(xy[0] * _ONE), round(xy[1] * _ONE)


def draw_joints(
    image: np.ndarray,
    joints: Joints2D,
    *,
    color_left: tuple[int, ...] = (230, 60, 60),
    color_right: tuple[int, ...] = (40, 120, 255),
    color_centre: tuple[int, ...] = (250, 210, 40),
    labels: bool = True,
) -> np.ndarray:
    """Draw ``joints`` and the bones between them over a copy of ``image``.

    Each placed joint is joined to its nearest placed ancestor in
    :data:`charanim.skeleton.PARENT` (so a missing ``spine`` joins ``neck`` to ``pelvis``).
    A bone takes the colour of its child's side: the character's left, right, or the centre
    line. Active joints are filled discs, inactive ones rings. Lines are antialiased; their
    width, the discs and the labels scale with the figure's extent (at least a quarter of the
    picture's larger side). Labels are put on the outer side of each joint.

    Parameters
    ----------
    image : (H, W, 3) or (H, W, 4) uint8 array
        The picture; colours are taken in its channel order (RGB for pictures read with
        Pillow). It is not modified.
    joints : Joints2D
        Joints placed on a ``W`` x ``H`` picture.
    color_left, color_right, color_centre : tuple of int
        Colours (3 values; a 4th, alpha, is added as 255 for 4-channel pictures).
    labels : bool
        Write each joint's name beside it.

    Returns
    -------
    (H, W, 3) or (H, W, 4) uint8 array
        The drawing, the same shape as ``image``.

    Raises
    ------
    ImageError
        If ``image`` is not an (H, W, 3|4) uint8 array.
    JointsError
        If ``joints`` were placed on a picture of a different size.
    """
    import cv2  # here, so that `import charanim` does not load OpenCV

    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise ImageError("draw_joints: image must be a uint8 numpy array")
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ImageError(f"draw_joints: image must be (H, W, 3) or (H, W, 4), got {image.shape}")
    height, width = image.shape[:2]
    if (joints.width, joints.height) != (width, height):
        raise JointsError(
            f"draw_joints: joints are for a {joints.width}x{joints.height} picture, "
            f"the image is {width}x{height}"
        )
    channels = image.shape[2]

    def colour(c: tuple[int, ...]) -> tuple[int, ...]:
        c = tuple(int(v) for v in c[:3])
        return c + (255,) * (channels - 3)

    colours = {"l": colour(color_left), "r": colour(color_right), "c": colour(color_centre)}
    outline = colour((20, 20, 20))
    out = np.ascontiguousarray(image).copy()
    points = joints.joints
    if not points:
        return out
    # Size the marks by the figure, so that a small person in a wide picture stays readable,
    # but never below a quarter of the picture nor above the whole of it.
    pts = np.array(list(points.values()))
    extent = float(np.max(pts.max(axis=0) - pts.min(axis=0)))
    size = min(max(width, height), max(extent, 0.25 * max(width, height)))
    thickness = max(1, round(size / 250))
    radius = max(2, round(size / 110))
    font_scale = max(0.35, size / 1000)
    font_thickness = max(1, round(size / 500))
    centre_x = float(np.median(pts[:, 0]))

    for name, xy in points.items():
        parent = PARENT[name]
        while parent is not None and parent not in points:
            parent = PARENT[parent]
        if parent is not None:
            a, b = _fixed(points[parent]), _fixed(xy)
            cv2.line(out, a, b, outline, thickness + 2, cv2.LINE_AA, _SHIFT)
            cv2.line(out, a, b, colours[_side(name)], thickness, cv2.LINE_AA, _SHIFT)
    for name, xy in points.items():
        centre, c = _fixed(xy), colours[_side(name)]
        r = radius * _ONE
        if name in joints.inactive:
            cv2.circle(out, centre, r, outline, thickness + 2, cv2.LINE_AA, _SHIFT)
            cv2.circle(out, centre, r, c, thickness, cv2.LINE_AA, _SHIFT)
        else:
            cv2.circle(out, centre, r + _ONE, outline, -1, cv2.LINE_AA, _SHIFT)
            cv2.circle(out, centre, r, c, -1, cv2.LINE_AA, _SHIFT)
    if labels:
        font = cv2.FONT_HERSHEY_SIMPLEX
        for name, (x, y) in points.items():
            # Side joints' labels go outward, away from the body's centre line, where they
            # overlap least; centre joints' labels go to the right.
            (w, _), _ = cv2.getTextSize(name, font, font_scale, font_thickness)
            left = _side(name) != "c" and x < centre_x - radius
            tx = x - 1.5 * radius - w if left else x + 1.5 * radius
            org = (round(min(max(tx, 0.0), width - w)), round(y - 0.5 * radius))
            cv2.putText(out, name, org, font, font_scale, outline, font_thickness + 2, cv2.LINE_AA)
            cv2.putText(
                out, name, org, font, font_scale, colours[_side(name)], font_thickness, cv2.LINE_AA
            )
    return out


__all__ = ["draw_joints"]
