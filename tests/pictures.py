"""Crafted picture files for the tests of bad input (shared by every suite)."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path


def png_with_header(path: Path, width: int, height: int) -> Path:
    """A PNG whose IHDR claims ``width`` x ``height`` (valid CRC) over a 1-pixel body.

    Readers learn the size from the header alone, so a huge picture can be tested without
    allocating it.
    """
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    body = zlib.compress(b"\x00\x00")
    idat = b"IDAT" + body
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n")
        f.write(struct.pack(">I", len(ihdr)) + chunk + struct.pack(">I", zlib.crc32(chunk)))
        f.write(struct.pack(">I", len(body)) + idat + struct.pack(">I", zlib.crc32(idat)))
        f.write(struct.pack(">I", 0) + b"IEND" + struct.pack(">I", zlib.crc32(b"IEND")))
    return path
