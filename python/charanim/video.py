"""Writing animations: MP4, WebM, GIF, PNG frames and sprite sheets.

The animation stage produces frames one by one as (H, W, 4) uint8 straight-alpha RGBA
arrays; :func:`open_writer` picks a writer from the output's suffix and streams them to
the encoder, so a clip is never held in memory whole (a sprite sheet, being one picture,
is the exception).

=====================  =========================================================
output                 what is written
=====================  =========================================================
``clip.mp4``           H.264 (libx264), yuv420p, BT.709, ``+faststart`` so that browsers
                       play it while it downloads. Odd widths or heights are padded by
                       one pixel on the right or bottom with ``background``, and the
                       report says so. H.264 has no alpha: ``transparent=True`` raises.
``clip.webm``          VP9 (libvpx-vp9), yuv420p, or yuva420p with ``transparent=True``
                       (the muxer then writes the ``alpha_mode`` tag browsers look for).
``clip.gif``           Looping GIF, an adaptive 256-colour palette per frame, frame
                       delays in centiseconds accumulated so that the average rate is
                       exact. With ``transparent=True`` alpha below 128 is transparent
                       (GIF has one-bit alpha) and each frame is cleared before the
                       next. At most 50 fps: browsers slow down shorter delays.
``frames/`` or         A folder of ``frame_000000.png``, ``frame_000001.png`` ...: RGBA
``frames``             when transparent, RGB otherwise. A path without a suffix, or one
                       ending in a slash, names a folder.
``sheet.png``          A sprite sheet: with ``sprite_sheet=(cols, rows)`` frames fill a
                       grid of cells left to right, then top to bottom, with no spacing.
                       More frames than cells raise (nothing is written); unused cells
                       are transparent (or ``background``). ``rows=None`` grows the grid
                       to fit every frame.
=====================  =========================================================

Nothing half-written ever sits under the final name. Each writer writes to a hidden
temporary next to the output (``.clip.partial-<pid>.mp4``, ``.frames.partial-<pid>/``)
and renames it into place only when :meth:`FrameWriter.close` succeeds with at least one
frame. Any exception, ``KeyboardInterrupt`` included, removes the temporary and leaves a
file that was already at the final name untouched; the temporaries of a run that was
killed outright (SIGKILL) are removed by the next writer of the same output. A PNG
folder replaces an existing folder only if that folder holds nothing but charanim frames;
a folder with any other file is refused, never emptied.

Video is encoded in-process with PyAV, whose wheels bundle FFmpeg with libx264 and
libvpx-vp9. Where PyAV is missing or built without the encoder, an ``ffmpeg`` executable
that has it (imageio-ffmpeg's, or one on PATH) is fed raw frames through a pipe instead,
with the same settings. GIF, PNG frames and sprite sheets use only Pillow.
"""

from __future__ import annotations

import functools
import logging
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from charanim._threads import ahead
from charanim.errors import CharanimError, InputError
from charanim.writers.base import (
    MAX_FPS,
    MAX_FRAME_SIDE,
    MAX_GIF_FPS,
    MAX_PNG_FRAMES,
    MAX_SHEET_SIDE,
    MIN_FPS,
    SUPPORTED_OUTPUTS,
    FrameWriter,
    WriteReport,
    _check_background,
    _check_fps,
    _check_size,
    _output_kind,
)
from charanim.writers.encoders import (
    DEFAULT_H264_PRESET,
    H264_PRESETS,
    _AVWriter,
    _ffmpeg_with,
    _FFmpegWriter,
    _pyav_has,
    _VideoWriter,
)
from charanim.writers.pictures import _GifWriter, _PngFolderWriter, _SpriteSheetWriter

_log = logging.getLogger(__name__)


def _video_writer(path: Path, suffix: str, kw: dict[str, Any]) -> _VideoWriter:
    encoder = "libx264" if suffix == ".mp4" else "libvpx-vp9"
    if _pyav_has(encoder):
        return _AVWriter(path, **kw)
    exe = _ffmpeg_with(encoder)
    if exe is not None:
        _log.info("%s: PyAV has no %s; encoding with %s", path, encoder, exe)
        return _FFmpegWriter(path, encoder_exe=exe, **kw)
    raise CharanimError(
        f"{path}: no {encoder} encoder: PyAV is missing or built without it, and no ffmpeg "
        "with it was found; pip install av (its wheels bundle libx264 and libvpx-vp9), or "
        "write .gif or PNG frames, which need neither"
    )


# --------------------------------------------------------------------------------------
# public API


