"""Synthetic clips with a known answer, and decoders for checking what was written."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
from PIL import Image

BG = (20, 40, 60)
SQUARE = (250, 30, 30)


def square_box(i: int, w: int, h: int) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) of the moving square in frame i: a third of the frame, 2 px a frame."""
    x0, y0 = 2 * i, h // 4
    return x0, y0, x0 + max(4, w // 3), y0 + max(4, h // 3)


def clip(w: int, h: int, n: int = 12, *, transparent: bool = False) -> list[np.ndarray]:
    """n frames of an opaque red square moving right over a blue background (opaque
    clips) or over nothing (transparent clips), as (H, W, 4) uint8."""
    frames = []
    for i in range(n):
        f = np.zeros((h, w, 4), np.uint8)
        if not transparent:
            f[...] = (*BG, 255)
        x0, y0, x1, y1 = square_box(i, w, h)
        f[y0:y1, x0:x1] = (*SQUARE, 255)
        frames.append(f)
    return frames


def inner(i: int, w: int, h: int, margin: int = 3) -> tuple[slice, slice]:
    """Rows and columns well inside the square of frame i (away from chroma bleeding)."""
    x0, y0, x1, y1 = square_box(i, w, h)
    return slice(y0 + margin, y1 - margin), slice(x0 + margin, x1 - margin)


def probe(path: Path) -> dict:
    """Stream facts of a video file, as ffprobe would report them."""
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        return {
            "codec": s.codec_context.name,
            "pix_fmt": s.codec_context.pix_fmt,
            "width": s.codec_context.width,
            "height": s.codec_context.height,
            "average_rate": s.average_rate,
            "metadata": dict(s.metadata),
        }


def decode(path: Path, *, decoder: str | None = None, fmt: str = "rgb24") -> list[np.ndarray]:
    """Every frame of a video file as (H, W, 3|4) uint8 arrays. ``decoder`` overrides
    FFmpeg's choice: ``"libvpx-vp9"`` keeps VP9's alpha, which the native vp9 decoder drops."""
    out = []
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        if decoder is None:
            return [f.to_ndarray(format=fmt) for f in c.decode(s)]
        cc = av.CodecContext.create(decoder, "r")
        for packet in c.demux(s):
            out += [f.to_ndarray(format=fmt) for f in cc.decode(packet)]
    return out


def frame_pix_fmt(path: Path, decoder: str) -> set[str]:
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        cc = av.CodecContext.create(decoder, "r")
        return {f.format.name for p in c.demux(s) for f in cc.decode(p)}


def gif_frames(path: Path) -> tuple[list[np.ndarray], list[int], dict]:
    """RGBA frames as a viewer composes them, per-frame durations (ms) and the info."""
    with Image.open(path) as im:
        info = dict(im.info)
        frames, durations = [], []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
            frames.append(np.asarray(im.convert("RGBA")))
    return frames, durations, info


def box_order(path: Path) -> list[bytes]:
    """Top-level MP4 box types in file order."""
    data = path.read_bytes()
    boxes, pos = [], 0
    while pos + 8 <= len(data):
        size = int.from_bytes(data[pos : pos + 4], "big")
        boxes.append(data[pos + 4 : pos + 8])
        if size == 1:
            size = int.from_bytes(data[pos + 8 : pos + 16], "big")
        if size < 8:
            break
        pos += size
    return boxes


def leftovers(folder: Path) -> list[str]:
    """Temporaries a writer may have left in a folder."""
    return sorted(p.name for p in folder.iterdir() if ".partial-" in p.name or ".old-" in p.name)
