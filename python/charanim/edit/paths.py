"""Where an editing session reads its joints from and saves them to (:func:`resolve_joints_paths`):

* ``--joints FILE``: read from FILE when it exists; saved to FILE, unless FILE is another
  format (an AnimatedDrawings ``char_cfg.yaml``, COCO keypoints): then to ``FILE`` with the
  suffix ``.joints.json``, so that the original is kept.
* a bundled character by name (``charanim edit ad_char1``): saved to ``NAME.joints.json`` in
  the current folder (the bundled data is never written), read from there if it exists, else
  from the bundled joints.
* a picture: ``NAME.joints.json`` (or ``joints.json``) beside it, as ``charanim fit`` finds
  them; saved to that file, or to ``NAME.joints.json`` when there is none.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from charanim import data
from charanim.errors import InputError
from charanim.joints import FORMAT


@dataclasses.dataclass(frozen=True)
class JointsPaths:
    """Where a session reads its joints from and saves them to.

    Attributes
    ----------
    read_from : Path or None
        The file the starting joints come from (None: the starting skeleton).
    save_to : Path
        Where "Save" writes (``charanim.joints/1``).
    """

    read_from: Path | None
    save_to: Path


def _is_own_format(path: Path) -> bool:
    try:
        doc = json.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(doc, dict) and doc.get("format") == FORMAT


def resolve_joints_paths(
    picture_arg: str, picture: Path, joints: str | None, cwd: Path | None = None
) -> JointsPaths:
    """Where the joints of ``picture`` are read from and saved to (see the module docstring).

    Parameters
    ----------
    picture_arg : str
        The picture as the user gave it (a path or a bundled character's name).
    picture : Path
        The picture file it names.
    joints : str, optional
        The ``--joints`` argument.
    cwd : Path, optional
        The folder a bundled character's joints are saved to (default: the current one).

    Raises
    ------
    InputError
        If the save target is the picture itself, a folder, or inside the bundled data.
    """
    cwd = Path.cwd() if cwd is None else cwd
    bundled = picture_arg in data.characters() and not Path(picture_arg).exists()
    if joints is not None:
        given = Path(joints)
        if given.resolve() == picture.resolve():
            raise InputError(f"--joints {given}: is the picture itself, not a joints file")
        if given.is_dir():
            raise InputError(f"--joints {given}: is a folder, not a joints file")
        read_from = given if given.exists() else None
        save_to = given
        if read_from is not None and not _is_own_format(given):
            save_to = given.with_name(given.name.rsplit(".", 1)[0] + ".joints.json")
    elif bundled:
        save_to = cwd / f"{picture_arg}.joints.json"
        read_from = save_to if save_to.is_file() else data.character_joints(picture_arg)
    else:
        candidates = [picture.with_suffix(".joints.json"), picture.parent / "joints.json"]
        read_from = next((c for c in candidates if c.is_file()), None)
        save_to = candidates[0]
        if read_from is not None and _is_own_format(read_from):
            save_to = read_from
    if save_to.resolve() == picture.resolve():
        raise InputError(f"{save_to}: the joints file would overwrite the picture")
    if save_to.is_dir():
        raise InputError(f"{save_to}: is a folder, not a joints file")
    if save_to.resolve().is_relative_to(data.CHARACTERS_DIR.resolve()):
        raise InputError(
            f"{save_to}: is inside charanim's bundled data; pass --joints FILE to save elsewhere"
        )
    return JointsPaths(read_from, save_to)
