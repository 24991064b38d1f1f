"""File-system steps shared by the writers that must never lose the user's files."""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from pathlib import Path


def swap_in_folder(new: Path, final: Path, discard: Callable[[Path], object]) -> None:
    """Replace the existing folder ``final`` by the complete folder ``new``.

    ``final`` is first moved aside to a hidden sibling, then ``new`` takes its name; if
    that fails the old folder is put back, so ``final`` always names a whole folder.
    Only then is the old folder handed to ``discard`` (which removes what it may).

    Parameters
    ----------
    new : Path
        A finished folder beside ``final`` (same file system, so renames are atomic).
    final : Path
        An existing folder.
    discard : callable
        Called with the moved-aside old folder once ``new`` is in place.
    """
    old = final.with_name(f".{final.name}.{uuid.uuid4().hex[:12]}.old")
    os.rename(final, old)
    try:
        os.rename(new, final)
    except BaseException:
        os.rename(old, final)
        raise
    discard(old)
