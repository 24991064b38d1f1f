"""What a batch has done so far: ``OUT/batch.json``, the hashes of the jobs' inputs, and
atomic writes.

``batch.json`` (format ``charanim.batch/1``) maps every output name to its job, its state
(``pending`` from the start of a run until the job ends, so a ``pending`` entry read back
means the run was stopped before the job finished; then ``done`` or ``failed``), the key
of its inputs (a SHA-256 over the bytes of the picture, joints, mask and clip files and
the job's options), its seconds, its error and the warnings it logged.
It is rewritten whole after each job, through a temporary file renamed over it, so a
batch killed at any moment leaves the manifest of the jobs finished before. It holds one
job per line, and each job's line is kept serialised until the job changes, so a rewrite
costs a join and a write, not an encoding of every job (10,000 jobs: ~1 s a save with
``json.dumps(indent=1)``, a few ms this way).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path
from typing import Any, Final

from charanim.errors import InputError

__all__ = [
    "FORMAT",
    "MANIFEST",
    "STATES",
    "Manifest",
    "atomic_write_bytes",
    "atomic_write_text",
    "file_hash",
    "files_hash",
    "text_hash",
]

#: The manifest's format tag.
FORMAT: Final[str] = "charanim.batch/1"
#: The manifest's name inside the batch folder.
MANIFEST: Final[str] = "batch.json"
#: The states a job can be in.
STATES: Final[tuple[str, ...]] = ("pending", "done", "failed")

_CHUNK = 1 << 20
_hashes: dict[tuple[str, int, int, int, int], str] = {}


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary beside it, flushed, then renamed."""
    p = Path(path)
    tmp = p.with_name(f".{p.name}.partial-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def file_hash(path: str | os.PathLike[str]) -> str:
    """The SHA-256 of a file's bytes (hex), remembered while its inode, size and times stay."""
    p = Path(path)
    st = p.stat()
    memo = (os.fspath(p.resolve()), st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
    if memo not in _hashes:
        h = hashlib.sha256()
        with open(p, "rb") as f:
            while block := f.read(_CHUNK):
                h.update(block)
        _hashes[memo] = h.hexdigest()
    return _hashes[memo]


def files_hash(files: dict[str, Path]) -> str:
    """One SHA-256 over named files: each name with the hash of its bytes."""
    return text_hash(json.dumps({k: file_hash(v) for k, v in sorted(files.items())}))


def text_hash(text: str) -> str:
    """The SHA-256 of a text (hex)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class Manifest:
    """``OUT/batch.json``: the jobs of a batch folder and their states.

    Parameters
    ----------
    folder : Path
        The batch folder; its manifest is read if there is one.

    Raises
    ------
    InputError
        A ``batch.json`` that is not a charanim batch manifest (it is never overwritten).
    """

    def __init__(self, folder: Path) -> None:
        self.path = folder / MANIFEST
        self.jobs: dict[str, dict[str, Any]] = {}
        self._lines: dict[str, str] = {}  # each job's line in the file, until it changes
        if self.path.exists():
            try:
                doc = json.loads(self.path.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, ValueError) as exc:
                raise InputError(
                    f"{self.path}: not a charanim batch manifest ({exc}); remove it or choose "
                    "another output folder"
                ) from None
            if not isinstance(doc, dict) or doc.get("format") != FORMAT:
                raise InputError(
                    f"{self.path}: not a charanim batch manifest (format {FORMAT} expected); "
                    "remove it or choose another output folder"
                )
            jobs = doc.get("jobs")
            if not isinstance(jobs, dict) or not all(isinstance(v, dict) for v in jobs.values()):
                raise InputError(f"{self.path}: 'jobs' must map output names to jobs")
            self.jobs = jobs

    def finished(self, output: str, key: str, *, retry_failed: bool) -> str | None:
        """``"done"`` or ``"failed"`` when the job need not run again, else None.

        A job is finished when the manifest holds it with the same inputs' key, and it is
        done with its output still there, or it failed and failures are not retried.
        """
        entry = self.jobs.get(output)
        if entry is None or entry.get("key") != key:
            return None
        state = entry.get("state")
        if state == "done" and (self.path.parent / output).exists():
            return "done"
        if state == "failed" and not retry_failed:
            return "failed"
        return None

    def update(self, name: str, /, **fields: Any) -> None:
        """Set fields of one job's entry (kept in memory until :meth:`save`)."""
        entry = self.jobs.setdefault(name, {})
        entry.update(fields)
        entry["updated"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        self._lines.pop(name, None)

    def _line(self, name: str) -> str:
        line = self._lines.get(name)
        if line is None:
            line = self._lines[name] = f"  {json.dumps(name)}: {json.dumps(self.jobs[name])}"
        return line

    def save(self) -> None:
        """Write the manifest atomically: ``{"format": ..., "jobs": {...}}``, one job a
        line, by output name."""
        lines = ",\n".join(self._line(name) for name in sorted(self.jobs))
        text = f'{{"format": {json.dumps(FORMAT)}, "jobs": {{\n{lines}\n}}}}\n'
        atomic_write_text(self.path, text)
