"""Read 2D joints from any file charanim understands: :func:`read_joints`."""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

from charanim.errors import JointsError
from charanim.joints.animated_drawings import is_char_cfg, joints_from_char_cfg
from charanim.joints.coco import is_coco, joints_from_coco
from charanim.joints.model import MAX_NUMBER_CHARS, Joints2D, parse_json_text

#: Larger joint files than this are refused unread (a COCO file of a whole split is ~250 MB).
MAX_BYTES = 512 * 1024 * 1024


@functools.cache
def _loader() -> Any:
    """PyYAML's safe loader, refusing numbers longer than a joints file's (made on first use:
    most joints files are JSON, and importing PyYAML costs a run that reads one ~20 ms)."""
    import yaml

    def check_number(node: yaml.ScalarNode) -> None:
        if len(node.value) > MAX_NUMBER_CHARS:
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"a number of {len(node.value)} characters (at most {MAX_NUMBER_CHARS})",
                node.start_mark,
            )

    class Loader(yaml.SafeLoader):
        def construct_yaml_int(self, node):  # type: ignore[no-untyped-def]
            check_number(node)
            return super().construct_yaml_int(node)

        def construct_yaml_float(self, node):  # type: ignore[no-untyped-def]
            check_number(node)
            return super().construct_yaml_float(node)

    Loader.add_constructor("tag:yaml.org,2002:int", Loader.construct_yaml_int)
    Loader.add_constructor("tag:yaml.org,2002:float", Loader.construct_yaml_float)
    return Loader


def _load_yaml(text: str, source: str) -> object:
    import yaml

    try:
        return yaml.load(text, Loader=_loader())  # a SafeLoader subclass: no arbitrary objects
    except yaml.YAMLError as exc:
        raise JointsError(f"{source}: not valid JSON or YAML ({_one_line(exc)})") from None
    except RecursionError:
        raise JointsError(f"{source}: nested too deeply to be a joints file") from None


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())


def read_joints(
    path: str | os.PathLike[str],
    *,
    person: int | None = None,
    image: str | int | None = None,
) -> Joints2D:
    """Read the 2D joints of one picture, recognising the file by its content.

    Three kinds of file are read:

    * charanim's own ``charanim.joints/1`` JSON (see :mod:`charanim.joints.model`);
    * an AnimatedDrawings ``char_cfg.yaml`` (mapping: :mod:`charanim.joints.animated_drawings`);
    * a COCO keypoint annotation file (mapping and choice of person:
      :mod:`charanim.joints.coco`).

    Parameters
    ----------
    path : str or path-like
        The file.
    person : int, optional
        COCO only: the annotation id, or the index of the person on the image by decreasing
        area (0 = largest). Default: the largest person.
    image : str or int, optional
        COCO only: the image's file name or id; needed when the file has people on several
        images and ``person`` is not an annotation id.

    Returns
    -------
    Joints2D

    Raises
    ------
    JointsError
        If the file cannot be read, is of none of these kinds, or is malformed; the message
        names the file and the problem.
    """
    path = Path(path)
    source = str(path)
    try:
        if path.stat().st_size > MAX_BYTES:
            raise JointsError(f"{source}: larger than {MAX_BYTES} bytes")
        raw = path.read_bytes()
    except OSError as exc:
        raise JointsError(f"{source}: cannot read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise JointsError(f"{source}: not UTF-8 text") from None

    if text.lstrip().startswith(("{", "[")):
        data = parse_json_text(text, source)
    else:
        data = _load_yaml(text, source)

    coco = is_coco(data)
    if (person is not None or image is not None) and not coco:
        raise JointsError(f"{source}: person= and image= apply only to COCO files")
    if isinstance(data, dict) and ("format" in data or "joints" in data):
        return Joints2D.from_json(data, source=source)
    if is_char_cfg(data):
        return joints_from_char_cfg(data, source=source)
    if coco:
        return joints_from_coco(data, person=person, image=image, source=source)
    raise JointsError(
        f"{source}: not a joints file (expected charanim.joints/1 JSON, an AnimatedDrawings "
        "char_cfg.yaml or a COCO keypoint file)"
    )


__all__ = ["read_joints"]
