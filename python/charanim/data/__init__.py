"""Data bundled with charanim: real motion clips and example characters (see SOURCES.md).

Command-line arguments accept these by name, e.g. ``--motion zombie_walk_fair`` or the
picture ``ad_char1``, wherever no file of that name exists.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from charanim.errors import InputError

_ROOT = Path(str(resources.files(__name__)))
MOTIONS_DIR = _ROOT / "motions"
CHARACTERS_DIR = _ROOT / "characters"

#: The clip and character the README's first command and ``charanim demo`` use.
DEFAULT_MOTION = "jumping_jacks_cmu14"
DEFAULT_CHARACTER = "ad_char1"


def motions() -> list[str]:
    """Names of the bundled clips."""
    return sorted(p.stem for p in MOTIONS_DIR.glob("*.bvh"))


def characters() -> list[str]:
    """Names of the bundled characters."""
    return sorted(p.name for p in CHARACTERS_DIR.iterdir() if p.is_dir())


def motion_path(name: str) -> Path:
    """Path of a bundled clip by name (``walk_cmu131_01``, with or without ``.bvh``)."""
    p = MOTIONS_DIR / (name if name.endswith(".bvh") else f"{name}.bvh")
    if not p.is_file():
        raise InputError(f"no bundled motion named {name!r}; bundled: {', '.join(motions())}")
    return p


def character_dir(name: str) -> Path:
    """Folder of a bundled character by name (``ad_char1``)."""
    p = CHARACTERS_DIR / name
    if not p.is_dir():
        raise InputError(f"no bundled character named {name!r}; bundled: {', '.join(characters())}")
    return p


def character_picture(name: str) -> Path:
    """The picture of a bundled character (``texture.png`` or its single photo)."""
    d = character_dir(name)
    tex = d / "texture.png"
    if tex.is_file():
        return tex
    photos = sorted([*d.glob("*.jpg"), *d.glob("*.png")])
    if not photos:
        raise InputError(f"bundled character {name!r} has no picture")
    return photos[0]


def character_joints(name: str) -> Path:
    """The charanim joints file of a bundled character."""
    return character_dir(name) / "joints.json"


__all__ = [
    "CHARACTERS_DIR",
    "DEFAULT_CHARACTER",
    "DEFAULT_MOTION",
    "MOTIONS_DIR",
    "character_dir",
    "character_joints",
    "character_picture",
    "characters",
    "motion_path",
    "motions",
]
