"""Reading Biovision Hierarchy (BVH) motion files.

A BVH file has two parts (Meredith & Maddock, "Motion Capture File Formats Explained",
2001, §2.2; Biovision's original description):

* ``HIERARCHY``: a tree of ``ROOT``/``JOINT`` blocks, each with an ``OFFSET x y z`` from
  its parent and a ``CHANNELS n name...`` line, and leaf ``End Site`` blocks holding only
  an ``OFFSET``;
* ``MOTION``: ``Frames: F``, ``Frame Time: dt`` and then one line per frame holding the
  values of every channel, in the order the CHANNELS lines appear in the hierarchy.

:func:`read_bvh` reads what real exporters write: any channel count and rotation order
per joint, position channels on any joint (they replace its OFFSET), End Sites, CRLF, LF
or both in one file, scientific notation, frame times such as ``.0083333``. The MOTION
block is parsed in blocks of 1 MiB by numpy's C reader into a preallocated ``(F, C)``
array, so the peak memory stays close to that array's size (about the file's size); a
block that fails is re-read by a vectorised checker that counts the values on every line
and names the first bad one. Anything malformed raises :class:`~charanim.errors.BVHError`
naming the file and the line, and so does anything out of the bounds a real capture stays
within, checked before it is used: nesting over :data:`MAX_DEPTH` joints, a frame time
outside :data:`MIN_FRAME_TIME`..:data:`MAX_FRAME_TIME`, a rotation over
:data:`MAX_ROTATION_DEG` degrees or a position or OFFSET over :data:`MAX_COORDINATE` units.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from charanim.errors import BVHError
from charanim.motion.bvh_frames import _MotionParser
from charanim.motion.kinematics import FloatArray, forward_kinematics

#: The channel names BVH defines (matched case-insensitively, stored in this spelling).
CHANNEL_NAMES = (
    "Xposition",
    "Yposition",
    "Zposition",
    "Xrotation",
    "Yrotation",
    "Zrotation",
)
_CHANNEL_BY_LOWER = {c.lower(): c for c in CHANNEL_NAMES}

#: Suffix of the name given to an End Site: ``"Head/End"`` is the End Site below ``Head``.
END_SITE_SUFFIX = "/End"

#: Deepest joint nesting read (a real skeleton is a few dozen joints deep; a deeper file is a
#: mistake or an attack, and would exhaust Python's stack).
MAX_DEPTH = 200

#: Frame times accepted, in seconds: 10,000 to 0.1 frames per second.
MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-4, 10.0

#: Largest magnitude of a rotation channel, in degrees (about 2,800 turns: an exporter that
#: unwraps the angles of a spinning joint stays far below it).
MAX_ROTATION_DEG = 1e6

#: Largest magnitude of a position channel or an OFFSET, in file units (1,000 km in
#: millimetres).
MAX_COORDINATE = 1e9

_FRAMES_RE = re.compile(rb"^\s*frames\s*:\s*(\S*)\s*$", re.IGNORECASE)
_FRAME_TIME_RE = re.compile(rb"^\s*frame\s+time\s*:\s*(\S*)\s*$", re.IGNORECASE)


@dataclass(frozen=True, eq=False)
class BVH:
    """The raw content of a BVH file: its skeleton and its channel values.

    End Sites are joints too, named ``"<parent>/End"``, with no channels, so every
    per-joint array covers them.

    Attributes
    ----------
    name : str
        The file's name (e.g. ``"walk.bvh"``), used in messages.
    joint_names : tuple of J str
        Joint names in file order (depth first; parents before children).
    parents : (J,) int array
        Index of each joint's parent, ``-1`` for a root.
    offsets : (J, 3) float array
        Each joint's OFFSET from its parent, in file units.
    channels : tuple of J tuples of str
        Each joint's channel names in file order, spelled as in :data:`CHANNEL_NAMES`.
    channel_start : (J,) int array
        Column of :attr:`motion` holding each joint's first channel.
    is_end_site : (J,) bool array
        True for End Sites.
    frame_time : float
        Seconds per frame.
    motion : (F, C) float array
        The channel values of every frame (rotations in degrees).
    """

    name: str
    joint_names: tuple[str, ...]
    parents: NDArray[np.intp]
    offsets: FloatArray
    channels: tuple[tuple[str, ...], ...]
    channel_start: NDArray[np.intp]
    is_end_site: NDArray[np.bool_]
    frame_time: float
    motion: FloatArray
    _index: dict[str, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_index", {n: i for i, n in enumerate(self.joint_names)})
        for a in (self.parents, self.offsets, self.channel_start, self.is_end_site, self.motion):
            a.flags.writeable = False

    @property
    def n_frames(self) -> int:
        """Number of frames F."""
        return int(self.motion.shape[0])

    @property
    def n_channels(self) -> int:
        """Number of channels C (columns of :attr:`motion`)."""
        return int(self.motion.shape[1])

    def index(self, joint: str) -> int:
        """Index of a joint (or End Site) by name; ``KeyError`` if absent."""
        return self._index[joint]

    def children(self, joint: int) -> list[int]:
        """Indices of the direct children of joint ``joint``, in file order."""
        return [int(c) for c in np.flatnonzero(self.parents == joint)]

    def forward_kinematics(self) -> tuple[FloatArray, FloatArray]:
        """World positions and orientations of every joint, in the file's own axes.

        Returns
        -------
        positions : (F, J, 3) float array
            World joint positions in file units (End Sites included).
        rotations : (F, J, 3, 3) float array
            World joint orientations; an End Site has its parent's.
        """
        return forward_kinematics(
            self.parents, self.offsets, self.channels, self.channel_start, self.motion
        )


def read_bvh(path: str | os.PathLike[str]) -> BVH:
    """Read a BVH file.

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    BVH
        The hierarchy and the ``(F, C)`` channel values.

    Raises
    ------
    BVHError
        If the file cannot be read or is malformed; the message reads
        ``"<file> line <n>: <what is wrong>"``.
    """
    path = Path(path)
    name = path.name
    try:
        f = path.open("rb")
    except OSError as e:
        raise BVHError(f"{name}: cannot open {path}: {e.strerror or e}") from None
    with f:
        try:
            file_size = os.fstat(f.fileno()).st_size
            return _Reader(f, name, file_size).read()
        except OSError as e:
            raise BVHError(f"{name}: cannot read {path}: {e.strerror or e}") from None


class _Reader:
    """One pass over a BVH file: the hierarchy line by line, then MOTION in blocks."""

    def __init__(self, f, name: str, file_size: int) -> None:
        self.f = f
        self.name = name
        self.file_size = file_size
        self.line_no = 0

    def error(self, line: int, message: str) -> BVHError:
        return BVHError(f"{self.name} line {line}: {message}")

    def _readline(self) -> bytes | None:
        raw = self.f.readline()
        if not raw:
            return None
        self.line_no += 1
        if self.line_no == 1 and raw.startswith(b"\xef\xbb\xbf"):
            raw = raw[3:]
        return raw

    # -- HIERARCHY ---------------------------------------------------------------------

    def _hierarchy_tokens(self) -> tuple[list[tuple[str, int]], int]:
        """Tokens of the hierarchy up to the MOTION line, and that line's number."""
        tokens: list[tuple[str, int]] = []
        depth = 0
        while True:
            raw = self._readline()
            if raw is None:
                last = max(self.line_no, 1)
                if not tokens:
                    raise self.error(last, "empty file (missing HIERARCHY)")
                if tokens[0][0].upper() != "HIERARCHY":
                    raise self.error(tokens[0][1], f"missing HIERARCHY (found '{tokens[0][0]}')")
                raise self.error(last, "no MOTION section")
            words = raw.decode("utf-8", errors="replace").split()
            if not words:
                continue
            head = words[0].upper()
            if head == "MOTION":
                if len(words) > 1:
                    raise self.error(self.line_no, f"unexpected '{words[1]}' after MOTION")
                return tokens, self.line_no
            if depth == 0 and tokens and head not in ("ROOT", "{", "}", "HIERARCHY"):
                # the hierarchy is closed: only another ROOT or MOTION may follow. Stopping
                # here keeps a file without MOTION from being tokenised in full.
                if tokens[0][0].upper() != "HIERARCHY":
                    raise self.error(tokens[0][1], f"missing HIERARCHY (found '{tokens[0][0]}')")
                raise self.error(
                    self.line_no, f"no MOTION section (expected MOTION, found '{words[0][:40]}')"
                )
            depth += words.count("{") - words.count("}")
            i = 0
            while i < len(words):
                w = words[i]
                if w.upper() in ("ROOT", "JOINT"):
                    rest = words[i + 1 :]
                    brace = bool(rest) and rest[-1] == "{"
                    if brace:
                        rest = rest[:-1]
                    tokens.append((w.upper(), self.line_no))
                    tokens.append((" ".join(rest), self.line_no))
                    if brace:
                        tokens.append(("{", self.line_no))
                    break
                if w.upper() == "CHANNELS":
                    # the channel list is the rest of the line; a sentinel marks its end
                    tokens.append(("CHANNELS", self.line_no))
                    tokens.extend((x, self.line_no) for x in words[i + 1 :])
                    tokens.append(("\n", self.line_no))
                    break
                tokens.append((w, self.line_no))
                i += 1

    def _parse_hierarchy(self, tokens: list[tuple[str, int]], motion_line: int):
        names: list[str] = []
        parents: list[int] = []
        offsets: list[tuple[float, float, float]] = []
        channels: list[tuple[str, ...]] = []
        end_site: list[bool] = []
        seen: dict[str, int] = {}
        depth: list[int] = []  # nesting level of each joint (a root is 1)
        pos = 0

        def peek() -> tuple[str, int]:
            if pos < len(tokens):
                return tokens[pos]
            return ("", motion_line)

        def take(what: str) -> tuple[str, int]:
            nonlocal pos
            if pos >= len(tokens):
                raise self.error(
                    motion_line, f"unbalanced braces: hierarchy ends before {what} (at MOTION)"
                )
            tok = tokens[pos]
            pos += 1
            return tok

        def expect(word: str) -> int:
            tok, line = take(f"'{word}'")
            if tok.upper() != word.upper():
                raise self.error(line, f"expected '{word}', found '{tok}'")
            return line

        def number(tok: str, line: int, what: str) -> float:
            try:
                v = float(tok)
            except ValueError:
                raise self.error(line, f"{what}: '{tok}' is not a number") from None
            if not math.isfinite(v):
                raise self.error(line, f"{what}: '{tok}' is not finite")
            if abs(v) > MAX_COORDINATE:
                raise self.error(line, f"{what}: {tok} is out of range (|v| > {MAX_COORDINATE:g})")
            return v

        def joint_body(index: int, joint_name: str) -> None:
            nonlocal pos
            expect("{")
            have_offset = False
            while True:
                tok, line = take(f"'}}' closing {joint_name}")
                key = tok.upper()
                if key == "}":
                    break
                if key == "OFFSET":
                    vals = []
                    for _ in range(3):
                        t, ln = take("the OFFSET values")
                        vals.append(number(t, ln, f"OFFSET of {joint_name}"))
                    offsets[index] = (vals[0], vals[1], vals[2])
                    have_offset = True
                elif key == "CHANNELS":
                    if end_site[index]:
                        raise self.error(line, "an End Site has no CHANNELS")
                    listed = []
                    while peek()[0] != "\n":
                        listed.append(take("")[0])
                    pos += 1
                    channels[index] = self._channels(listed, line, joint_name)
                elif key in ("JOINT", "END") and not end_site[index]:
                    if key == "JOINT":
                        child_name, cline = take("a joint name")
                        if not child_name:
                            raise self.error(cline, "JOINT without a name")
                    else:
                        site, cline = take("'Site'")
                        if site.upper() != "SITE":
                            raise self.error(cline, f"expected 'End Site', found 'End {site}'")
                        child_name = joint_name + END_SITE_SUFFIX
                        k = 2
                        while child_name in seen:
                            child_name = f"{joint_name}{END_SITE_SUFFIX}{k}"
                            k += 1
                    add(child_name, index, cline, key == "END")
                elif key == "ROOT":
                    raise self.error(line, f"unbalanced braces: ROOT inside {joint_name}")
                else:
                    raise self.error(line, f"unexpected '{tok}' in {joint_name}")
            if not have_offset:
                raise self.error(line, f"{joint_name} has no OFFSET")

        def add(joint_name: str, parent: int, line: int, is_end: bool) -> None:
            if joint_name in seen:
                raise self.error(line, f"duplicate joint name '{joint_name}'")
            level = 1 if parent < 0 else depth[parent] + 1
            if level > MAX_DEPTH:
                raise self.error(line, f"the hierarchy is nested more than {MAX_DEPTH} joints deep")
            depth.append(level)
            index = len(names)
            seen[joint_name] = index
            names.append(joint_name)
            parents.append(parent)
            offsets.append((0.0, 0.0, 0.0))
            channels.append(())
            end_site.append(is_end)
            joint_body(index, joint_name)

        if not tokens or tokens[0][0].upper() != "HIERARCHY":
            first = tokens[0] if tokens else ("MOTION", motion_line)
            raise self.error(first[1], f"missing HIERARCHY (file starts with '{first[0]}')")
        pos = 1
        while pos < len(tokens):
            tok, line = take("ROOT")
            if tok == "}":
                raise self.error(line, "unbalanced braces: '}' without a matching '{'")
            if tok != "ROOT":
                raise self.error(line, f"expected 'ROOT', found '{tok}'")
            root_name, rline = take("a root name")
            if not root_name:
                raise self.error(rline, "ROOT without a name")
            add(root_name, -1, rline, False)
        if not names:
            raise self.error(motion_line, "the hierarchy has no ROOT")
        return names, parents, offsets, channels, end_site

    def _channels(self, listed: list[str], line: int, joint_name: str) -> tuple[str, ...]:
        if not listed:
            raise self.error(line, "bad CHANNELS line: no channel count")
        try:
            n = int(listed[0])
        except ValueError:
            raise self.error(
                line, f"bad CHANNELS line: channel count '{listed[0]}' is not an integer"
            ) from None
        got = listed[1:]
        if n < 0 or n != len(got):
            raise self.error(line, f"bad CHANNELS line: declares {n} channels but lists {len(got)}")
        out = []
        for c in got:
            canon = _CHANNEL_BY_LOWER.get(c.lower())
            if canon is None:
                raise self.error(line, f"unknown channel '{c}' on {joint_name}")
            if canon in out:
                raise self.error(line, f"channel '{canon}' repeated on {joint_name}")
            out.append(canon)
        return tuple(out)

    # -- MOTION ------------------------------------------------------------------------

    def _header_line(self, regex: re.Pattern[bytes], what: str) -> bytes:
        while True:
            raw = self._readline()
            if raw is None:
                raise self.error(max(self.line_no, 1), f"expected '{what}', found end of file")
            if raw.strip():
                break
        m = regex.match(raw)
        if m is None:
            text = raw.decode("utf-8", errors="replace").strip()
            raise self.error(self.line_no, f"expected '{what}', found '{text[:40]}'")
        return m.group(1)

    def read(self) -> BVH:
        tokens, motion_line = self._hierarchy_tokens()
        names, parents, offsets, channels, end_site = self._parse_hierarchy(tokens, motion_line)
        counts = [len(c) for c in channels]
        starts = np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.intp)
        n_channels = int(sum(counts))
        if n_channels == 0:
            raise self.error(motion_line, "the hierarchy declares no channels")

        raw = self._header_line(_FRAMES_RE, "Frames: <count>")
        try:
            n_frames = int(raw)
        except ValueError:
            raise self.error(
                self.line_no, f"frame count '{raw.decode(errors='replace')}' is not an integer"
            ) from None
        if n_frames <= 0:
            raise self.error(self.line_no, f"zero frames (Frames: {n_frames})")
        frames_line = self.line_no
        # every value takes at least two bytes ("0 "), so a count the file cannot hold is
        # rejected before allocating for it
        if n_frames * n_channels > self.file_size // 2 + 1:
            raise self.error(
                frames_line,
                f"Frames: {n_frames} x {n_channels} channels is more than the file can hold "
                "(truncated motion?)",
            )
        raw = self._header_line(_FRAME_TIME_RE, "Frame Time: <seconds>")
        text = raw.decode(errors="replace")
        try:
            frame_time = float(text)
        except ValueError:
            raise self.error(self.line_no, f"frame time '{text}' is not a number") from None
        if not (math.isfinite(frame_time) and frame_time > 0):
            raise self.error(self.line_no, f"frame time {text} is not a positive number")
        if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
            raise self.error(
                self.line_no,
                f"frame time {text} s is out of range ({MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g} "
                f"s, i.e. {1 / MIN_FRAME_TIME:g} to {1 / MAX_FRAME_TIME:g} frames per second)",
            )

        limit = np.array(
            [
                MAX_ROTATION_DEG if c.endswith("rotation") else MAX_COORDINATE
                for cs in channels
                for c in cs
            ]
        )
        labels = [f"{n} {c}" for n, cs in zip(names, channels, strict=True) for c in cs]
        motion = _MotionParser(self, n_frames, n_channels, limit, labels).parse()
        return BVH(
            name=self.name,
            joint_names=tuple(names),
            parents=np.asarray(parents, dtype=np.intp),
            offsets=np.asarray(offsets, dtype=np.float64).reshape(-1, 3),
            channels=tuple(channels),
            channel_start=starts,
            is_end_site=np.asarray(end_site, dtype=bool),
            frame_time=frame_time,
            motion=motion,
        )


__all__ = [
    "BVH",
    "CHANNEL_NAMES",
    "END_SITE_SUFFIX",
    "MAX_COORDINATE",
    "MAX_DEPTH",
    "MAX_FRAME_TIME",
    "MAX_ROTATION_DEG",
    "MIN_FRAME_TIME",
    "read_bvh",
]
