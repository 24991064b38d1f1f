"""File-system steps shared by the writers that must never lose the user's files.

* :func:`refuse_clashes`: every command resolves its outputs against its inputs before it
  writes anything, so that no output lands on the picture, the clip, the joints file, a file
  of the character being read, or another output of the same run.
* :func:`partial_name` / :func:`sweep_partials`: a writer's temporary beside its output is
  named ``.NAME.partial-PID...``; the next writer of the same output removes those left by
  processes that no longer run (killed with SIGKILL, or a machine that lost power).
* :func:`swap_in_folder`: replace a folder by a finished one without a moment where
  neither exists.
"""

from __future__ import annotations

import os
import re
import shutil
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from charanim.errors import InputError


@dataclass(frozen=True)
class Output:
    """A path a run is about to write.

    Attributes
    ----------
    what : str
        How the user named it, for the message: ``"-o"``, ``"--export-rig"``.
    path : Path
    folder : bool
        A folder the run fills or replaces: every input inside it clashes (or only those
        whose name, directly inside the folder, matches ``names``).
    names : re.Pattern, optional
        The names the run writes inside a folder output (None: any).
    """

    what: str
    path: Path
    folder: bool = False
    names: re.Pattern[str] | None = None


def _resolved(path: Path) -> Path:
    return Path(os.path.normcase(os.path.abspath(Path(path).expanduser().resolve())))


def same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """Whether two paths name one file: the same path once links are followed, or two
    names of one file (a hard link, a case-insensitive file system)."""
    a, b = Path(a), Path(b)
    try:
        if os.path.samefile(a, b):
            return True
    except (OSError, ValueError):
        pass
    return _resolved(a) == _resolved(b)


def _inside(path: Path, out: Output) -> bool:
    """Whether writing the folder ``out`` may replace ``path``."""
    try:
        rel = _resolved(path).relative_to(_resolved(out.path))
    except ValueError:
        return False
    if not rel.parts:
        return True  # the folder itself
    return out.names is None or out.names.fullmatch(rel.parts[0]) is not None


def refuse_clashes(
    outputs: Iterable[Output],
    inputs: Iterable[tuple[str, str | os.PathLike[str] | None]],
) -> None:
    """Raise before anything is written when an output would write over an input of the
    run or over another output.

    Parameters
    ----------
    outputs : iterable of Output
        What the run writes.
    inputs : iterable of (str, path or None)
        What the run reads, each with how the message calls it (``"the picture"``,
        ``"--motion"``); None and paths that do not exist are skipped.

    Raises
    ------
    InputError
        Naming the output and the input (or the other output) it would replace.
    """
    outs = [o for o in outputs if o.path is not None]
    ins = [(what, Path(p)) for what, p in inputs if p is not None]
    for out in outs:
        for what, path in ins:
            if not (path.exists() or path.is_symlink()):
                continue
            if same_file(out.path, path):
                how = "is" if _resolved(out.path) == _resolved(path) else "is the same file as"
                raise InputError(
                    f"{out.what} {out.path}: {how} {what} {path}, which this run reads; "
                    "nothing was written (choose another output)"
                )
            if out.folder and _inside(path, out):
                raise InputError(
                    f"{out.what} {out.path}: holds {what} {path}, which this run reads and "
                    "writing the folder would replace; nothing was written (choose another "
                    "output)"
                )
    for i, a in enumerate(outs):
        for b in outs[i + 1 :]:
            if _resolved(a.path) == _resolved(b.path) or same_file(a.path, b.path):
                raise InputError(
                    f"{b.what} {b.path}: is also {a.what}; give each output its own name"
                )
            for inner, outer in ((a, b), (b, a)):
                if outer.folder and not inner.folder and _inside(inner.path, outer):
                    raise InputError(
                        f"{inner.what} {inner.path}: is inside {outer.what} {outer.path}, "
                        "which this run fills; give each output its own place"
                    )


# --------------------------------------------------------------------------------------
# temporaries beside an output

#: ``.BASE.partial-PID...`` (charanim's writers) and ``.BASE.tmp-PID`` (a PNG being written).
_PARTIAL = re.compile(r"^\.+(?P<base>.+?)\.(?:partial|tmp)-(?P<pid>[0-9]{1,10})(?:[-.].*)?$")


def partial_name(final: Path, suffix: str = "", k: int = 0) -> Path:
    """The hidden temporary ``.NAME.partial-PID[-K]SUFFIX`` beside ``final``."""
    tag = f"{os.getpid()}" if k == 0 else f"{os.getpid()}-{k}"
    return final.with_name(f".{final.name}.partial-{tag}{suffix}")


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` may still run (True when it cannot be told)."""
    if pid == os.getpid() or pid <= 1:
        return True
    if os.name != "posix":
        return True  # no cheap, safe test: never sweep what might be in use
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (OSError, OverflowError):
        return True  # another user's process (EPERM), or not a pid at all
    return True


def sweep_partials(final: Path, *, writers_ended: bool = False) -> list[Path]:
    """Remove the temporaries of ``final`` left beside it by processes that no longer run.

    Only hidden entries named after ``final`` (``.NAME.partial-PID...``, ``.STEM.partial-
    PID.SUFFIX``, ``.NAME.tmp-PID``) whose process is gone are removed; a folder only when
    it holds plain files and nothing else. Errors are ignored: this is housekeeping.

    Parameters
    ----------
    final : Path
        The output whose temporaries are swept.
    writers_ended : bool
        The caller knows that every writer of ``final`` has ended (a batch whose tasks have
        all returned, some on other machines, where a PID says nothing): remove the
        temporaries whatever their PID.

    Returns
    -------
    list of Path
        What was removed.
    """
    parent = final.parent if str(final.parent) else Path(".")
    bases = {final.name, final.stem}
    removed: list[Path] = []
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return removed
    for entry in entries:
        m = _PARTIAL.match(entry.name)
        if m is None or m["base"] not in bases:
            continue
        if not writers_ended and pid_alive(int(m["pid"])):
            continue
        path = Path(entry.path)
        try:
            if entry.is_dir(follow_symlinks=False):
                with os.scandir(path) as inside:
                    only_files = all(e.is_file(follow_symlinks=False) for e in inside)
                if only_files:
                    shutil.rmtree(path)
                    removed.append(path)
            else:
                path.unlink()
                removed.append(path)
        except OSError:
            continue
    return removed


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
