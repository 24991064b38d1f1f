"""The base of every writer: the limits, the report, the checks of the arguments and of the
frames, and the final rename (see :mod:`charanim.video` for what each output holds)."""

from __future__ import annotations

import math
import os
import time
import weakref
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from charanim.errors import InputError
from charanim.writers.temp import _Temp

#: Largest frame accepted, in pixels a side, for every format.
MAX_FRAME_SIDE = 8192
#: Largest sprite sheet, in pixels a side (the texture limit of most GPUs and engines).
MAX_SHEET_SIDE = 16384
#: Highest frame rate accepted; GIF is further limited to :data:`MAX_GIF_FPS`.
MAX_FPS = 1000.0
#: Lowest frame rate accepted (below it a rational time base rounds to zero).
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
        opaque MP4 (any size: an odd one as planes padded to even) or WebM (an even size)
        written through PyAV."""
        return False

    def write_yuv420p(self, planes: np.ndarray, size: tuple[int, int] | None = None) -> None:
        """Append one frame given as planar YUV 4:2:0 (BT.709, limited range).

        Parameters
        ----------
        planes : (3 * H // 2, W) uint8 array
            ``H`` rows of luma, then the ``Cb`` and ``Cr`` planes, each ``(H // 2, W // 2)``
            stored row after row, as :meth:`charanim.render.Renderer.render_yuv420p` makes
            them. ``W`` and ``H`` must be even; every frame must have the size of the first.
        size : (width, height), optional
            The frame's own size, when it is odd and ``planes`` hold it padded to even (one
            column on the right, one row at the bottom), as an MP4 stores it
            (:meth:`charanim.animate.Animation.yuv420p_frames` with ``padding``); the report
            then says so as it does for padded RGBA frames. Default: the planes' size.

        Raises
        ------
        InputError
            This writer takes RGBA frames only (see :meth:`takes_yuv420p`), or the planes
            are malformed.
        """
        if self._closed:
            raise InputError(f"{self.path}: the writer is closed")
        try:
            w, h = self._check_planes(planes, size)
            if not self.takes_yuv420p((w, h)):
                raise InputError(
                    f"{self.path}: this writer takes RGBA frames, not yuv420p planes (only an "
                    "opaque .mp4, or .webm of even size, does)"
                )
            if self._shape is None:
                self._shape = (h, w, 3)
                self._start(w, h)
            self._write_planes(np.ascontiguousarray(planes))
        except BaseException:
            self.abort()
            raise
        self.n_frames += 1

    def _check_planes(self, planes: object, size: tuple[int, int] | None = None) -> tuple[int, int]:
        """The frame's size (width, height): ``size``, or the planes' own."""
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
        if size is not None:
            sw, sh = (int(v) for v in size)
            if (w, h) != (sw + sw % 2, sh + sh % 2):
                raise InputError(
                    f"frame {i}: yuv420p planes of {w}x{h} are not a {sw}x{sh} frame padded to "
                    "an even size"
                )
            w, h = sw, sh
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
