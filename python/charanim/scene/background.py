"""A scene's background: a picture, a colour, or nothing (a transparent scene)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from charanim.errors import InputError

__all__ = ["check_size", "parse_colour", "scene_background"]


def parse_colour(value: Any) -> tuple[int, int, int, int] | None:
    """An RGBA colour from a name (``"white"``, ``"skyblue"``), ``"#rrggbb[aa]"`` or an
    ``(r, g, b[, a])`` of 0-255 integers; None when ``value`` is none of these."""
    if isinstance(value, str):
        from PIL import ImageColor

        try:
            rgb = ImageColor.getrgb(value.strip())
        except ValueError:
            return None
        return (*rgb, 255)[:4] if len(rgb) == 3 else tuple(rgb)  # type: ignore[return-value]
    if (
        isinstance(value, tuple | list)
        and len(value) in (3, 4)
        and all(
            isinstance(v, int | np.integer) and not isinstance(v, bool) and 0 <= v <= 255
            for v in value
        )
    ):
        c = [int(v) for v in value]
        return (c[0], c[1], c[2], c[3] if len(c) == 4 else 255)
    return None


def check_size(size: Any) -> tuple[int, int] | None:
    """A scene size ``(width, height)``, or None."""
    from charanim.render import MAX_SIDE

    if size is None:
        return None
    if (
        not isinstance(size, tuple | list)
        or len(size) != 2
        or not all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in size)
    ):
        raise InputError(f"size must be (width, height) integers, got {size!r}")
    w, h = int(size[0]), int(size[1])
    if not (0 < w <= MAX_SIDE and 0 < h <= MAX_SIDE):
        raise InputError(f"size {w}x{h}: each side must be 1 to {MAX_SIDE} pixels")
    return (w, h)


def scene_background(value: Any, size: tuple[int, int] | None) -> NDArray[np.uint8]:
    """The background as an (H, W, 4) uint8 picture of the scene's size."""
    from charanim.character import Character

    picture: np.ndarray | None = None
    colour = None
    if value is None:
        colour = (0, 0, 0, 0)
    elif isinstance(value, Character):
        picture = np.asarray(value.background)
    elif isinstance(value, str | os.PathLike) and Path(value).is_file():
        from charanim.image import read_image

        picture = read_image(value)
    elif isinstance(value, str | tuple | list):
        colour = parse_colour(value)
        if colour is None:
            raise InputError(
                f"background {value!r} is neither a picture file nor a colour (a name such as "
                "'white', '#rrggbb' or (r, g, b) of 0-255 integers)"
            )
    elif isinstance(value, np.ndarray) or hasattr(value, "convert"):  # an array or PIL image
        arr = np.asarray(value.convert("RGBA") if hasattr(value, "convert") else value)
        if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (3, 4) or 0 in arr.shape:
            raise InputError(
                f"background: expected an (H, W, 3|4) uint8 array, got {arr.dtype} {arr.shape}"
            )
        picture = arr
    else:
        raise InputError(
            "background must be a picture (file, PIL image, array or a Character's), a colour "
            f"or None (transparent), got {type(value).__name__}"
        )
    if picture is None:
        if size is None:
            raise InputError("a colour background needs size=(width, height)")
        w, h = size
        return np.broadcast_to(np.array(colour, np.uint8), (h, w, 4)).copy()
    if picture.shape[2] == 3:
        picture = np.concatenate([picture, np.full((*picture.shape[:2], 1), 255, np.uint8)], 2)
    if size is not None and (picture.shape[1], picture.shape[0]) != size:
        from PIL import Image

        picture = np.asarray(Image.fromarray(picture).resize(size, Image.Resampling.BILINEAR))
    return np.ascontiguousarray(picture, dtype=np.uint8)
