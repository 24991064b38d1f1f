"""Temporaries beside the output: nothing half-written ever sits under the final name."""

from __future__ import annotations

import contextlib
import logging
import os
import re
from collections.abc import Callable
from pathlib import Path

from charanim._fs import sweep_partials
from charanim.errors import CharanimError, InputError

_log = logging.getLogger("charanim.video")  # the name it has always logged under

_FRAME_NAME = re.compile(r"frame_\d{6}\.png\Z")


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
