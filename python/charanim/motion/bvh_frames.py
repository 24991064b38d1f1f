"""The ``MOTION`` frame lines of a BVH file (:mod:`charanim.motion.bvh`), parsed in blocks of
1 MiB by numpy's C reader into a preallocated ``(F, C)`` array; a block that fails is re-read
by a vectorised checker that counts the values on every line and names the first bad one."""

from __future__ import annotations

import io
import re
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from charanim.motion.kinematics import FloatArray

if TYPE_CHECKING:
    from charanim.motion.bvh import _Reader

_BLOCK_BYTES = 1 << 20  # MOTION is parsed in blocks of about this many bytes
#: Bytes that Python's str.splitlines, and so numpy.loadtxt, take for line breaks beside CR
#: and LF (vertical tab, form feed, the file/group/record separators, latin-1's NEL).
_ODD_BREAK_RE = re.compile(rb"[\x0b\x0c\x1c\x1d\x1e\x85]")


class _MotionParser:
    """The frame lines, parsed block by block into a preallocated (F, C) array."""

    def __init__(
        self,
        reader: _Reader,
        n_frames: int,
        n_channels: int,
        limit: FloatArray,
        labels: list[str],
    ) -> None:
        self.r = reader
        self.limit = limit  # (C,) largest magnitude of each channel
        self.labels = labels  # (C,) "<joint> <channel>", for messages
        self.n_frames = n_frames
        self.n_channels = n_channels
        self.out = np.empty(n_frames * n_channels, dtype=np.float64)
        self.frames = 0  # frames parsed so far
        self.next_line = reader.line_no + 1  # file line number of the next line to parse
        self.last_frame_line = reader.line_no

    def parse(self) -> FloatArray:
        f = self.r.f
        carry = b""
        while True:
            block = f.read(_BLOCK_BYTES)
            if not block:
                break
            block = carry + block
            cut = block.rfind(b"\n")
            if cut < 0:
                carry = block
                continue
            carry = block[cut + 1 :]
            self._lines(block[: cut + 1])
        if carry:
            self._lines(carry)
        if self.frames < self.n_frames:
            raise self.r.error(
                self.last_frame_line + 1,
                f"truncated motion: Frames: {self.n_frames} declared but the file ends after "
                f"{self.frames} frames",
            )
        return self.out.reshape(self.n_frames, self.n_channels)

    def _lines(self, chunk: bytes) -> None:
        """Parse whole lines (``chunk`` ends with a newline or at the end of the file)."""
        first_line = self.next_line
        self.next_line += chunk.count(b"\n") + (0 if chunk.endswith(b"\n") else 1)
        values = self._fast(chunk)
        if values is None:
            values = self._checked(chunk, first_line)
        if len(values) == 0:
            return
        start = self.frames * self.n_channels
        self.out[start : start + values.size] = values.ravel()
        self.frames += len(values)
        self.last_frame_line = first_line + chunk.count(b"\n", 0, len(chunk.rstrip()))

    def _fast(self, chunk: bytes) -> FloatArray | None:
        """numpy's C reader; None where anything is off (the checked path then says what)."""
        if not chunk.strip():
            return np.empty((0, self.n_channels))
        if _ODD_BREAK_RE.search(chunk):
            # numpy's reader splits lines at these too (and warns when that leaves none)
            return None
        try:
            values = np.loadtxt(io.BytesIO(chunk), dtype=np.float64, comments=None, ndmin=2)
        except ValueError:
            return None
        ok = (
            values.shape[1] == self.n_channels
            and self.frames + len(values) <= self.n_frames
            and (np.abs(values) <= self.limit).all()  # False for NaN too
        )
        return values if ok else None

    def _checked(self, chunk: bytes, first_line: int) -> FloatArray:
        """Count the values on every line (vectorised), then parse; raise naming the line."""
        buf = np.frombuffer(chunk, dtype=np.uint8)
        newline = np.flatnonzero(buf == 10)
        line_start = np.concatenate(([0], newline + 1))
        if line_start[-1] == len(buf):
            line_start = line_start[:-1]
        ws = buf <= 32  # space, tab, CR, LF and other control bytes separate values
        token_start = np.empty_like(ws)
        token_start[0] = not ws[0]
        np.greater(ws[:-1], ws[1:], out=token_start[1:])
        del ws
        counts = np.add.reduceat(token_start, line_start, dtype=np.intp)
        del token_start
        frame_lines = np.flatnonzero(counts)  # blank lines are skipped
        if len(frame_lines) == 0:
            return np.empty((0, self.n_channels))
        wrong = np.flatnonzero(counts[frame_lines] != self.n_channels)
        room = self.n_frames - self.frames
        if len(frame_lines) > room and (len(wrong) == 0 or wrong[0] >= room):
            raise self.r.error(
                first_line + int(frame_lines[room]),
                f"more frame lines than Frames: {self.n_frames} declares",
            )
        if len(wrong):
            k = int(frame_lines[wrong[0]])
            raise self.r.error(
                first_line + k,
                f"expected {self.n_channels} values, got {int(counts[k])}",
            )
        n_values = len(frame_lines) * self.n_channels
        try:
            values = np.fromstring(chunk, dtype=np.float64, sep=" ")
        except ValueError:
            values = None
        if values is None or len(values) != n_values:
            self._find_bad_token(chunk, first_line)
            raise self.r.error(first_line, "cannot parse the frame values")
        bad = np.flatnonzero(~np.isfinite(values))
        if len(bad):
            line_k = int(frame_lines[bad[0] // self.n_channels])
            column = int(bad[0] % self.n_channels)
            token = _line_text(chunk, line_start, line_k).split()[column]
            raise self.r.error(
                first_line + line_k,
                f"value {column + 1} ('{token}') is not finite",
            )
        values = values.reshape(-1, self.n_channels)
        over = np.flatnonzero((np.abs(values) > self.limit).any(axis=1))
        if len(over):
            row = int(over[0])
            column = int(np.flatnonzero(np.abs(values[row]) > self.limit)[0])
            line_k = int(frame_lines[row])
            token = _line_text(chunk, line_start, line_k).split()[column]
            unit = " degrees" if self.labels[column].endswith("rotation") else ""
            raise self.r.error(
                first_line + line_k,
                f"value {column + 1} ('{token[:40]}', {self.labels[column]}) is out of range "
                f"(|v| > {self.limit[column]:g}{unit})",
            )
        return values

    def _find_bad_token(self, chunk: bytes, first_line: int) -> None:
        """Slow path, only on a parse failure: name the line and value that failed."""
        for k, line in enumerate(chunk.split(b"\n")):
            for column, tok in enumerate(line.split()):
                try:
                    ok = len(np.fromstring(tok, dtype=np.float64, sep=" ")) == 1
                except ValueError:
                    ok = False
                if not ok:
                    # control bytes escaped, so that the message shows them
                    text = tok.decode("utf-8", errors="replace").encode("unicode_escape").decode()
                    raise self.r.error(
                        first_line + k, f"value {column + 1} ('{text[:40]}') is not a number"
                    )


def _line_text(chunk: bytes, line_start: NDArray[np.intp], k: int) -> str:
    end = int(line_start[k + 1]) if k + 1 < len(line_start) else len(chunk)
    return chunk[int(line_start[k]) : end].decode("utf-8", errors="replace")
