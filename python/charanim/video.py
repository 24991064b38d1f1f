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

import contextlib
import functools
import logging
import math
import os
import re
import time
import weakref
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from PIL import GifImagePlugin, Image

from charanim._fs import swap_in_folder, sweep_partials
from charanim._threads import ahead
from charanim.errors import CharanimError, InputError
from charanim.image import write_png

_log = logging.getLogger(__name__)

#: Largest frame accepted, in pixels a side, for every format.
MAX_FRAME_SIDE = 8192
#: Largest sprite sheet, in pixels a side (the texture limit of most GPUs and engines).
MAX_SHEET_SIDE = 16384
#: Highest frame rate accepted; GIF is further limited to :data:`MAX_GIF_FPS`.
MAX_FPS = 1000.0
MIN_FPS = 0.001
#: Highest GIF frame rate: browsers stretch delays under 2 centiseconds to 10.
MAX_GIF_FPS = 50.0
#: Most frames in a PNG folder (six-digit frame numbers).
MAX_PNG_FRAMES = 1_000_000

#: The outputs a writer exists for, as shown in error messages.
SUPPORTED_OUTPUTS = {
    ".mp4": "H.264 video",
    ".webm": "VP9 video, with alpha when transparent",
    ".gif": "looping GIF",
    ".png": "sprite sheet (needs sprite_sheet=(cols, rows))",
    "folder": "PNG frames (a path without a suffix, or ending in '/')",
}

_FRAME_NAME = re.compile(r"frame_\d{6}\.png\Z")

# H.264 in yuv420p at a constant quality that is visually lossless for drawn characters.
# x264's preset trades encoding time for file size at that quality. Measured in one run on
# 300 frames of ad_char1's zombie walk (508x602, crf 18, colour conversion included):
# "ultrafast" 0.97 s CPU, 2.5 Mbit/s, PSNR 39.4 dB; "superfast" 2.4 s, 1.7 Mbit/s, 39.6 dB;
# "veryfast" 2.8 s, 0.8 Mbit/s, 38.7 dB. Encoding is the largest part of an animation's
# time on a small machine, so the fastest is the default; pass preset="veryfast" or slower
# for files a third the size. VP9 in constant-quality mode (crf with no bitrate cap),
# "good" deadline at cpu-used 4 (libvpx's speed/quality sweet spot), row threading.
DEFAULT_H264_PRESET = "ultrafast"
H264_PRESETS = (
    "ultrafast",
    "superfast",
    "veryfast",
    "faster",
    "fast",
    "medium",
    "slow",
    "slower",
    "veryslow",
)
_H264_OPTIONS = {"crf": "18", "preset": DEFAULT_H264_PRESET}
_VP9_OPTIONS = {"crf": "30", "b": "0", "deadline": "good", "cpu-used": "4", "row-mt": "1"}


@dataclass(frozen=True)
class WriteReport:
    """What a writer wrote.

    Attributes
    ----------
    path : Path
        The final output (file or folder).
    n_frames : int
        Frames written.
    size : (width, height)
        Frame size as stored in the output (an MP4 of odd size is one pixel larger; for a
        sprite sheet, the size of one cell: the grid is in ``notes``).
    fps : float
        Frame rate.
    codec : str
        ``"h264"``, ``"vp9"``, ``"gif"`` or ``"png"``.
    seconds : float
        Duration of the clip, ``n_frames / fps``.
    transparent : bool
        Whether the output keeps the alpha channel.
    input_size : (width, height)
        Size of the frames given to :meth:`FrameWriter.write`.
    encode_seconds : float
        Wall time from opening to closing the writer (with streamed frames this includes
        the time spent making them).
    notes : tuple of str
        Anything done to the frames that the caller should know (padding, flattening).
    """

    path: Path
    n_frames: int
    size: tuple[int, int]
    fps: float
    codec: str
    seconds: float
    transparent: bool
    input_size: tuple[int, int]
    encode_seconds: float
    notes: tuple[str, ...] = ()


# --------------------------------------------------------------------------------------
# validation helpers


