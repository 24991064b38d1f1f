"""Outputs made of pictures, with Pillow only: a looping GIF, a PNG sprite sheet and a folder
of PNG frames."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from PIL import GifImagePlugin, Image

from charanim._fs import swap_in_folder
from charanim.errors import InputError
from charanim.image import write_png
from charanim.writers.base import (
    MAX_GIF_FPS,
    MAX_PNG_FRAMES,
    MAX_SHEET_SIDE,
    FrameWriter,
    _check_parent,
)
from charanim.writers.temp import _foreign_files, _remove_frame_folder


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
