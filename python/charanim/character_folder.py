"""The files of a saved character folder (the format: ``docs/character-format.md``): the
names it may hold, the manifest written and read, ``mesh.npz`` read with every array's
header checked against the limits first, the textures read at the picture's size, and the
checks that keep a save from replacing anything that is not a character's.
:func:`~charanim.character.save_character` and :func:`~charanim.character.load_character`
put them together."""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import re
import shutil
import zipfile
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from charanim.character_checks import _MESH_ARRAYS, _check_texture
from charanim.errors import InputError

if TYPE_CHECKING:
    from charanim.character import Character


#: The format tag of a saved character folder (``manifest.json``'s ``"format"``).
FORMAT: Final[str] = "charanim.character/1"

#: File names inside a character folder.
MANIFEST: Final[str] = "manifest.json"
MESH_FILE: Final[str] = "mesh.npz"
BACKGROUND_FILE: Final[str] = "background.png"

#: Largest manifest accepted, in bytes, and largest total of the arrays in ``mesh.npz``
#: once decompressed: a hostile file is refused before it is read into memory.
MAX_MANIFEST_BYTES: Final[int] = 1 << 20
MAX_MESH_BYTES: Final[int] = 1 << 30

_log = logging.getLogger("charanim.character")  # logged as charanim.character, as before


#: Names a saved character's files may have: what :func:`save_character` writes.
OWN_NAMES: Final = re.compile(r"manifest\.json|mesh\.npz|background\.png|layer_[0-9]+\.png")


def character_files(folder: str | os.PathLike[str]) -> list[Path]:
    """The files a saved character is made of: ``manifest.json`` and the files it names
    (or, when it cannot be read, every file whose name :func:`save_character` writes).

    Nothing is validated (:func:`load_character` does that); this is what a run reading
    the character must not write over, and what replacing it may remove.

    Returns
    -------
    list of Path
        Existing files directly inside ``folder``.
    """
    folder = Path(folder)
    names = {MANIFEST}
    try:
        with open(folder / MANIFEST, encoding="utf-8") as f:
            doc = json.loads(f.read(MAX_MANIFEST_BYTES + 1))
        named = [doc.get("mesh"), doc.get("background")]
        named += [layer.get("texture") for layer in doc.get("layers", [])]
        names.update(n for n in named if isinstance(n, str) and n and "/" not in n)
        names.discard(".")
        names.discard("..")
    except (OSError, UnicodeDecodeError, ValueError, AttributeError, TypeError, RecursionError):
        with contextlib.suppress(OSError):
            names.update(e.name for e in os.scandir(folder) if OWN_NAMES.fullmatch(e.name))
    return sorted(folder / n for n in names if (folder / n).is_file())


def is_character_folder(folder: str | os.PathLike[str]) -> bool:
    """Whether ``folder`` holds a charanim character (a ``manifest.json`` whose ``format``
    starts with ``charanim.character/``); nothing else is checked."""
    manifest = Path(folder) / MANIFEST
    try:
        if not manifest.is_file() or manifest.stat().st_size > MAX_MANIFEST_BYTES:
            return False
        doc = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return False
    return isinstance(doc, dict) and str(doc.get("format", "")).startswith("charanim.character/")


def _manifest(c: Character) -> dict[str, Any]:
    camera: dict[str, Any] = {"K": c.K.tolist(), "R": c.R.tolist(), "C": c.C.tolist()}
    if c.focal_factor is not None:
        camera["focal_factor"] = c.focal_factor
    if c.fit_rms_px is not None:
        camera["rms_px"] = c.fit_rms_px
    from charanim import __version__

    return {
        "format": FORMAT,
        "picture": {"width": c.width, "height": c.height},
        "camera": camera,
        "start_pose": {"motion": c.motion_name, "frame": c.start_frame},
        "template": c.template,
        "layers": [
            {"name": name, "texture": f"layer_{i}.png"} for i, name in enumerate(c.layer_names)
        ],
        "background": BACKGROUND_FILE,
        "mesh": MESH_FILE,
        "preparation": {"charanim": __version__, "seconds": dict(c.timings)},
    }


def check_save_target(folder: str | os.PathLike[str], *, overwrite: bool = False) -> None:
    """Raise now if :func:`save_character` would refuse ``folder`` (so that a caller can
    fail before the slow preparation rather than after it).

    Raises
    ------
    InputError
        The parent folder is missing; ``folder`` is a file, a link, a folder that is not a
        charanim character (and not empty), or a character and ``overwrite`` is false.
    """
    _check_target(Path(folder), overwrite)


