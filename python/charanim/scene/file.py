"""The scene file that ``charanim scene FILE`` reads (YAML or JSON), checked key by key.

::

    size: [640, 360]            # optional with a picture background
    background: white           # a colour, or a picture (relative to this file)
    fps: 30                     # optional
    duration: 3                 # optional, seconds
    characters:
      - character: ad_char1     # a saved folder, a picture, an AnimatedDrawings folder or a
        motion: jumping_jacks_cmu14   # bundled name; motion: a bundled clip or a BVH file
        at: [160, 340]
        scale: 0.5
        start: 0.0
        frames: "0:90"          # ... and any option of Scene.add
        joints: hero.joints.json  # for a picture: its joints, mask, template, fov

Paths are relative to the file's folder; a value that names no file there is taken as it
is (a bundled name, a colour). :func:`read_scene_file` only reads and checks the document;
:meth:`charanim.scene.Scene.from_file` builds the scene from it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from charanim.errors import InputError

__all__ = ["CHARACTER_KEYS", "SCENE_KEYS", "SceneFile", "read_scene_file"]

#: The keys of a scene file, and of each of its characters (besides the options of
#: ``Scene.add``, ``options`` of :func:`read_scene_file`).
SCENE_KEYS = ("size", "background", "fps", "duration", "characters")
CHARACTER_KEYS = (
    "character",
    "motion",
    "at",
    "scale",
    "start",
    "joints",
    "mask",
    "template",
    "fov",
)
#: Character keys whose values are paths relative to the scene file.
_PATH_KEYS = ("character", "motion", "joints", "mask")


def _beside(folder: Path, value: Any) -> Any:
    if isinstance(value, str) and value and (folder / value).exists():
        return str(folder / value)
    return value


@dataclass
class SceneFile:
    """A scene file, read and checked.

    Attributes
    ----------
    path : Path
    background : Any
        As written, or the path of a picture beside the file.
    size : Any
        As written (checked by ``Scene``).
    fps, duration : Any
        As written, or None.
    characters : list of (str, dict)
        Where each entry is in the file (for messages), and its keys with paths resolved.
    """

    path: Path
    background: Any
    size: Any
    fps: Any
    duration: Any
    characters: list[tuple[str, dict[str, Any]]] = field(default_factory=list)


def read_scene_file(path: str | os.PathLike[str], options: tuple[str, ...]) -> SceneFile:
    """Read and check a scene file.

    Parameters
    ----------
    path : path-like
    options : tuple of str
        The per-character options a character entry may carry besides
        :data:`CHARACTER_KEYS`.

    Raises
    ------
    InputError
        An unreadable file, a document that is not a mapping, an unknown key or a missing
        ``character`` or ``motion`` (named with its place in the file).
    """
    import yaml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the scene file ({exc})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML or JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{path}: a scene file holds a mapping with {', '.join(SCENE_KEYS)}")
    unknown = sorted(set(map(str, doc)) - set(SCENE_KEYS))
    if unknown:
        raise InputError(
            f"{path}: unknown key(s) {', '.join(unknown)}; a scene has {', '.join(SCENE_KEYS)}"
        )
    chars = doc.get("characters")
    if not isinstance(chars, list) or not chars:
        raise InputError(f"{path}: 'characters' must be a non-empty list")
    folder = path.parent
    out = SceneFile(
        path,
        _beside(folder, doc.get("background", "white")),
        doc.get("size"),
        doc.get("fps"),
        doc.get("duration"),
    )
    allowed = set(CHARACTER_KEYS) | set(options)
    for i, entry in enumerate(chars):
        where = f"{path}: characters[{i}]"
        if not isinstance(entry, dict):
            raise InputError(f"{where}: expected a mapping with character, motion, at ...")
        unknown = sorted(set(map(str, entry)) - allowed)
        if unknown:
            raise InputError(
                f"{where}: unknown key(s) {', '.join(unknown)}; allowed: "
                f"{', '.join(sorted(allowed))}"
            )
        for key in ("character", "motion"):
            if key not in entry:
                raise InputError(f"{where}: '{key}' is missing")
        resolved = {k: (_beside(folder, v) if k in _PATH_KEYS else v) for k, v in entry.items()}
        out.characters.append((where, resolved))
    return out
