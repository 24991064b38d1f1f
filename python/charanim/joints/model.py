"""The 2D joints of one picture: the :class:`Joints2D` type and the ``charanim.joints/1`` file.

A user places the joints of the stylised skeleton on the picture (Hornung et al. 2007, §4);
the camera and the start pose are fitted from them (§5). The file holding them is JSON::

    {
      "format": "charanim.joints/1",
      "image": {"width": 640, "height": 425},
      "joints": {"pelvis": [408.5, 208.5], "l_shoulder": [399.0, 108.0], ...},
      "inactive": ["r_wrist"],
      "confidence": {"pelvis": 0.99, "r_wrist": 0.31, ...}
    }

Coordinates are pixels, origin at the top-left corner of the picture, x to the right and y
down. Names come from :data:`charanim.skeleton.ALL_JOINTS`; any subset may be given (the fit
uses what is there). ``inactive`` lists joints the fit must ignore (e.g. ones the user could
only guess); an inactive joint may or may not have a position. ``inactive`` may be omitted.
``confidence`` (optional, written by :func:`charanim.detect`) gives a joint's confidence in
[0, 1] as the detector saw it; files without it read as before, and a joint the user moves
loses its confidence.

A joint may lie slightly outside the picture (a foot cut off by the frame), but not further
than :data:`MARGIN` times the picture's size beyond any edge; a joint further out is taken to
be a mistake (wrong units, a coordinate from another picture).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from charanim._fs import partial_name, sweep_partials
from charanim.errors import JointsError
from charanim.skeleton import ALL_JOINTS, JOINTS, mirror_name

#: The format tag of charanim's own joints file.
FORMAT: Final[str] = "charanim.joints/1"

#: How far outside the picture a joint may lie, as a fraction of the picture's width (for x)
#: or height (for y): x must lie in ``[-MARGIN * width, (1 + MARGIN) * width]``.
MARGIN: Final[float] = 0.5

#: The largest picture side accepted, in pixels.
MAX_SIDE: Final[int] = 1 << 16

_ORDER: Final[dict[str, int]] = {name: i for i, name in enumerate(ALL_JOINTS)}


class _DuplicateKeyError(ValueError):
    """A JSON object repeats a key (raised inside ``json.loads``, reported as JointsError)."""


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKeyError(key)
        out[key] = value
    return out


#: The longest number accepted in a joints file, in characters (a pixel coordinate needs 20).
MAX_NUMBER_CHARS: Final[int] = 100


class _NumberTooLongError(ValueError):
    """A JSON number longer than MAX_NUMBER_CHARS (raised inside ``json.loads``)."""


def _parse_int(text: str) -> int:
    if len(text) > MAX_NUMBER_CHARS:
        raise _NumberTooLongError(text)
    return int(text)


def _parse_float(text: str) -> float:
    if len(text) > MAX_NUMBER_CHARS:
        raise _NumberTooLongError(text)
    return float(text)


def parse_json_text(text: str, source: str) -> Any:
    """Parse JSON text, refusing repeated keys in any object, numbers longer than
    :data:`MAX_NUMBER_CHARS` and nesting deeper than Python's stack.

    Parameters
    ----------
    text : str
        The JSON document.
    source : str
        What to call the document in error messages (usually its path).

    Raises
    ------
    JointsError
        If the text is not JSON, an object repeats a key, a number is too long or the
        document is nested too deeply.
    """
    try:
        return json.loads(
            text,
            object_pairs_hook=_no_duplicates,
            parse_int=_parse_int,
            parse_float=_parse_float,
        )
    except _DuplicateKeyError as exc:
        raise JointsError(f"{source}: duplicate key {exc.args[0]!r}") from None
    except _NumberTooLongError as exc:
        raise JointsError(
            f"{source}: a number of {len(exc.args[0])} characters (at most {MAX_NUMBER_CHARS})"
        ) from None
    except RecursionError:
        raise JointsError(f"{source}: nested too deeply to be a joints file") from None
    except json.JSONDecodeError as exc:
        raise JointsError(f"{source}: not valid JSON ({exc})") from None


def _is_number(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def _check_size(width: object, height: object, source: str) -> tuple[int, int]:
    for label, value in (("width", width), ("height", height)):
        if not isinstance(value, int | np.integer) or isinstance(value, bool | np.bool_):
            raise JointsError(f"{source}: image {label} must be an integer, got {value!r}")
        if not 1 <= int(value) <= MAX_SIDE:
            raise JointsError(f"{source}: image {label} must be in 1..{MAX_SIDE}, got {value}")
    return int(width), int(height)  # type: ignore[call-overload]


def _check_name(name: object, source: str, what: str = "joint") -> str:
    if not isinstance(name, str) or name not in _ORDER:
        raise JointsError(
            f"{source}: unknown {what} name {name!r} (known: {', '.join(ALL_JOINTS)})"
        )
    return name


def _check_point(
    name: str, xy: object, width: int, height: int, source: str
) -> tuple[float, float]:
    if isinstance(xy, str | bytes | Mapping) or not isinstance(xy, Iterable):
        raise JointsError(f"{source}: joint {name!r} must be [x, y], got {xy!r}")
    values = list(xy)
    if len(values) != 2:
        raise JointsError(f"{source}: joint {name!r} must be [x, y], got {len(values)} values")
    if not all(_is_number(v) for v in values):
        raise JointsError(f"{source}: joint {name!r} has a non-numeric coordinate: {xy!r}")
    x, y = float(values[0]), float(values[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        raise JointsError(f"{source}: joint {name!r} has a non-finite coordinate: [{x}, {y}]")
    if not (-MARGIN * width <= x <= (1 + MARGIN) * width) or not (
        -MARGIN * height <= y <= (1 + MARGIN) * height
    ):
        raise JointsError(
            f"{source}: joint {name!r} at [{x:g}, {y:g}] is far outside the {width}x{height} "
            f"picture (more than {MARGIN:.0%} of its size beyond an edge)"
        )
    return x, y


def _check_joints(
    joints: object, width: int, height: int, source: str
) -> dict[str, tuple[float, float]]:
    if not isinstance(joints, Mapping):
        raise JointsError(f"{source}: 'joints' must be an object of name: [x, y]")
    checked = {
        _check_name(name, source): _check_point(name, xy, width, height, source)
        for name, xy in joints.items()
    }
    return dict(sorted(checked.items(), key=lambda item: _ORDER[item[0]]))


def _check_confidence(confidence: object, source: str) -> dict[str, float]:
    if not isinstance(confidence, Mapping):
        raise JointsError(f"{source}: 'confidence' must be an object of name: number in [0, 1]")
    out: dict[str, float] = {}
    for name, value in confidence.items():
        _check_name(name, source, "confidence joint")
        if not _is_number(value) or not 0.0 <= float(value) <= 1.0:
            raise JointsError(
                f"{source}: confidence of {name!r} must be a number in [0, 1], got {value!r}"
            )
        out[name] = round(float(value), 3)  # as written to the file, so that reading it back
    return dict(sorted(out.items(), key=lambda item: _ORDER[item[0]]))


def _check_inactive(inactive: object, source: str) -> frozenset[str]:
    if isinstance(inactive, str | bytes | Mapping) or not isinstance(inactive, Iterable):
        raise JointsError(f"{source}: 'inactive' must be a list of joint names")
    names = list(inactive)
    seen: set[str] = set()
    for name in names:
        _check_name(name, source, "inactive joint")
        if name in seen:
            raise JointsError(f"{source}: inactive joint {name!r} is listed twice")
        seen.add(name)
    return frozenset(seen)


@dataclass(frozen=True)
class Joints2D:
    """The 2D joints placed on one picture.

    Construction validates everything (names, finite coordinates near the picture, picture
    size) and stores ``joints`` in the canonical order of :data:`charanim.skeleton.ALL_JOINTS`.

    Parameters
    ----------
    width, height : int
        Size of the picture in pixels.
    joints : dict[str, tuple[float, float]]
        Position ``(x, y)`` of each placed joint in pixels, origin top-left, y down; keys from
        :data:`charanim.skeleton.ALL_JOINTS`. Any subset.
    inactive : frozenset[str]
        Joints the fit must ignore. They need not have a position.
    confidence : dict[str, float]
        A detector's confidence in [0, 1] of some joints (empty for joints placed by hand);
        kept to 3 decimals, as the file holds it.

    Raises
    ------
    JointsError
        If any of the above is malformed.
    """

    width: int
    height: int
    joints: dict[str, tuple[float, float]]
    inactive: frozenset[str] = field(default_factory=frozenset)
    confidence: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._validate("Joints2D")

    def _validate(self, source: str) -> None:
        width, height = _check_size(self.width, self.height, source)
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "height", height)
        object.__setattr__(self, "joints", _check_joints(self.joints, width, height, source))
        object.__setattr__(self, "inactive", _check_inactive(self.inactive, source))
        object.__setattr__(self, "confidence", _check_confidence(self.confidence, source))

    def __hash__(self) -> int:
        return hash(
            (
                self.width,
                self.height,
                tuple(self.joints.items()),
                self.inactive,
                tuple(self.confidence.items()),
            )
        )

    @classmethod
    def _checked(
        cls,
        width: object,
        height: object,
        joints: object,
        inactive: object,
        source: str,
        confidence: object = None,
    ) -> Joints2D:
        """Build and validate, naming ``source`` (a file) in any error message."""
        obj = object.__new__(cls)
        for name, value in (
            ("width", width),
            ("height", height),
            ("joints", joints),
            ("inactive", inactive),
            ("confidence", {} if confidence is None else confidence),
        ):
            object.__setattr__(obj, name, value)
        obj._validate(source)
        return obj

    # -- arrays ---------------------------------------------------------------------------

    def to_array(self, names: Iterable[str] = JOINTS) -> np.ndarray:
        """Positions of ``names`` as an array, NaN where a joint is missing.

        Parameters
        ----------
        names : iterable of str
            Joint names, by default :data:`charanim.skeleton.JOINTS` (in that order).

        Returns
        -------
        (J, 2) float array
            ``(x, y)`` of each name in pixels; a joint without a position is ``(nan, nan)``.
            Inactive joints that have a position are included (see :meth:`active_mask`).
        """
        names = [_check_name(n, "to_array") for n in names]
        out = np.full((len(names), 2), np.nan, dtype=np.float64)
        for i, name in enumerate(names):
            if name in self.joints:
                out[i] = self.joints[name]
        return out

    def active_mask(self, names: Iterable[str] = JOINTS) -> np.ndarray:
        """Which of ``names`` the fit should use: placed and not inactive.

        Parameters
        ----------
        names : iterable of str
            Joint names, by default :data:`charanim.skeleton.JOINTS`.

        Returns
        -------
        (J,) bool array
        """
        names = [_check_name(n, "active_mask") for n in names]
        return np.array(
            [n in self.joints and n not in self.inactive for n in names], dtype=bool
        ).reshape(len(names))

    # -- edits ----------------------------------------------------------------------------

    def with_joint(self, name: str, xy: tuple[float, float] | None) -> Joints2D:
        """A copy with joint ``name`` placed at ``xy`` (or removed, when ``xy`` is None); the
        joint's confidence, if it had one, is dropped (it is the user's now)."""
        _check_name(name, "with_joint")
        joints = dict(self.joints)
        if xy is None:
            joints.pop(name, None)
        else:
            joints[name] = xy  # type: ignore[assignment]
        confidence = {n: c for n, c in self.confidence.items() if n != name}
        return Joints2D(self.width, self.height, joints, self.inactive, confidence)

    def mirrored(self) -> Joints2D:
        """A copy with left and right names swapped and coordinates unchanged.

        This is the same picture annotated with the sides the wrong way round, which the
        camera fit tries as well to detect an annotation slip.
        """
        return Joints2D(
            self.width,
            self.height,
            {mirror_name(n): xy for n, xy in self.joints.items()},
            frozenset(mirror_name(n) for n in self.inactive),
            {mirror_name(n): c for n, c in self.confidence.items()},
        )

    # -- the charanim.joints/1 document ---------------------------------------------------

    def to_json(self) -> str:
        """The ``charanim.joints/1`` document, one joint per line, ending in a newline."""
        lines = [
            "{",
            f'  "format": {json.dumps(FORMAT)},',
            f'  "image": {{"width": {self.width}, "height": {self.height}}},',
        ]
        if self.joints:
            lines.append('  "joints": {')
            items = [
                f"    {json.dumps(n)}: [{json.dumps(x)}, {json.dumps(y)}]"
                for n, (x, y) in self.joints.items()
            ]
            lines.append(",\n".join(items))
            lines.append("  },")
        else:
            lines.append('  "joints": {},')
        inactive = sorted(self.inactive, key=_ORDER.__getitem__)
        if self.confidence:
            lines.append(f'  "inactive": {json.dumps(inactive)},')
            conf = ", ".join(
                f"{json.dumps(n)}: {json.dumps(c)}" for n, c in self.confidence.items()
            )
            lines.append(f'  "confidence": {{{conf}}}')
        else:
            lines.append(f'  "inactive": {json.dumps(inactive)}')
        lines.append("}")
        return "\n".join(lines) + "\n"

    @classmethod
    def from_json(
        cls, document: str | bytes | Mapping[str, Any], *, source: str = "<json>"
    ) -> Joints2D:
        """Read a ``charanim.joints/1`` document.

        Parameters
        ----------
        document : str, bytes or mapping
            The JSON text, or the already parsed object.
        source : str
            What to call the document in error messages.

        Raises
        ------
        JointsError
            If the document is malformed; the message names ``source`` and the problem.
        """
        if isinstance(document, bytes):
            try:
                document = document.decode("utf-8")
            except UnicodeDecodeError:
                raise JointsError(f"{source}: not UTF-8 text") from None
        data = parse_json_text(document, source) if isinstance(document, str) else document
        if not isinstance(data, Mapping):
            raise JointsError(f"{source}: a joints file must be a JSON object")
        if data.get("format") != FORMAT:
            raise JointsError(f"{source}: format must be {FORMAT!r}, got {data.get('format')!r}")
        unknown = sorted(set(data) - {"format", "image", "joints", "inactive", "confidence"})
        if unknown:
            raise JointsError(f"{source}: unknown key(s) {', '.join(map(repr, unknown))}")
        image = data.get("image")
        if not isinstance(image, Mapping) or set(image) != {"width", "height"}:
            raise JointsError(f'{source}: \'image\' must be {{"width": W, "height": H}}')
        if "joints" not in data:
            raise JointsError(f"{source}: missing 'joints'")
        return cls._checked(
            image["width"],
            image["height"],
            data["joints"],
            data.get("inactive", []),
            source,
            data.get("confidence", {}),
        )


def _open_temporary(path: Path) -> tuple[int, Path]:
    """Create this process's new temporary for ``path``; returns (fd, its path)."""
    for k in range(1000):
        tmp = partial_name(path, ".tmp", k)
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600), tmp
        except FileExistsError:
            continue
    raise JointsError(f"{path}: too many temporaries .{path.name}.partial-* beside it")


