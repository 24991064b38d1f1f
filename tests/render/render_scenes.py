"""Scenes for the renderer tests: textured grid meshes built with numpy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image

import charanim
from charanim.errors import NumericalError
from charanim.render import Renderer

PICTURE = (
    Path(charanim.__file__).resolve().parent / "data" / "characters" / "ad_char1" / "texture.png"
)
GOLDEN = Path(__file__).resolve().parent / "golden"


def picture() -> NDArray[np.uint8]:
    """The bundled character picture, (602, 508, 4) straight-alpha RGBA."""
    with Image.open(PICTURE) as im:
        return np.asarray(im.convert("RGBA")).copy()


def grid(
    nx: int, ny: int, rect: tuple[float, float, float, float], tex_size: tuple[int, int]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """An ``nx x ny`` quad grid over ``rect = (x0, y0, x1, y1)`` (output pixels) textured
    with the whole ``tex_size = (w, h)`` texture; returns positions, uvs, triangles."""
    s, t = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1))
    x0, y0, x1, y1 = rect
    pos = np.stack([x0 + s * (x1 - x0), y0 + t * (y1 - y0)], axis=-1).reshape(-1, 2)
    w, h = tex_size
    uv = np.stack([-0.5 + s * w, -0.5 + t * h], axis=-1).reshape(-1, 2)
    a = (np.arange(ny)[:, None] * (nx + 1) + np.arange(nx)[None, :]).ravel()
    tris = np.concatenate(
        [np.stack([a, a + 1, a + nx + 2], 1), np.stack([a, a + nx + 2, a + nx + 1], 1)]
    )
    return pos, uv, tris


def wave(pos: NDArray[np.float64], amplitude: float, phase: float) -> NDArray[np.float64]:
    """``pos`` bent by a smooth wave (a stand-in for a deformed character mesh)."""
    y0, y1 = pos[:, 1].min(), pos[:, 1].max()
    t = (pos[:, 1] - y0) / max(y1 - y0, 1.0)
    out = pos.copy()
    out[:, 0] += amplitude * np.sin(6.0 * t + phase) * t
    out[:, 1] += 0.3 * amplitude * np.cos(4.0 * t + 2.0 * phase)
    return out


def premultiplied(rgba: NDArray[np.uint8]) -> NDArray[np.int64]:
    """Premultiply straight RGBA as the renderer does (``c * a / 255`` rounded)."""
    x = rgba.astype(np.int64)
    x[..., :3] = (x[..., :3] * x[..., 3:] + 127) // 255
    return x


def gpu_available() -> str | None:
    """``None`` when wgpu finds an adapter, else the reason it does not."""
    try:
        Renderer(1, 1, [np.zeros((1, 1, 4), np.uint8)], backend="gpu")
    except NumericalError as exc:
        return str(exc)
    return None
