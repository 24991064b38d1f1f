"""The cache of prepared characters: a picture animated a second time is not prepared again.

``charanim animate PICTURE`` and ``charanim prepare PICTURE`` run the slow steps of paper
§5-§6 (:func:`charanim.prepare.prepare_character`) on every call. Their result, a
:class:`~charanim.character.Character`, depends only on the picture's bytes, its joints, the
mask given (or found beside a bundled character), the clip the start pose is fitted to (its
bytes, the up axis and the joint mapping), the template and the field of view, and on the
charanim version and its code (:func:`code_digest`: an edited development checkout prepares
again). A hash of all of these names a folder in the user's cache,
``$XDG_CACHE_HOME/charanim/characters/KEY/`` (``~/.cache/charanim/characters/KEY/`` when
the variable is unset, or ``$CHARANIM_CACHE_DIR/characters/KEY/``), saved there by
:func:`charanim.character.save_character` and read back by
:func:`charanim.character.load_character`.

A mask the detector found (when the joints were detected) is not part of the key: it is a
function of the picture, and the next run finds the detected joints file instead of
detecting again, so keying it would miss the very entry the first run made.

An entry that cannot be read (a half-deleted folder, a corrupt file, another version's
format) is removed and the character prepared again; a cache that cannot be written is only
a warning. Nothing outside the cache folder is touched.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from charanim.errors import CharanimError

__all__ = ["cache_root", "character_key", "load_cached", "store_cached"]

#: Bumped when what the key covers changes meaning.
KEY_FORMAT = "charanim.cache/1"


def cache_root() -> Path:
    """The folder prepared characters are cached in (it need not exist yet)."""
    explicit = os.environ.get("CHARANIM_CACHE_DIR")
    if explicit:
        return Path(explicit) / "characters"
    base = os.environ.get("XDG_CACHE_HOME") or ""
    root = Path(base) if base and Path(base).is_absolute() else Path.home() / ".cache"
    return root / "charanim" / "characters"


def _file_digest(path: str | os.PathLike[str]) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _part(value: Any) -> str:
    """One component of the key: a file's sha256, an array's bytes' sha256, or its repr."""
    if value is None:
        return "none"
    if isinstance(value, np.ndarray):
        arr = np.ascontiguousarray(value)
        digest = hashlib.sha256(arr.tobytes()).hexdigest()
        return f"array:{arr.dtype.str}:{arr.shape}:{digest}"
    if isinstance(value, Path):
        try:
            return f"file:{_file_digest(value)}"
        except OSError:  # unreadable: preparing reports it (and nothing is cached)
            return f"unreadable:{value}"
    return repr(value)


def code_digest(root: str | os.PathLike[str] | None = None) -> str:
    """A digest of the package's code: the path, size and modification time of every
    ``.py`` and compiled extension file under ``root`` (default: the installed package).

    Part of every cache key, so that a character prepared by other code -- a development
    checkout edited since, another build -- is prepared again rather than taken from the
    cache (the version alone does not change between development builds). Stat calls
    only: a few milliseconds.
    """
    base = Path(__file__).resolve().parent if root is None else Path(root)
    if root is None and _CODE_DIGEST:
        return _CODE_DIGEST[0]
    h = hashlib.sha256()
    for path in sorted(p for p in base.rglob("*") if p.suffix in (".py", ".so", ".pyd")):
        st = path.stat()
        h.update(f"{path.relative_to(base).as_posix()} {st.st_size} {st.st_mtime_ns}\n".encode())
    digest = h.hexdigest()
    if root is None:
        _CODE_DIGEST.append(digest)
    return digest


_CODE_DIGEST: list[str] = []


def character_key(
    picture: str | os.PathLike[str],
    joints: Any,
    motion_file: str | os.PathLike[str],
    *,
    mask: str | os.PathLike[str] | np.ndarray | None = None,
    options: Mapping[str, Any] | None = None,
) -> str:
    """The cache key (64 hex digits) of preparing ``picture`` with ``joints`` and a clip.

    Parameters
    ----------
    picture : path-like
        The picture file; its bytes are hashed.
    joints : Joints2D
        Hashed as its ``charanim.joints/1`` document (which round-trips exactly).
    motion_file : path-like
        The BVH clip the start pose is fitted to; its bytes are hashed.
    mask : path-like or (H, W) array, optional
        A mask the user gave (its bytes or values are hashed).
    options : mapping, optional
        The other options that change the prepared character (template, field of view, up
        axis, a mapping file given as a :class:`~pathlib.Path` is hashed by its bytes).
    """
    from charanim import __version__

    parts = [
        KEY_FORMAT,
        f"charanim {__version__}",
        f"code {code_digest()}",
        f"picture {_file_digest(picture)}",
        f"joints {hashlib.sha256(joints.to_json().encode()).hexdigest()}",
        f"motion {_file_digest(motion_file)}",
        f"mask {_part(Path(mask) if isinstance(mask, (str, os.PathLike)) else mask)}",
    ]
    for name in sorted(options or {}):
        parts.append(f"{name} {_part((options or {})[name])}")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def load_cached(key: str, *, warn: Callable[[str], None] | None = None) -> Any | None:
    """The character cached under ``key``, or None (a missing or unreadable entry; an
    unreadable one is removed and ``warn`` told)."""
    from charanim.character import is_character_folder, load_character

    folder = cache_root() / key
    if not folder.exists():
        return None
    try:
        if not is_character_folder(folder):
            raise CharanimError(f"{folder}: not a character folder")
        return load_character(folder)
    except Exception as exc:  # whatever is wrong with an entry, it is prepared again
        if warn is not None:
            warn(f"the cached character {folder} is unreadable ({exc}); preparing it again")
        shutil.rmtree(folder, ignore_errors=True)
        if folder.exists() and not folder.is_dir():
            folder.unlink(missing_ok=True)
        return None


def store_cached(
    key: str, character: Any, *, warn: Callable[[str], None] | None = None
) -> Path | None:
    """Save ``character`` under ``key``; its folder, or None when the cache is not writable
    (``warn`` is told why)."""
    from charanim.character import save_character

    folder = cache_root() / key
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        return save_character(character, folder, overwrite=True)
    except (CharanimError, OSError) as exc:
        if warn is not None:
            warn(f"the prepared character could not be cached in {folder}: {exc}")
        return None