def _check_fps(fps: object) -> Fraction:
    if isinstance(fps, bool) or not isinstance(
        fps, (int, float, Fraction, np.integer, np.floating)
    ):
        raise InputError(f"fps must be a number, got {type(fps).__name__} {fps!r}")
    value = float(fps)
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"fps must be a finite number > 0, got {fps!r}")
    if value > MAX_FPS:
        raise InputError(f"fps must be at most {MAX_FPS:g}, got {fps!r}")
    if value < MIN_FPS:  # below it the rational time base rounds to 0 frames per second
        raise InputError(f"fps must be at least {MIN_FPS:g}, got {fps!r}")
    # 29.97 -> 2997/100, 30000/1001 stays exact: time bases need a rational rate.
    exact = fps if isinstance(fps, Fraction) else Fraction(value)
    return exact.limit_denominator(1001)


def _check_size(size: Any, what: str = "size") -> tuple[int, int]:
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what} must be (width, height) integers, got {size!r}") from exc
    if w < 1 or h < 1:
        raise InputError(f"{what} must be at least 1x1 pixels, got {w}x{h}")
    if w > MAX_FRAME_SIDE or h > MAX_FRAME_SIDE:
        raise InputError(
            f"{what} {w}x{h} is over the limit of {MAX_FRAME_SIDE} pixels a side; "
            "downscale the frames first"
        )
    return w, h


def _check_background(background: object) -> np.ndarray:
    arr = np.asarray(background)
    if (
        arr.shape != (3,)
        or not np.issubdtype(arr.dtype, np.integer)
        or (arr < 0).any()
        or (arr > 255).any()
    ):
        raise InputError(f"background must be an (r, g, b) of integers 0-255, got {background!r}")
    return arr.astype(np.uint8)


def _output_kind(path: str | os.PathLike[str]) -> tuple[Path, str]:
    text = os.fspath(path)
    p = Path(text).expanduser()
    if text.endswith(("/", os.sep)) or p.suffix == "":
        return p, "folder"
    suffix = p.suffix.lower()
    if suffix in SUPPORTED_OUTPUTS:
        return p, suffix
    if p.is_dir():
        return p, "folder"
    listed = ", ".join(f"{k} ({v})" for k, v in SUPPORTED_OUTPUTS.items())
    raise InputError(f"{p}: unknown output suffix {p.suffix!r}; supported: {listed}")


def _check_parent(p: Path) -> None:
    parent = p.parent
    if not parent.exists():
        raise InputError(f"{p}: the output folder {parent} does not exist")
    if not parent.is_dir():
        raise InputError(f"{p}: {parent} is not a folder")


# --------------------------------------------------------------------------------------
# temporaries