def _check_target(folder: Path, overwrite: bool) -> tuple[bool, bool]:
    """``(exists, is_a_character)`` for a folder that may be written; raises otherwise."""
    parent = folder.absolute().parent
    if not parent.is_dir():
        raise InputError(f"{folder}: the folder {parent} does not exist")
    existing = folder.exists() or folder.is_symlink()
    old_is_character = False
    if existing:
        if folder.is_symlink() or not folder.is_dir():
            raise InputError(f"{folder}: exists and is not a folder; not replacing it")
        old_is_character = is_character_folder(folder)
        if old_is_character and not overwrite:
            raise InputError(
                f"{folder}: a character is already saved there (pass overwrite=True, or "
                "--overwrite, to replace it)"
            )
        if old_is_character:
            _check_kept_files(folder)
        if not old_is_character and any(folder.iterdir()):
            raise InputError(
                f"{folder}: exists and is not a charanim character folder; refusing to "
                "replace it (choose another output folder)"
            )
    return existing, old_is_character


def _kept_files(folder: Path) -> list[Path]:
    """What a character folder holds beside the character's own files."""
    own = {p.name for p in character_files(folder)}
    return sorted(p for p in folder.iterdir() if p.name not in own)


def _check_kept_files(folder: Path) -> None:
    for path in _kept_files(folder):
        if OWN_NAMES.fullmatch(path.name):
            raise InputError(
                f"{path}: the saved character does not use it, but a new one may be saved "
                "under that name; move it out of the folder before replacing the character"
            )


def _discard_character(old: Path, new: Path) -> None:
    """Move what the user kept in the old character folder into the new one, then remove
    the old character's own files."""
    kept = _kept_files(old)
    for path in kept:
        target = new / path.name
        if target.exists() or target.is_symlink():
            break  # cannot happen after _check_kept_files; never replace anything
        try:
            os.rename(path, target)
        except OSError:
            break
    leftover = _kept_files(old)
    if leftover:
        # Nothing of the user's is removed: the old folder stays, hidden, beside the new one.
        _log.warning(
            "could not move %s into %s; the previous character folder is kept at %s",
            ", ".join(p.name for p in leftover),
            new,
            old,
        )
        return
    shutil.rmtree(old, ignore_errors=True)


def _write_folder(c: Character, out: Path) -> None:
    from charanim.image import write_png

    manifest = _manifest(c)
    for layer, tex in zip(manifest["layers"], c.textures, strict=True):
        write_png(out / layer["texture"], tex)
    write_png(out / BACKGROUND_FILE, c.background)
    with open(out / MESH_FILE, "wb") as f:
        np.savez_compressed(f, **{name: getattr(c, name) for name in _MESH_ARRAYS})
    # The manifest goes last: a folder with one is complete.
    (out / MANIFEST).write_text(_dumps(manifest), encoding="utf-8")


_NUMBERS = re.compile(r"\[\s+([-+0-9.eE,\s]*?)\s+\]")
_ROWS = re.compile(r"\[\s+(\[[^\[\]]*\](?:,\s*\[[^\[\]]*\])*)\s+\]")


def _dumps(doc: dict[str, Any]) -> str:
    """JSON with two-space indents and every vector or matrix of numbers on one line."""
    text = json.dumps(doc, indent=2)
    text = _NUMBERS.sub(lambda m: "[" + re.sub(r",\s+", ", ", m[1]) + "]", text)
    text = _ROWS.sub(lambda m: "[" + re.sub(r"\],\s+\[", "], [", m[1]) + "]", text)
    return text + "\n"


def _inside(folder: Path, rel: object, what: str, manifest: Path) -> Path:
    """The file ``rel`` names in the folder; refuses anything that leaves the folder."""
    if not isinstance(rel, str) or not rel:
        raise InputError(f"{manifest}: {what} must be a file name, got {rel!r}")
    pure = PurePosixPath(rel)
    if (
        pure.is_absolute()
        or PureWindowsPath(rel).is_absolute()
        or PureWindowsPath(rel).drive
        or "\\" in rel
        or ".." in pure.parts
    ):
        raise InputError(
            f"{manifest}: {what} {rel!r} is outside the character folder; it must name a "
            "file inside it"
        )
    path = folder / pure
    if not path.exists():
        raise InputError(f"{path}: missing (named by {what} in {manifest.name})")
    if not path.resolve().is_relative_to(folder.resolve()):
        raise InputError(
            f"{manifest}: {what} {rel!r} is a link to {path.resolve()}, outside the character "
            "folder"
        )
    if not path.is_file():
        raise InputError(f"{path}: not a file (named by {what} in {manifest.name})")
    return path


