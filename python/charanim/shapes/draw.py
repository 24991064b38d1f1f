"""Debug pictures of a fitted shape: the mesh over the picture, the silhouette (paper §6)."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from charanim.errors import InputError
from charanim.shapes.fit import FittedShape

__all__ = ["LAYER_COLOURS", "draw_mesh", "draw_silhouette"]

#: RGB colour of each layer's edges, layer 0 (foremost) first.
LAYER_COLOURS: tuple[tuple[int, int, int], ...] = (
    (0, 230, 255),
    (255, 220, 40),
    (90, 240, 90),
    (255, 80, 220),
    (255, 90, 60),
)


def _rgb(picture: NDArray[np.uint8]) -> NDArray[np.uint8]:
    pic = np.asarray(picture)
    if pic.shape[2] == 4:
        a = pic[..., 3:4].astype(np.float32) / 255.0
        return (pic[..., :3] * a + 255 * (1 - a)).astype(np.uint8)
    return np.ascontiguousarray(pic[..., :3])


def draw_mesh(
    picture: NDArray[np.uint8],
    shape: FittedShape,
    *,
    vertices: str = "rest",
    max_side: int | None = 800,
) -> NDArray[np.uint8]:
    """Draw a fitted shape's triangles over the picture, each layer in its colour.

    Parameters
    ----------
    picture : (H, W, 3|4) uint8 array
    shape : FittedShape
    vertices : {"rest", "fitted", "template", "start"}
        Which vertex set to draw: T' (default), D, T or T_o.
    max_side : int or None
        Downscale the result so its longer side is at most this.

    Returns
    -------
    (H', W', 3) uint8 array
        Layers drawn back to front, each with its outline drawn thick (T' and T_o only);
        the joints as white dots.
    """
    if vertices not in ("rest", "fitted", "template", "start"):
        raise InputError(f"vertices must be rest, fitted, template or start, got {vertices!r}")
    v = {
        "rest": shape.rest_vertices,
        "fitted": shape.fitted_vertices,
        "template": shape.template_vertices,
        "start": shape.start_vertices,
    }[vertices]
    before = vertices in ("fitted", "template")
    triangles = shape.template_triangles if before else shape.triangles
    layer_of = shape.template_triangle_layer if before else shape.triangle_layer
    img = (_rgb(picture).astype(np.float32) * 0.7).astype(np.uint8)
    h, w = img.shape[:2]
    scale = 1.0 if max_side is None else min(1.0, max_side / max(h, w))
    if scale < 1.0:
        img = cv2.resize(img, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    img = np.ascontiguousarray(img)
    p = (v + 0.5) * scale - 0.5
    for k in reversed(range(shape.n_layers)):
        tri = triangles[layer_of == k]
        edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
        edges = np.unique(np.sort(edges, axis=1), axis=0)
        seg = np.round(p[edges] * 16).astype(np.int32)  # (E, 2, 2)
        colour = LAYER_COLOURS[k % len(LAYER_COLOURS)]
        cv2.polylines(img, seg, False, colour, 1, cv2.LINE_AA, 4)
        if not before:
            ring = np.round(p[shape.outline[k]] * 16).astype(np.int32)[None]
            cv2.polylines(img, ring, True, colour, 2, cv2.LINE_AA, 4)
    dots = np.round((shape.joints + 0.5) * scale - 0.5).astype(np.int32)
    r = max(2, round(3 * max(h, w) * scale / 800))
    for x, y in dots.tolist():  # the 16 joints
        cv2.circle(img, (x, y), r, (255, 255, 255), -1, cv2.LINE_AA)
    return img


def draw_silhouette(
    picture: NDArray[np.uint8], shape: FittedShape, *, max_side: int | None = 800
) -> NDArray[np.uint8]:
    """The silhouette used for snapping, tinted over the picture, with T''s outline.

    Parameters
    ----------
    picture : (H, W, 3|4) uint8 array
    shape : FittedShape
    max_side : int or None

    Returns
    -------
    (H', W', 3) uint8 array
    """
    img = _rgb(picture).astype(np.float32)
    s = shape.silhouette[..., None]
    tint = np.array([255.0, 80.0, 200.0])
    img = img * (1 - 0.45 * s) + tint * 0.45 * s
    img = np.clip(img, 0, 255).astype(np.uint8)
    h, w = img.shape[:2]
    scale = 1.0 if max_side is None else min(1.0, max_side / max(h, w))
    if scale < 1.0:
        img = cv2.resize(img, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    img = np.ascontiguousarray(img)
    p = (shape.rest_vertices + 0.5) * scale - 0.5
    for k in range(shape.n_layers):
        ring = np.round(p[shape.outline[k]] * 16).astype(np.int32)[None]
        cv2.polylines(img, ring, True, LAYER_COLOURS[k % len(LAYER_COLOURS)], 1, cv2.LINE_AA, 4)
    return img
