"""The edit state: what the page sends (:func:`parse_state`, checked, every bad field named)
and what it reads back (:func:`state_json`): the joints, the inactive ones, the clip's key and
the fixed field of view. :class:`charanim.edit.session.EditSession` keeps one."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Final

from charanim.errors import InputError
from charanim.joints import Joints2D
from charanim.skeleton import ALL_JOINTS

#: Keys of the edit state the page sends.
STATE_KEYS: Final[frozenset[str]] = frozenset({"joints", "inactive", "motion", "fov_deg"})


def parse_state(doc: object, width: int, height: int) -> tuple[Joints2D, str, float | None]:
    """Check an edit state sent by the page.

    Parameters
    ----------
    doc : object
        The parsed JSON: ``{"joints": {name: [x, y]}, "inactive": [names], "motion": key,
        "fov_deg": degrees or null}``.
    width, height : int
        The picture's size.

    Returns
    -------
    (Joints2D, str, float or None)
        The joints, the clip's key and the fixed field of view.

    Raises
    ------
    InputError
        A malformed state; the message names the field.
    """
    if not isinstance(doc, Mapping):
        raise InputError("the edit state must be a JSON object")
    unknown = sorted(set(doc) - STATE_KEYS)
    if unknown:
        raise InputError(f"unknown key(s) in the edit state: {', '.join(unknown)}")
    for key in ("joints", "inactive", "motion"):
        if key not in doc:
            raise InputError(f"the edit state has no {key!r}")
    joints = Joints2D._checked(width, height, doc["joints"], doc["inactive"], "edit state")
    motion = doc["motion"]
    if not isinstance(motion, str) or not motion:
        raise InputError(f"edit state: 'motion' must be a clip's name, got {motion!r}")
    fov = doc.get("fov_deg")
    if fov is not None:
        if not isinstance(fov, int | float) or isinstance(fov, bool) or not 1 <= fov <= 170:
            raise InputError(f"edit state: 'fov_deg' must be null or 1..170 degrees, got {fov!r}")
        fov = float(fov)
    return joints, motion, fov


def state_json(joints: Joints2D, motion: str, fov: float | None) -> dict[str, Any]:
    """The edit state as the page reads it (the inverse of :func:`parse_state`)."""
    return {
        "joints": {k: [float(x), float(y)] for k, (x, y) in joints.joints.items()},
        "inactive": [n for n in ALL_JOINTS if n in joints.inactive],
        "motion": motion,
        "fov_deg": fov,
    }


__all__ = ["STATE_KEYS", "parse_state", "state_json"]