def open_writer(
    path: str | os.PathLike[str],
    *,
    fps: float,
    size: tuple[int, int] | None = None,
    transparent: bool = False,
    sprite_sheet: tuple[int, int | None] | None = None,
    background: tuple[int, int, int] = (0, 0, 0),
    overwrite: bool = True,
    preset: str | None = None,
) -> FrameWriter:
    """Open a writer for an animation; the output's suffix picks the format.

    Parameters
    ----------
    path : path-like
        ``.mp4``, ``.webm``, ``.gif``, ``.png`` (a sprite sheet) or a folder (no suffix,
        or a trailing ``/``) of PNG frames; see the module docs for what each holds.
    fps : float
        Frames per second, > 0 (at most 50 for GIF).
    size : (width, height), optional
        Expected frame size; by default taken from the first frame.
    transparent : bool
        Keep the alpha channel (WebM, GIF, PNG). MP4 refuses it.
    sprite_sheet : (cols, rows), optional
        Grid of a ``.png`` sprite sheet; ``rows=None`` grows to fit every frame.
    background : (r, g, b)
        Colour under frames with alpha when the output is opaque, and of MP4 padding.
    overwrite : bool
        Replace an existing output (only when the new one is complete). With False an
        existing output raises.
    preset : str, optional
        ``.mp4`` only: the x264 preset, one of :data:`H264_PRESETS` (default
        :data:`DEFAULT_H264_PRESET`); slower presets make smaller files of the same quality.

    Returns
    -------
    FrameWriter
        Call ``.write(frame)`` for each (H, W, 4) uint8 frame, then ``.close()``, or use
        it as a context manager.

    Raises
    ------
    InputError
        Bad fps, size, suffix, option combination, or an output folder that is missing
        or cannot be written.
    """
    p, kind = _output_kind(path)
    kw: dict[str, Any] = {
        "fps": _check_fps(fps),
        "size": None if size is None else _check_size(size),
        "transparent": bool(transparent),
        "background": _check_background(background),
        "overwrite": bool(overwrite),
    }
    if sprite_sheet is not None and kind != ".png":
        raise InputError(f"{p}: sprite_sheet needs a .png output, not {kind}")
    if preset is not None:
        if kind != ".mp4":
            raise InputError(f"{p}: preset picks the H.264 encoder's speed; it needs .mp4")
        if preset not in H264_PRESETS:
            raise InputError(
                f"{p}: unknown H.264 preset {preset!r}; choose one of {', '.join(H264_PRESETS)}"
            )
    if kind in (".mp4", ".webm"):
        writer = _video_writer(p, kind, kw)
        if preset is not None:
            writer._options["preset"] = preset
        return writer
    if kind == ".gif":
        return _GifWriter(p, **kw)
    if kind == ".png":
        if sprite_sheet is None:
            raise InputError(
                f"{p}: a .png output is a sprite sheet; pass sprite_sheet=(cols, rows), or give "
                "a folder (a path without a suffix) for one PNG per frame"
            )
        return _SpriteSheetWriter(p, sprite_sheet=sprite_sheet, **kw)
    return _PngFolderWriter(p, **kw)


def write_video(
    path: str | os.PathLike[str],
    frames: Iterable[np.ndarray],
    *,
    fps: float,
    transparent: bool = False,
    progress: bool | Callable[[int], object] | None = None,
    prefetch: int = 4,
    **options: Any,
) -> WriteReport:
    """Write every frame of an iterable to ``path`` and return what was written.

    Parameters
    ----------
    path : path-like
        See :func:`open_writer`.
    frames : iterable of (H, W, 4) uint8 arrays
        Consumed lazily, one frame at a time. An iterable that also has a ``size``
        (width, height) and a ``yuv420p_frames()`` method (a
        :class:`~charanim.animate.Animation`) is read through that method instead when the
        output is an opaque MP4, or WebM of even size, written with PyAV: the frames then
        arrive converted (:meth:`FrameWriter.write_yuv420p`), which spares a colour
        conversion and two copies of every frame (an odd-sized MP4's frames arrive padded
        to even, the padding drawn by the renderer in ``background``).
    fps : float
    transparent : bool
    progress : bool or callable, optional
        True shows a tqdm bar; a callable is called with the number of frames written
        after each frame.
    prefetch : int
        Make up to this many frames ahead in a worker thread while the encoder works
        (default 4); 0 makes them in the calling thread.
    **options
        ``size``, ``sprite_sheet``, ``background``, ``overwrite``, ``preset`` of
        :func:`open_writer`.

    Returns
    -------
    WriteReport

    Raises
    ------
    InputError
        See :func:`open_writer`; also for zero frames and malformed frames. Whatever
        is raised, nothing is left under ``path`` that was not there before.
    """
    writer = open_writer(path, fps=fps, transparent=transparent, **options)
    total = len(frames) if hasattr(frames, "__len__") else None  # type: ignore[arg-type]
    # An animation can hand its frames over in the encoder's own pixel format.
    planar = getattr(frames, "yuv420p_frames", None)
    size = getattr(frames, "size", None)
    write: Callable[[np.ndarray], None] = writer.write
    if callable(planar) and not transparent and writer.takes_yuv420p(size):
        assert size is not None
        if size[0] % 2 or size[1] % 2:
            # An MP4 stores an odd size padded with the background: the renderer draws
            # the padding, so that the frames still arrive converted.
            frames = planar(padding=tuple(int(v) for v in writer.background))
            write = functools.partial(writer.write_yuv420p, size=size)
        else:
            frames, write = planar(), writer.write_yuv420p
    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, unit="frame", desc=Path(path).name)
    source = ahead(frames, prefetch, name="charanim-frames") if prefetch > 0 else iter(frames)
    try:
        with writer:
            for frame in source:
                write(frame)
                if bar is not None:
                    bar.update(1)
                elif callable(progress):
                    progress(writer.n_frames)
    finally:
        close = getattr(source, "close", None)
        if close is not None:
            close()
        if bar is not None:
            bar.close()
    assert writer.report is not None
    return writer.report


__all__ = [
    "DEFAULT_H264_PRESET",
    "H264_PRESETS",
    "MAX_FPS",
    "MAX_FRAME_SIDE",
    "MAX_GIF_FPS",
    "MAX_PNG_FRAMES",
    "MAX_SHEET_SIDE",
    "MIN_FPS",
    "SUPPORTED_OUTPUTS",
    "FrameWriter",
    "WriteReport",
    "open_writer",
    "write_video",
]