class _Temp:
    """A hidden temporary beside the output, removed unless committed."""

    def __init__(self, final: Path, *, folder: bool) -> None:
        self.final = final
        self.folder = folder
        self.closers: list[Callable[[], object]] = []
        sweep_partials(final)  # what a killed run of this output left behind
        stem, suffix = (final.name, "") if folder else (final.stem, final.suffix)
        for k in range(1000):
            tag = f"{os.getpid()}" if k == 0 else f"{os.getpid()}-{k}"
            cand = final.with_name(f".{stem}.partial-{tag}{suffix}")
            try:
                if folder:
                    cand.mkdir()
                else:
                    os.close(os.open(cand, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
            except FileExistsError:
                continue
            except PermissionError as exc:
                raise InputError(
                    f"{final}: cannot write in {final.parent}: permission denied"
                ) from exc
            except OSError as exc:
                raise InputError(
                    f"{final}: cannot write in {final.parent}: {exc.strerror}"
                ) from exc
            self.path = cand
            return
        raise CharanimError(f"{final}: too many stale temporaries .{stem}.partial-* beside it")

    def discard(self) -> None:
        for close in self.closers:
            # The temporary is going away: errors closing it don't matter.
            with contextlib.suppress(Exception):
                close()
        self.closers.clear()
        path = getattr(self, "path", None)
        if path is None:
            return
        if self.folder:
            _remove_frame_folder(path)
        else:
            path.unlink(missing_ok=True)
        self.path = None  # type: ignore[assignment]


def _remove_frame_folder(folder: Path) -> None:
    """Remove a folder that holds only our frames (and our PNG temporaries)."""
    if not folder.is_dir():
        return
    for entry in folder.iterdir():
        if _FRAME_NAME.match(entry.name) or entry.name.startswith(".frame_"):
            entry.unlink(missing_ok=True)
    try:
        folder.rmdir()
    except OSError:
        _log.warning("left %s in place: it holds files that charanim did not write", folder)


def _foreign_files(folder: Path) -> list[str]:
    return sorted(e.name for e in folder.iterdir() if not _FRAME_NAME.match(e.name))


# --------------------------------------------------------------------------------------
# writers


class FrameWriter:
    """Base of every writer: validation, temporaries and the final rename.

    Use as a context manager; leaving the block by an exception discards the output.

    >>> with open_writer("clip.mp4", fps=24) as w:  # doctest: +SKIP
    ...     for frame in frames:
    ...         w.write(frame)
    >>> w.report  # doctest: +SKIP
    """

    codec = ""
    _folder = False

    def __init__(
        self,
        path: Path,
        *,
        fps: Fraction,
        size: tuple[int, int] | None,
        transparent: bool,
        background: np.ndarray,
        overwrite: bool,
    ) -> None:
        self.path = path
        self.fps = fps
        self.transparent = bool(transparent)
        self.background = background
        self.overwrite = overwrite
        self.n_frames = 0
        self.report: WriteReport | None = None
        self._size = size
        self._shape: tuple[int, ...] | None = None
        self._notes: list[str] = []
        self._t0 = time.perf_counter()
        self._closed = False
        self._check_target()
        self._temp = _Temp(path, folder=self._folder)
        # A writer dropped without close() must not leave its temporary behind.
        self._finalizer = weakref.finalize(self, self._temp.discard)

    # -- target checks -----------------------------------------------------------------

    def _check_target(self) -> None:
        p = self.path
        _check_parent(p)
        if p.is_dir():
            raise InputError(f"{p}: is a folder; give a file name ending in {self._suffixes()}")
        if p.exists() and not self.overwrite:
            raise InputError(f"{p}: already exists (pass overwrite=True to replace it)")

    def _suffixes(self) -> str:
        return "/".join(k for k in SUPPORTED_OUTPUTS if k != "folder")

    # -- public ------------------------------------------------------------------------

    def __enter__(self) -> FrameWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def write(self, frame: np.ndarray) -> None:
        """Append one frame.

        Parameters
        ----------
        frame : (H, W, 4) or (H, W, 3) uint8 array
            Straight-alpha RGBA (or RGB, taken as opaque). Every frame must have the
            shape of the first, and ``size`` if it was given. Frames with alpha written
            to an opaque output are composited onto ``background``.
        """
        if self._closed:
            raise InputError(f"{self.path}: the writer is closed")
        try:
            arr = self._check_frame(frame)
            self._write(arr)
        except BaseException:
            self.abort()
            raise
        self.n_frames += 1

    def takes_yuv420p(self, size: tuple[int, int] | None) -> bool:
        """Whether :meth:`write_yuv420p` accepts frames of ``size`` (width, height): only an
        opaque MP4 or WebM written through PyAV, at an even size."""
        return False

    def write_yuv420p(self, planes: np.ndarray) -> None:
        """Append one frame given as planar YUV 4:2:0 (BT.709, limited range).

        Parameters
        ----------
        planes : (3 * H // 2, W) uint8 array
            ``H`` rows of luma, then the ``Cb`` and ``Cr`` planes, each ``(H // 2, W // 2)``
            stored row after row, as :meth:`charanim.render.Renderer.render_yuv420p` makes
            them. ``W`` and ``H`` must be even; every frame must have the size of the first.

        Raises
        ------
        InputError
            This writer takes RGBA frames only (see :meth:`takes_yuv420p`), or the planes
            are malformed.
        """
        if self._closed:
            raise InputError(f"{self.path}: the writer is closed")
        try:
            w, h = self._check_planes(planes)
            if not self.takes_yuv420p((w, h)):
                raise InputError(
                    f"{self.path}: this writer takes RGBA frames, not yuv420p planes (only an "
                    "opaque .mp4 or .webm of even size does)"
                )
            if self._shape is None:
                self._shape = (h, w, 3)
                self._start(w, h)
            self._write_planes(np.ascontiguousarray(planes))
        except BaseException:
            self.abort()
            raise
        self.n_frames += 1

    def _check_planes(self, planes: object) -> tuple[int, int]:
        i = self.n_frames
        if not isinstance(planes, np.ndarray) or planes.dtype != np.uint8 or planes.ndim != 2:
            what = planes.dtype if isinstance(planes, np.ndarray) else type(planes).__name__
            raise InputError(f"frame {i}: yuv420p planes must be a 2-D uint8 array, got {what}")
        rows, w = planes.shape
        if rows % 3 or w % 2:
            raise InputError(
                f"frame {i}: yuv420p planes of shape {planes.shape} are not (3 H / 2, W) for an "
                "even width W and height H"
            )
        h = rows * 2 // 3
        if self._shape is not None and (h, w) != self._shape[:2]:
            raise InputError(
                f"frame {i}: is {w}x{h} but the first frame was {self._shape[1]}x{self._shape[0]}"
            )
        if self._shape is None:
            if self._size is not None and (w, h) != self._size:
                sw, sh = self._size
                raise InputError(f"frame {i}: is {w}x{h} but the writer was opened for {sw}x{sh}")
            _check_size((w, h), f"frame {i} size")
        return w, h

    def _write_planes(self, planes: np.ndarray) -> None:
        raise NotImplementedError

    def close(self) -> WriteReport:
        """Finish the output and move it into place; returns (and keeps) the report.

        Raises
        ------
        InputError
            No frame was written (nothing is left on disk).
        """
        if self._closed:
            if self.report is None:
                raise InputError(f"{self.path}: the writer was aborted; nothing was written")
            return self.report
        try:
            if self.n_frames == 0:
                raise InputError(f"{self.path}: no frames were written; nothing was saved")
            self._finish()
            self._commit()
        except BaseException:
            self.abort()
            raise
        self._closed = True
        self._finalizer.detach()
        w, h = self._shape[1], self._shape[0]  # type: ignore[index]
        self.report = WriteReport(
            path=self.path,
            n_frames=self.n_frames,
            size=self._stored_size(w, h),
            fps=float(self.fps),
            codec=self.codec,
            seconds=float(self.n_frames / self.fps),
            transparent=self.transparent,
            input_size=(w, h),
            encode_seconds=time.perf_counter() - self._t0,
            notes=tuple(self._notes),
        )
        return self.report

    def abort(self) -> None:
        """Discard everything written so far; the final name is left as it was."""
        self._closed = True
        self._temp.discard()
        self._finalizer.detach()

    # -- for subclasses ----------------------------------------------------------------

    def _stored_size(self, w: int, h: int) -> tuple[int, int]:
        return w, h

    def _check_frame(self, frame: object) -> np.ndarray:
        i = self.n_frames
        if not isinstance(frame, np.ndarray):
            raise InputError(f"frame {i}: expected a numpy array, got {type(frame).__name__}")
        if frame.dtype != np.uint8:
            raise InputError(f"frame {i}: expected dtype uint8, got {frame.dtype}")
        if frame.ndim != 3 or frame.shape[2] not in (3, 4):
            raise InputError(f"frame {i}: expected shape (H, W, 4) or (H, W, 3), got {frame.shape}")
        if self._shape is None:
            h, w = frame.shape[:2]
            if self._size is not None and (w, h) != self._size:
                sw, sh = self._size
                raise InputError(f"frame {i}: is {w}x{h} but the writer was opened for {sw}x{sh}")
            _check_size((w, h), f"frame {i} size")
            if self.transparent and frame.shape[2] != 4:
                raise InputError(f"frame {i}: transparent output needs (H, W, 4) RGBA frames")
            self._shape = frame.shape
            self._start(w, h)
        elif frame.shape != self._shape:
            raise InputError(
                f"frame {i}: shape {frame.shape} differs from the first frame's {self._shape}"
            )
        return np.ascontiguousarray(frame)

    def _rgb(self, frame: np.ndarray) -> np.ndarray:
        """Opaque (H, W, 3) pixels: alpha composited onto the background."""
        if frame.shape[2] == 3:
            return frame
        alpha = frame[..., 3]
        if alpha.min() == 255:
            return np.ascontiguousarray(frame[..., :3])
        if "flattened" not in self._notes_keys():
            self._notes.append("flattened: frames with alpha were composited onto the background")
        a = alpha[..., None].astype(np.uint16)
        rgb = frame[..., :3] * a + self.background.astype(np.uint16) * (255 - a)
        return ((rgb + 127) // 255).astype(np.uint8)

    def _notes_keys(self) -> set[str]:
        return {n.split(":", 1)[0] for n in self._notes}

    def _start(self, w: int, h: int) -> None:
        """Called with the frame size before the first frame is written."""

    def _write(self, frame: np.ndarray) -> None:
        raise NotImplementedError

    def _finish(self) -> None:
        """Flush the encoder and close the temporary."""

    def _commit(self) -> None:
        tmp, final = self._temp.path, self.path
        if self.overwrite:
            os.replace(tmp, final)
        else:
            try:
                os.link(tmp, final)  # fails atomically if the name appeared meanwhile
            except FileExistsError as exc:
                raise InputError(
                    f"{final}: already exists (pass overwrite=True to replace it)"
                ) from exc
            tmp.unlink()
        self._temp.path = None  # type: ignore[assignment]


class _VideoWriter(FrameWriter):
    """What MP4 and WebM writers share: codec choice, alpha rule, even-size padding."""

    _folder = False

    def __init__(self, path: Path, **kw: Any) -> None:
        if path.suffix.lower() == ".mp4":
            self.codec, self._encoder, self._format = "h264", "libx264", "mp4"
            if kw["transparent"]:
                raise InputError(
                    f"{path}: H.264 (.mp4) has no alpha channel; write .webm, .gif or a PNG "
                    "folder for a transparent clip, or pass transparent=False to composite "
                    "the frames onto the background"
                )
        else:
            self.codec, self._encoder, self._format = "vp9", "libvpx-vp9", "webm"
        self._pad = (0, 0)
        self._pix_fmt = "yuva420p" if kw["transparent"] else "yuv420p"
        self._options = dict(_H264_OPTIONS if self.codec == "h264" else _VP9_OPTIONS)
        super().__init__(path, **kw)

    def _stored_size(self, w: int, h: int) -> tuple[int, int]:
        return w + self._pad[0], h + self._pad[1]

    def _start(self, w: int, h: int) -> None:
        if self.codec == "h264" and (w % 2 or h % 2):
            # yuv420p halves chroma resolution, so H.264 needs even sizes.
            self._pad = (w % 2, h % 2)
            self._notes.append(
                f"padded: {w}x{h} padded to {w + w % 2}x{h + h % 2} (one pixel of background "
                "on the right/bottom) because H.264 yuv420p needs even sizes"
            )
            _log.info("%s: %s", self.path, self._notes[-1])
        self._open(w + self._pad[0], h + self._pad[1])

    def _pixels(self, frame: np.ndarray) -> np.ndarray:
        """(H, W, 4) RGBA for transparent output, else (H', W', 3) RGB padded to even."""
        if self.transparent:
            return frame
        rgb = self._rgb(frame)
        if self._pad != (0, 0):
            h, w = rgb.shape[:2]
            padded = np.empty((h + self._pad[1], w + self._pad[0], 3), np.uint8)
            padded[...] = self.background
            padded[:h, :w] = rgb
            rgb = padded
        return rgb

    def _open(self, w: int, h: int) -> None:
        raise NotImplementedError


class _AVWriter(_VideoWriter):
    """MP4 (H.264) and WebM (VP9) in-process through PyAV."""

    def __init__(self, path: Path, **kw: Any) -> None:
        import av

        self._av = av
        self._container: Any = None
        self._stream: Any = None
        super().__init__(path, **kw)

    def _open(self, w: int, h: int) -> None:
        av = self._av
        options = {"movflags": "+faststart"} if self._format == "mp4" else {}
        try:
            container = av.open(
                os.fspath(self._temp.path), "w", format=self._format, options=options
            )
        except av.FFmpegError as exc:
            raise CharanimError(f"{self.path}: cannot open the output: {exc}") from exc
        self._container = container
        self._temp.closers.append(container.close)
        stream = container.add_stream(self._encoder, rate=self.fps)
        stream.width, stream.height = w, h
        stream.pix_fmt = self._pix_fmt
        stream.options = self._options
        if self.codec == "vp9":
            stream.bit_rate = 0
        cc = stream.codec_context
        # Tag BT.709 limited range, which is what the frames are converted with, so that
        # players (browsers included) decode the colours that were written.
        cc.colorspace = cc.color_primaries = cc.color_trc = 1  # BT.709
        cc.color_range = 1  # MPEG (tv)
        self._stream = stream

    def _write(self, frame: np.ndarray) -> None:
        av = self._av
        if self._pad == (0, 0) and frame.shape[2] == 4 and frame[..., 3].min() == 255:
            # Opaque RGBA goes to the colour conversion as it is: dropping the alpha
            # channel first would copy every frame once more for nothing.
            pixels = frame
        else:
            pixels = self._pixels(frame)
        vf = av.VideoFrame.from_ndarray(pixels, format="rgba" if pixels.shape[2] == 4 else "rgb24")
        vf = vf.reformat(
            format=self._pix_fmt,
            dst_colorspace=av.video.reformatter.Colorspace.ITU709,
            dst_color_range=av.video.reformatter.ColorRange.MPEG,
        )
        vf.pts = self.n_frames
        vf.time_base = 1 / self.fps
        self._encode(vf)

    def takes_yuv420p(self, size: tuple[int, int] | None) -> bool:
        return (
            self._pix_fmt == "yuv420p"
            and size is not None
            and size[0] % 2 == 0
            and size[1] % 2 == 0
        )

    def _write_planes(self, planes: np.ndarray) -> None:
        # The frame wraps the planes as they are (no copy): the encoders copy what they are
        # sent before encode() returns, and the frame keeps the array alive until then.
        vf = self._av.VideoFrame.from_numpy_buffer(planes, format="yuv420p")
        vf.colorspace = vf.color_primaries = vf.color_trc = 1  # BT.709, as the stream says
        vf.color_range = 1  # MPEG (tv)
        vf.pts = self.n_frames
        vf.time_base = 1 / self.fps
        self._encode(vf)

    def _encode(self, vf: Any) -> None:
        try:
            for packet in self._stream.encode(vf):
                self._container.mux(packet)
        except self._av.FFmpegError as exc:
            raise CharanimError(f"{self.path}: the {self._encoder} encoder failed: {exc}") from exc

    def _finish(self) -> None:
        self._encode(None)
        try:
            self._container.close()  # writes the index; +faststart moves it to the front
        except self._av.FFmpegError as exc:
            raise CharanimError(f"{self.path}: finishing the file failed: {exc}") from exc
        self._temp.closers.clear()


class _FFmpegWriter(_VideoWriter):
    """The fallback when PyAV is missing or lacks the encoder: an ``ffmpeg`` executable
    (imageio-ffmpeg's, or one on PATH) fed raw frames through a pipe, with the same
    encoder settings and tags as :class:`_AVWriter`."""

    def __init__(self, path: Path, *, encoder_exe: str, **kw: Any) -> None:
        self._exe = encoder_exe
        self._proc: Any = None
        self._stderr: Any = None
        super().__init__(path, **kw)

    def _open(self, w: int, h: int) -> None:
        import subprocess
        import tempfile

        opts = [a for k, v in self._options.items() for a in (f"-{k}", v)]
        cmd = [
            self._exe, "-hide_banner", "-loglevel", "error", "-y",
            "-f", "rawvideo", "-pix_fmt", "rgba" if self.transparent else "rgb24",
            "-s", f"{w}x{h}", "-framerate", str(self.fps), "-i", "pipe:0",
            "-vf", f"scale=out_color_matrix=bt709:out_range=tv,format={self._pix_fmt}",
            "-c:v", self._encoder, *opts,
            "-colorspace", "bt709", "-color_primaries", "bt709", "-color_trc", "bt709",
            "-color_range", "tv",
            *(["-movflags", "+faststart"] if self._format == "mp4" else []),
            "-f", self._format, os.fspath(self._temp.path),
        ]  # fmt: skip
        # A file, not a pipe, so that a chatty ffmpeg never blocks; closed in _finish/discard.
        self._stderr = tempfile.TemporaryFile()  # noqa: SIM115
        self._proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._stderr
        )
        proc = self._proc
        self._temp.closers += [proc.kill, proc.stdin.close, proc.wait, self._stderr.close]

    def _failed(self) -> CharanimError:
        self._proc.wait()
        self._stderr.seek(0)
        tail = self._stderr.read().decode(errors="replace").strip().splitlines()[-3:]
        return CharanimError(
            f"{self.path}: ffmpeg ({self._encoder}) failed with exit code "
            f"{self._proc.returncode}: {' | '.join(tail) or 'no message'}"
        )

    def _write(self, frame: np.ndarray) -> None:
        try:
            self._proc.stdin.write(self._pixels(frame).tobytes())
        except (BrokenPipeError, OSError) as exc:
            raise self._failed() from exc

    def _finish(self) -> None:
        with contextlib.suppress(OSError):  # a dead ffmpeg is reported just below
            self._proc.stdin.close()
        if self._proc.wait() != 0:
            raise self._failed()
        self._stderr.close()
        self._temp.closers.clear()


def _pyav_has(encoder: str) -> bool:
    try:
        import av
    except ImportError:
        return False
    return encoder in av.codecs_available


@functools.cache
def _ffmpeg_with(encoder: str) -> str | None:
    """An ffmpeg executable that has ``encoder``: imageio-ffmpeg's, else one on PATH."""
    import shutil
    import subprocess

    candidates = []
    try:
        import imageio_ffmpeg

        candidates.append(imageio_ffmpeg.get_ffmpeg_exe())
    except (ImportError, RuntimeError):
        pass
    if (on_path := shutil.which("ffmpeg")) is not None:
        candidates.append(on_path)
    for exe in candidates:
        try:
            out = subprocess.run(
                [exe, "-hide_banner", "-encoders"], capture_output=True, timeout=30, check=True
            ).stdout.decode(errors="replace")
        except (OSError, subprocess.SubprocessError):
            continue
        if re.search(rf"\s{re.escape(encoder)}\s", out):
            return exe
    return None


def _video_writer(path: Path, suffix: str, kw: dict[str, Any]) -> FrameWriter:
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


class _GifWriter(FrameWriter):
    """Looping GIF through Pillow, streamed frame by frame."""

    codec = "gif"

    def __init__(self, path: Path, **kw: Any) -> None:
        if float(kw["fps"]) > MAX_GIF_FPS:
            raise InputError(
                f"{path}: a GIF cannot play faster than {MAX_GIF_FPS:g} fps (browsers slow "
                f"down shorter frame delays), got fps={float(kw['fps']):g}; lower fps or "
                "write .mp4/.webm"
            )
        self._fp: Any = None
        super().__init__(path, **kw)

    def _start(self, w: int, h: int) -> None:
        self._fp = open(self._temp.path, "wb")  # noqa: SIM115 - closed in _finish/discard
        self._temp.closers.append(self._fp.close)

    def _delay_cs(self, i: int) -> int:
        # Delays in 1/100 s rounded on the running clock, so they never drift: at 24 fps
        # 4, 4, 4, 5, 4, 4, 4, 5, ... centiseconds.
        return round((i + 1) * 100 / self.fps) - round(i * 100 / self.fps)

    def _write(self, frame: np.ndarray) -> None:
        if self.transparent:
            clear = frame[..., 3] < 128
            rgb = frame[..., :3].copy()
            rgb[clear] = 0
            im = _quantize(rgb, 255)
            idx = np.asarray(im).copy()
            idx[clear] = 255
            palette = im.getpalette() or []
            palette = palette[: 255 * 3] + [0] * (256 * 3 - len(palette[: 255 * 3]))
            im = Image.fromarray(idx, mode="P")
            im.putpalette(palette)
            params = {"transparency": 255, "disposal": 2}
        else:
            im = _quantize(self._rgb(frame), 256)
            params = {"disposal": 1}
        params["duration"] = 10 * self._delay_cs(self.n_frames)
        if self.n_frames == 0:
            header, _ = GifImagePlugin.getheader(im, None, {"loop": 0, "version": b"89a"})
            for chunk in header:
                self._fp.write(chunk)
        for chunk in GifImagePlugin.getdata(im, (0, 0), include_color_table=True, **params):
            self._fp.write(chunk)

    def _finish(self) -> None:
        self._fp.write(b";")
        self._fp.close()
        self._temp.closers.clear()


def _quantize(rgb: np.ndarray, colors: int) -> Image.Image:
    """An adaptive palette image of (H, W, 3) uint8 pixels.

    Median cut gives the best palettes of Pillow's quantizers but is slow on big frames
    (0.7 s at 720p), so the palette is cut from a box-filtered copy of at most ~100k
    pixels and the full frame is mapped onto it without dithering (dithering crawls from
    frame to frame): 45 ms at 720p, mean error 1.7 levels against 1.5 for the full cut
    and 2.9 for the fast octree.
    """
    im = Image.fromarray(rgb)
    factor = max(1, math.ceil(math.sqrt(rgb.shape[0] * rgb.shape[1] / 100_000)))
    sample = im.reduce(factor) if factor > 1 else im
    palette = sample.quantize(colors, method=Image.Quantize.MEDIANCUT)
    return im.quantize(palette=palette, dither=Image.Dither.NONE)


class _SpriteSheetWriter(FrameWriter):
    """Frames packed into one PNG grid."""

    codec = "png"

    def __init__(self, path: Path, *, sprite_sheet: tuple[int, int | None], **kw: Any) -> None:
        try:
            cols, rows = sprite_sheet
            cols = int(cols)
            rows = None if rows is None else int(rows)
        except (TypeError, ValueError) as exc:
            raise InputError(
                "sprite_sheet must be (cols, rows) integers (rows may be None), "
                f"got {sprite_sheet!r}"
            ) from exc
        if cols < 1 or (rows is not None and rows < 1):
            raise InputError(
                f"sprite_sheet must have at least one column and row, got {sprite_sheet!r}"
            )
        self.cols, self.rows = cols, rows
        self._cells: list[np.ndarray] = []
        super().__init__(path, **kw)
        if self._size is not None:
            self._check_sheet(*self._size, rows or 1)

    def _check_sheet(self, w: int, h: int, rows: int) -> None:
        sw, sh = w * self.cols, h * rows
        if sw > MAX_SHEET_SIDE or sh > MAX_SHEET_SIDE:
            raise InputError(
                f"{self.path}: a {self.cols}x{rows} sprite sheet of {w}x{h} frames is {sw}x{sh} "
                f"pixels, over the limit of {MAX_SHEET_SIDE} a side; use fewer cells or "
                "smaller frames"
            )

    def _start(self, w: int, h: int) -> None:
        self._check_sheet(w, h, self.rows or 1)

    @property
    def grid(self) -> tuple[int, int]:
        """(cols, rows) of the sheet as it will be written."""
        return self.cols, self.rows or max(1, -(-self.n_frames // self.cols))

    def _write(self, frame: np.ndarray) -> None:
        i = self.n_frames
        if self.rows is not None and i >= self.cols * self.rows:
            raise InputError(
                f"{self.path}: the {self.cols}x{self.rows} sprite sheet is full; frame {i} does "
                f"not fit (use more cells, or rows=None to grow the sheet)"
            )
        h, w = frame.shape[:2]
        if self.rows is None and i % self.cols == 0:
            self._check_sheet(w, h, i // self.cols + 1)
        self._cells.append(frame.copy() if self.transparent else self._rgb(frame).copy())

    def _finish(self) -> None:
        h, w = self._shape[:2]  # type: ignore[index]
        cols, rows = self.grid
        channels = 4 if self.transparent else 3
        sheet = np.zeros((rows * h, cols * w, channels), np.uint8)
        if not self.transparent:
            sheet[...] = self.background
        for i, cell in enumerate(self._cells):
            r, c = divmod(i, cols)
            sheet[r * h : (r + 1) * h, c * w : (c + 1) * w] = cell
        self._cells.clear()
        write_png(self._temp.path, sheet)
        self._notes.append(f"grid: {cols}x{rows} cells of {w}x{h}, row-major from the top left")

    def _stored_size(self, w: int, h: int) -> tuple[int, int]:
        return w, h


class _PngFolderWriter(FrameWriter):
    """One PNG per frame in a folder."""

    codec = "png"
    _folder = True

    def _check_target(self) -> None:
        p = self.path
        _check_parent(p)
        if p.exists() and not p.is_dir():
            raise InputError(f"{p}: exists and is not a folder")
        if p.is_dir():
            foreign = _foreign_files(p)
            if foreign:
                shown = ", ".join(foreign[:3]) + (" ..." if len(foreign) > 3 else "")
                raise InputError(
                    f"{p}: the folder holds files that are not charanim frames ({shown}); "
                    "write the frames to a new or empty folder"
                )
            if any(p.iterdir()) and not self.overwrite:
                raise InputError(
                    f"{p}: the folder already holds frames (pass overwrite=True to replace them)"
                )

    def _write(self, frame: np.ndarray) -> None:
        if self.n_frames >= MAX_PNG_FRAMES:
            raise InputError(f"{self.path}: at most {MAX_PNG_FRAMES} frames fit a PNG folder")
        arr = frame if self.transparent else self._rgb(frame)
        write_png(self._temp.path / f"frame_{self.n_frames:06d}.png", arr)

    def _commit(self) -> None:
        tmp, final = self._temp.path, self.path
        if final.is_dir():
            # Re-check: the folder may have changed since open_writer().
            self._check_target()
            swap_in_folder(tmp, final, _remove_frame_folder)
        else:
            os.rename(tmp, final)
        self._temp.path = None  # type: ignore[assignment]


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
        output is an opaque MP4 or WebM of even size written with PyAV: the frames then
        arrive converted (:meth:`FrameWriter.write_yuv420p`), which spares a colour
        conversion and two copies of every frame.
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
    write: Callable[[np.ndarray], None] = writer.write
    if callable(planar) and not transparent and writer.takes_yuv420p(getattr(frames, "size", None)):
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
    "SUPPORTED_OUTPUTS",
    "FrameWriter",
    "WriteReport",
    "open_writer",
    "write_video",
]