def _read_manifest(folder: Path) -> tuple[Path, dict[str, Any]]:
    path = folder / MANIFEST
    if path.is_dir():
        raise InputError(f"{path}: a folder, not a file; the character's manifest is broken")
    if not path.is_file():
        raise InputError(f"{path}: missing; {folder} is not a charanim character folder")
    _inside(folder, MANIFEST, "the manifest", path)
    if path.stat().st_size > MAX_MANIFEST_BYTES:
        raise InputError(f"{path}: larger than {MAX_MANIFEST_BYTES} bytes")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text") from None
    except ValueError as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise InputError(f"{path}: nested too deeply to be a character's manifest") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: must be a JSON object")
    fmt = doc.get("format")
    if fmt != FORMAT:
        if isinstance(fmt, str) and fmt.startswith("charanim.character/"):
            raise InputError(
                f"{path}: 'format' is {fmt!r}, a version this charanim cannot read (it reads "
                f"{FORMAT!r})"
            )
        raise InputError(f"{path}: 'format' must be {FORMAT!r}, got {fmt!r}")
    known = {
        "format",
        "picture",
        "camera",
        "start_pose",
        "template",
        "layers",
        "background",
        "mesh",
        "preparation",
    }
    unknown = sorted(set(doc) - known)
    if unknown:
        raise InputError(f"{path}: unknown key(s) {', '.join(map(repr, unknown))}")
    missing = sorted(known - {"preparation"} - set(doc))
    if missing:
        raise InputError(f"{path}: missing key(s) {', '.join(map(repr, missing))}")
    return path, doc


def _field(doc: Any, key: str, kind: type | tuple[type, ...], where: str, source: Path) -> Any:
    if not isinstance(doc, dict) or key not in doc:
        raise InputError(
            f"{source}: missing '{where}.{key}'" if where else f"{source}: missing '{key}'"
        )
    value = doc[key]
    if not isinstance(value, kind) or (
        isinstance(value, bool) and bool not in (kind if isinstance(kind, tuple) else (kind,))
    ):
        name = f"{where}.{key}" if where else key
        raise InputError(f"{source}: '{name}' has the wrong type ({type(value).__name__})")
    return value


def _npy_header(z: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path) -> int:
    """Check one ``.npy`` member's header against the member's size, reading only the
    header; returns the bytes its array takes."""
    name = info.filename
    try:
        with z.open(info) as f:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(f)
            elif version in ((2, 0), (3, 0)):
                shape, _, dtype = np.lib.format.read_array_header_2_0(f)
            else:
                raise ValueError(f"unknown .npy version {version}")
            header_bytes = f.tell()
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path}: member {name!r} is not a .npy array ({exc})") from None
    if dtype.hasobject:
        raise InputError(f"{path}: member {name!r} holds Python objects, not numbers")
    n_bytes = math.prod(shape) * dtype.itemsize
    if n_bytes > MAX_MESH_BYTES:
        raise InputError(
            f"{path}: member {name!r} claims a {'x'.join(map(str, shape))} {dtype} array "
            f"({n_bytes} bytes), over the limit of {MAX_MESH_BYTES} bytes"
        )
    if header_bytes + n_bytes != info.file_size:
        raise InputError(
            f"{path}: member {name!r} claims a {'x'.join(map(str, shape))} {dtype} array "
            f"({n_bytes} bytes) but holds {info.file_size - header_bytes} (damaged file?)"
        )
    return n_bytes


def _read_mesh(path: Path) -> dict[str, np.ndarray]:
    try:
        # Every member's header is checked against its size and the limit before any array
        # is read: np.load allocates what a header claims.
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
            total = sum(info.file_size for info in infos)
            if total > MAX_MESH_BYTES:
                raise InputError(f"{path}: the arrays take {total} bytes, over {MAX_MESH_BYTES}")
            for info in infos:
                if info.filename.endswith(".npy"):
                    _npy_header(z, info, path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path}: not an .npz file ({exc})") from None
    try:
        with np.load(path, allow_pickle=False) as z:
            names = set(z.files)
            missing = sorted(set(_MESH_ARRAYS) - names)
            if missing:
                raise InputError(f"{path}: missing array(s) {', '.join(map(repr, missing))}")
            unknown = sorted(names - set(_MESH_ARRAYS))
            if unknown:
                raise InputError(f"{path}: unknown array(s) {', '.join(map(repr, unknown))}")
            return {name: z[name] for name in _MESH_ARRAYS}
    except InputError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{path}: cannot be read ({exc})") from None


def _read_png(
    path: Path,
    size: tuple[int, int],
    read_image: Any,
    image_error: type[Exception],
    *,
    alpha: bool = False,
) -> np.ndarray:
    from charanim.image import has_alpha, image_size

    try:
        # The size from the header first: a texture of the wrong size is refused undecoded.
        w, h = image_size(path)
        if (w, h) != size:
            raise InputError(f"{path}: is {w}x{h} but the picture is {size[0]}x{size[1]}")
        # A layer's alpha is where the layer is: without it the whole mesh would be drawn
        # opaque, background and all (a texture re-saved without transparency).
        if alpha and not has_alpha(path):
            raise InputError(
                f"{path}: a layer texture must have an alpha channel (RGBA PNG), this one has "
                "none (was it saved again without transparency?)"
            )
        img = read_image(path)
    except image_error as exc:
        raise InputError(str(exc)) from None
    return _check_texture(img, size, str(path))
