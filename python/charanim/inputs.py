"""What the user names on the command line or in a script, resolved to files.

Every file argument of charanim also takes the name of a bundled clip or character
(``charanim data`` lists them), so ``charanim fit ad_char1 --motion zombie_walk_fair`` works
anywhere. The CLI commands, the editor and the Python API resolve their inputs here, below
all of them, so that none imports another to share these rules.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from charanim import data
from charanim.errors import InputError

if TYPE_CHECKING:
    from charanim.motion import Motion

__all__ = ["joints_path", "load_motion_arg", "motion_path", "picture_path"]


def picture_path(value: str | os.PathLike[str]) -> Path:
    """A picture's path, or the picture of the bundled character named ``value``."""
    p = Path(value)
    if p.exists() or str(value) not in data.characters():
        return p
    return data.character_picture(str(value))


def motion_path(value: str | os.PathLike[str]) -> Path:
    """A BVH clip's path, or the bundled clip named ``value`` (with or without ``.bvh``)."""
    p = Path(value)
    if p.exists() or str(value).removesuffix(".bvh") not in data.motions():
        return p
    return data.motion_path(str(value))


def joints_path(picture_arg: str | os.PathLike[str], joints: str | os.PathLike[str] | None) -> Path:
    """The joints file of a picture: ``joints`` when given, else the bundled character's, else
    ``NAME.joints.json`` or ``joints.json`` beside the picture.

    Raises
    ------
    InputError
        When none is given and none is found.
    """
    if joints is not None:
        return Path(joints)
    if str(picture_arg) in data.characters() and not Path(picture_arg).exists():
        return data.character_joints(str(picture_arg))
    picture = Path(picture_arg)
    candidates = [picture.with_suffix(".joints.json"), picture.parent / "joints.json"]
    for guess in candidates:
        if guess.is_file():
            return guess
    raise InputError(
        f"no joints given for {picture_arg}: pass --joints FILE (charanim.joints/1 JSON, an "
        "AnimatedDrawings char_cfg.yaml or COCO keypoints), or put them in "
        f"{candidates[0].name} or joints.json beside the picture"
    )


def load_motion_arg(
    value: Any,
    *,
    up_axis: str | None = None,
    mapping: str | os.PathLike[str] | Mapping[str, Any] | None = None,
) -> Motion:
    """The clip a user names: a loaded :class:`~charanim.motion.Motion`, a BVH file, or the
    name of a bundled clip (with or without ``.bvh``).

    Parameters
    ----------
    value : Motion, str or path-like
    up_axis, mapping
        Passed to :func:`charanim.motion.load_motion` when a file is read.

    Returns
    -------
    Motion

    Raises
    ------
    InputError
        ``value`` is of another type, or is neither a file nor a bundled clip's name (the
        message lists the bundled clips); a malformed file raises what
        :func:`~charanim.motion.load_motion` raises.
    """
    from charanim.motion import Motion, load_motion

    if isinstance(value, Motion):
        if up_axis is not None or mapping is not None:
            raise InputError("up_axis and mapping apply to a clip read from a file, not a Motion")
        return value
    if not isinstance(value, str | os.PathLike) or isinstance(value, bool):
        raise InputError(
            "motion must be a bundled clip's name, a BVH file or a Motion, got "
            f"{type(value).__name__}"
        )
    path = motion_path(value)
    if not path.exists():
        raise InputError(
            f"motion {str(value)!r} is neither a BVH file nor a bundled clip; bundled clips: "
            f"{', '.join(data.motions())}"
        )
    return load_motion(path, up_axis=up_axis, mapping=mapping)
