"""Import an AnimatedDrawings character folder (Smith et al. 2023) as charanim's input.

An AnimatedDrawings character folder holds three files::

    texture.png     the drawing (RGB or RGBA)
    mask.png        the character's segmentation, the picture's size (grey, non-zero = figure)
    char_cfg.yaml   the 2D skeleton placed on it (``skeleton: [{name, loc, parent}]``)

:func:`read_ad_folder` recognises such a folder and reads its joints (mapped onto charanim's
skeleton by :func:`charanim.joints.read_joints`); :func:`prepare_ad_character` prepares it
directly. The bundled ``ad_char*`` characters are such folders.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from charanim.errors import InputError
from charanim.joints import Joints2D, read_joints

#: The files of an AnimatedDrawings character folder.
AD_FILES: Final[tuple[str, str, str]] = ("texture.png", "mask.png", "char_cfg.yaml")


@dataclass(frozen=True)
class ADFolder:
    """An AnimatedDrawings character folder, read.

    Attributes
    ----------
    folder : Path
    picture : Path
        ``texture.png``.
    mask : Path
        ``mask.png``.
    char_cfg : Path
        ``char_cfg.yaml``.
    joints : Joints2D
        The joints of ``char_cfg.yaml`` on charanim's skeleton.
    """

    folder: Path
    picture: Path
    mask: Path
    char_cfg: Path
    joints: Joints2D


def is_ad_folder(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a folder holding ``texture.png``, ``mask.png`` and
    ``char_cfg.yaml``."""
    p = Path(path)
    return p.is_dir() and all((p / name).is_file() for name in AD_FILES)


def read_ad_folder(path: str | os.PathLike[str]) -> ADFolder:
    """Read an AnimatedDrawings character folder.

    Parameters
    ----------
    path : path-like
        The folder.

    Returns
    -------
    ADFolder

    Raises
    ------
    InputError
        The folder is missing or lacks one of :data:`AD_FILES`; the joints file is
        malformed (:class:`~charanim.errors.JointsError`); the picture's size is not the
        one ``char_cfg.yaml`` gives.
    """
    from charanim.image import image_size

    folder = Path(path)
    if not folder.is_dir():
        raise InputError(f"{folder}: no such folder")
    missing = [name for name in AD_FILES if not (folder / name).is_file()]
    if missing:
        raise InputError(
            f"{folder}: not an AnimatedDrawings character folder (missing {', '.join(missing)}; "
            f"it needs {', '.join(AD_FILES)})"
        )
    picture, mask, cfg = (folder / name for name in AD_FILES)
    joints = read_joints(cfg)
    size = image_size(picture)
    if (joints.width, joints.height) != size:
        raise InputError(
            f"{cfg}: the skeleton was placed on a {joints.width}x{joints.height} picture but "
            f"{picture} is {size[0]}x{size[1]}"
        )
    return ADFolder(folder=folder, picture=picture, mask=mask, char_cfg=cfg, joints=joints)


def prepare_ad_character(path: str | os.PathLike[str], motion: Any, **options: Any) -> Any:
    """Prepare an AnimatedDrawings character folder: :func:`charanim.prepare.prepare_character`
    with its picture, mask and joints.

    Parameters
    ----------
    path : path-like
        The folder.
    motion : Motion or path-like
        The clip the start pose is taken from.
    **options
        Passed on to :func:`~charanim.prepare.prepare_character` (``template``, ``fov_deg``,
        ``progress``, ``debug_dir``); ``mask`` may override ``mask.png``.

    Returns
    -------
    Character
    """
    from charanim.prepare import prepare_character

    ad = read_ad_folder(path)
    options.setdefault("mask", ad.mask)
    return prepare_character(ad.picture, ad.joints, motion, **options)


__all__ = ["AD_FILES", "ADFolder", "is_ad_folder", "prepare_ad_character", "read_ad_folder"]