def write_joints(
    path: str | os.PathLike[str], joints: Joints2D, *, overwrite: bool = False
) -> Path:
    """Write ``joints`` as a ``charanim.joints/1`` file, atomically.

    The document goes to a temporary file in the same folder, is flushed to disk and then
    renamed over ``path``, so a reader sees either the old file or the whole new one. The
    temporary is named ``.NAME.partial-PID[-K].tmp`` and is removed if the write fails or is
    interrupted (Ctrl-C); one left by a process that was killed outright (SIGKILL, a lost
    machine) is removed by the next write of the same file. Nothing else in the folder is
    touched.

    Parameters
    ----------
    path : str or path-like
        Where to write.
    joints : Joints2D
        What to write.
    overwrite : bool
        Replace an existing file with different content. Without it, an existing file that
        already holds the same joints is left as it is, and one that holds anything else is
        refused.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    JointsError
        If ``path`` exists with other content and ``overwrite`` is false, or is a folder.
    """
    if not isinstance(joints, Joints2D):
        raise JointsError(f"{path}: write_joints needs a Joints2D, got {type(joints).__name__}")
    path = Path(path)
    text = joints.to_json()
    if path.is_dir():
        raise JointsError(f"{path}: is a folder, not a joints file")
    if path.exists() and not overwrite:
        try:
            old = path.read_text(encoding="utf-8")
            same = old == text or Joints2D.from_json(old, source=str(path)) == joints
        except (OSError, UnicodeDecodeError, JointsError):
            same = False
        if same:
            return path
        raise JointsError(f"{path}: exists with different content (pass overwrite=True)")
    sweep_partials(path)  # what a killed writer of this file left behind
    fd, tmp = _open_temporary(path)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


__all__ = ["FORMAT", "MARGIN", "Joints2D", "write_joints"]
