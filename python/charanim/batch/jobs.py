"""The jobs of a batch: read from a CSV, YAML or JSON file, or the cross product of pictures
and clips, each checked against ``charanim animate``'s own options.

A job is one picture (a picture file, a character folder, an AnimatedDrawings folder or a
bundled character's name), one clip and one output name under the batch's folder, plus
any of ``animate``'s options (``fps``, ``size``, ``frames``, ``deformer``, ``preset``,
``blend_in``, ``in_place``, ``keep_heading``, ``projection``, ``no_anchor``, ``transparent``,
``backend``, ``no_untangle``, ``sprite_sheet``, ``up_axis``, ``mapping``, ``joints``,
``mask``), with the values the command line takes (``size: 160x120``, ``in_place:
true``). The options are parsed by the ``animate`` subcommand's own parser, so a job means
exactly what ``charanim animate PICTURE --motion CLIP -o OUTPUT --OPTION VALUE`` means.

::

    picture,motion,output,frames,size
    ad_char1,jumping_jacks_cmu14,char1_jacks.mp4,0:120,640x480
    drawings/kid.png,dance.bvh,kid_dance.gif,,0.5
"""

from __future__ import annotations

import argparse
import csv
import json
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path, PurePath
from typing import Any, Final

from charanim.errors import InputError

__all__ = [
    "JOB_KEYS",
    "PICTURE_OPTIONS",
    "PICTURE_SUFFIXES",
    "Job",
    "cross_product",
    "jobs_from_records",
    "read_jobs",
]

#: The keys every job has.
JOB_KEYS: Final[tuple[str, ...]] = ("picture", "motion", "output")

#: Options of a job that belong to its picture (they change the prepared character).
PICTURE_OPTIONS: Final[tuple[str, ...]] = ("joints", "mask")

#: Options of ``animate`` that a batch sets itself or that write other files than the output.
_NOT_JOB_OPTIONS: Final[dict[str, str]] = {
    "export_rig": "a batch writes one output per job (its 'output')",
    "quiet": "a batch job is always quiet",
    "help": "not an option of a job",
}

#: The files ``--pictures DIR`` takes as pictures (besides character folders).
PICTURE_SUFFIXES: Final[tuple[str, ...]] = (".png", ".jpg", ".jpeg", ".webp", ".bmp", ".tif")

# Values a boolean option takes in a CSV cell or a YAML/JSON value.
_TRUE = frozenset({"1", "true", "yes", "on", "y"})
_FALSE = frozenset({"0", "false", "no", "off", "n", ""})


class _Refusal(argparse.ArgumentParser):
    """An argument parser that raises instead of exiting the process."""

    def error(self, message: str) -> Any:  # type: ignore[override]
        raise InputError(message)


@cache
def _animate_parser() -> argparse.ArgumentParser:
    """``charanim animate``'s own parser (its options, types, choices and defaults)."""
    from charanim.commands.animate import add_parsers

    root = _Refusal(prog="charanim", add_help=False)
    sub = root.add_subparsers(dest="command", parser_class=_Refusal)
    add_parsers(sub)
    return sub.choices["animate"]


def _actions() -> dict[str, argparse.Action]:
    """The ``animate`` options by destination name (``in_place``), positionals left out."""
    return {
        a.dest: a
        for a in _animate_parser()._actions
        if a.option_strings and a.dest not in ("motion", "output")
    }


def option_names() -> list[str]:
    """The options a job may set (``animate``'s, less those a batch sets itself)."""
    return sorted(k for k in _actions() if k not in _NOT_JOB_OPTIONS)


def _flag(value: Any, key: str, where: str) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise InputError(f"{where}: {key} must be true or false, got {value!r}")


def _option_argv(key: str, value: Any, where: str) -> list[str]:
    """The command-line words for one option (none when it is left empty)."""
    actions = _actions()
    name = key.strip().lower().replace("-", "_")
    if name in _NOT_JOB_OPTIONS:
        raise InputError(f"{where}: {key!r} cannot be set per job: {_NOT_JOB_OPTIONS[name]}")
    action = actions.get(name)
    if action is None:
        raise InputError(
            f"{where}: unknown column or key {key!r}; a job has {', '.join(JOB_KEYS)} and may "
            f"set any of animate's options: {', '.join(option_names())}"
        )
    if value is None or (isinstance(value, str) and not value.strip()):
        return []
    if isinstance(action, argparse.BooleanOptionalAction):
        on, off = action.option_strings[0], action.option_strings[-1]
        return [on if _flag(value, name, where) else off]
    if action.nargs == 0:  # store_true
        return [action.option_strings[-1]] if _flag(value, name, where) else []
    if isinstance(value, bool):
        raise InputError(f"{where}: {key} takes a value, not {value!r}")
    return [action.option_strings[-1], str(value)]


def _text(value: Any, key: str, where: str) -> str:
    if value is None or isinstance(value, bool) or not isinstance(value, str | int | float):
        raise InputError(f"{where}: {key} must be text, got {value!r}")
    text = str(value).strip()
    if not text:
        raise InputError(f"{where}: {key} is empty")
    return text


def _output_name(value: str, where: str) -> str:
    """An output name under the batch folder: relative, without ``..``, not hidden."""
    p = PurePath(value.replace("\\", "/"))
    if p.is_absolute() or not p.parts or ".." in p.parts:
        raise InputError(f"{where}: output {value!r} must be a relative name inside the folder")
    if any(part.startswith(".") for part in p.parts):
        raise InputError(f"{where}: output {value!r}: names starting with '.' are the batch's own")
    if p.as_posix() in ("batch.json", "index.html"):
        raise InputError(f"{where}: output {value!r} is the batch's own file")
    return p.as_posix()


@dataclass(frozen=True)
class Job:
    """One output of a batch: a picture animated with a clip.

    Attributes
    ----------
    picture : str
        A picture file, a character folder, an AnimatedDrawings folder or a bundled name.
    motion : str
        A BVH file or a bundled clip's name.
    output : str
        The output's name inside the batch folder (``/``-separated); its suffix picks the
        format, as for ``charanim animate -o``.
    options : tuple of (str, str)
        ``animate``'s options, as command-line words (``("--size", "160x120")``), in the
        order given.
    """

    picture: str
    motion: str
    output: str
    options: tuple[str, ...] = field(default=())

    def args(self, output: str | os.PathLike[str]) -> argparse.Namespace:
        """The ``animate`` arguments of this job, writing to ``output``.

        Raises
        ------
        InputError
            An option ``animate`` refuses (a bad choice or a value of the wrong type).
        """
        argv = ["--motion", self.motion, "-o", os.fspath(output), "--quiet", *self.options]
        try:
            return _animate_parser().parse_args([self.picture, *argv])
        except InputError as exc:
            raise InputError(f"job {self.output}: {exc}") from None

    def option(self, name: str) -> str | None:
        """The value of the option ``--name`` (``"joints"``), or None when it is not set."""
        flag = "--" + name.replace("_", "-")
        words = list(self.options)
        for k, word in enumerate(words[:-1]):
            if word == flag:
                return words[k + 1]
        return None

    def to_json(self) -> dict[str, Any]:
        """The job as the manifest records it."""
        return {
            "picture": self.picture,
            "motion": self.motion,
            "output": self.output,
            "options": list(self.options),
        }


def _resolve(value: str, base: Path | None) -> str:
    """A path relative to the jobs file when a file of that name is there, else as given
    (a path relative to the working folder, or a bundled name)."""
    if base is None or Path(value).is_absolute():
        return value
    beside = base / value
    return os.fspath(beside) if beside.exists() else value


def jobs_from_records(
    records: Iterable[Mapping[str, Any]], *, source: str = "jobs", base: Path | None = None
) -> list[Job]:
    """Jobs from mappings with the keys ``picture``, ``motion``, ``output`` and options.

    Parameters
    ----------
    records : iterable of mappings
        One per job (a CSV row, a YAML or JSON list item).
    source : str
        Named in the errors (the jobs file).
    base : Path, optional
        Relative file names are looked up here first (the jobs file's folder).

    Returns
    -------
    list of Job
        In the order given. Each job's options are checked by ``animate``'s parser.

    Raises
    ------
    InputError
        A record that is not a mapping, a missing key, an unknown option, a bad value, an
        output name that is not a relative name inside the folder, or two jobs with the
        same output.
    """
    jobs: list[Job] = []
    seen: dict[str, int] = {}
    for k, record in enumerate(records, start=1):
        where = f"{source}: job {k}"
        if not isinstance(record, Mapping):
            raise InputError(
                f"{where}: expected a mapping of {', '.join(JOB_KEYS)}, got {record!r}"
            )
        missing = [key for key in JOB_KEYS if record.get(key) in (None, "")]
        if missing:
            raise InputError(f"{where}: no {', '.join(missing)}")
        picture = _resolve(_text(record["picture"], "picture", where), base)
        motion = _resolve(_text(record["motion"], "motion", where), base)
        output = _output_name(_text(record["output"], "output", where), where)
        if output in seen:
            raise InputError(f"{where}: output {output} is also job {seen[output]}'s")
        seen[output] = k
        argv: list[str] = []
        for key, value in record.items():
            if key in JOB_KEYS:
                continue
            if not isinstance(key, str):
                raise InputError(f"{where}: key {key!r} is not text")
            name = key.strip().lower().replace("-", "_")
            if name in ("joints", "mask", "mapping") and isinstance(value, str) and value.strip():
                value = _resolve(value.strip(), base)
            argv += _option_argv(key, value, where)
        job = Job(picture, motion, output, tuple(argv))
        job.args(output)  # animate's parser checks the options now, not when the job runs
        jobs.append(job)
    if not jobs:
        raise InputError(f"{source}: no jobs")
    return jobs


def read_jobs(path: str | os.PathLike[str]) -> list[Job]:
    """Read the jobs of a batch from a CSV, YAML or JSON file.

    Parameters
    ----------
    path : path-like
        ``.csv``: a header row ``picture,motion,output`` plus any option columns, one job per
        row (an empty cell leaves the option at its default). ``.yaml``/``.yml``/``.json``: a
        list of mappings with the same keys (or a mapping whose ``jobs`` is that list).
        Relative file names are looked up beside the jobs file first.

    Returns
    -------
    list of Job

    Raises
    ------
    InputError
        A missing or unreadable file, an unknown suffix, malformed content, or a bad job
        (see :func:`jobs_from_records`).
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such jobs file")
    suffix = p.suffix.lower()
    try:
        text = p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: cannot read the jobs file: {exc}") from None
    records: Any
    if suffix == ".csv":
        reader = csv.DictReader(text.splitlines())
        header = [h.strip() for h in reader.fieldnames or []]
        missing = [key for key in JOB_KEYS if key not in header]
        if missing:
            raise InputError(
                f"{p}: the header row must name {', '.join(JOB_KEYS)} (missing "
                f"{', '.join(missing)}), got {','.join(header) or 'nothing'}"
            )
        records = []
        for row in reader:
            if None in row:
                raise InputError(f"{p}: line {reader.line_num} has more cells than the header")
            cells = {k.strip(): (v or "").strip() for k, v in row.items()}
            if any(cells.values()):  # blank lines are skipped
                records.append(cells)
    elif suffix in (".yaml", ".yml", ".json"):
        try:
            if suffix == ".json":
                records = json.loads(text)
            else:
                import yaml

                records = yaml.safe_load(text)
        except (ValueError, ImportError) as exc:  # json and yaml errors are ValueErrors
            raise InputError(f"{p}: not valid {suffix[1:].upper()}: {exc}") from None
        except Exception as exc:  # yaml.YAMLError
            raise InputError(f"{p}: not valid YAML: {exc}") from None
        if isinstance(records, Mapping) and "jobs" in records:
            records = records["jobs"]
        if not isinstance(records, list):
            raise InputError(f"{p}: expected a list of jobs, got {type(records).__name__}")
    else:
        raise InputError(f"{p}: a jobs file is .csv, .yaml, .yml or .json, not {p.suffix!r}")
    return jobs_from_records(records, source=str(p), base=p.parent)


def _pictures_in(folder: Path) -> list[str]:
    """The pictures and character folders directly inside ``folder``, by name."""
    from charanim.adimport import is_ad_folder
    from charanim.character import is_character_folder

    found = []
    for entry in sorted(folder.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.is_dir() and (is_character_folder(entry) or is_ad_folder(entry)):
            found.append(os.fspath(entry))
        elif entry.is_file() and entry.suffix.lower() in PICTURE_SUFFIXES:
            if entry.stem.endswith((".mask", "_mask")) or entry.stem == "mask":
                continue  # a picture's mask beside it, not a picture
            found.append(os.fspath(entry))
    return found


def _stem(value: str) -> str:
    p = Path(value)
    return p.stem if p.suffix.lower() in (*PICTURE_SUFFIXES, ".bvh") else p.name


def cross_product(
    pictures: str | os.PathLike[str] | Sequence[str],
    motions: Sequence[str],
    *,
    suffix: str = ".mp4",
    options: Mapping[str, Any] | None = None,
) -> list[Job]:
    """Every picture animated with every clip.

    Parameters
    ----------
    pictures : path-like or sequence of str
        A folder (its pictures, character folders and AnimatedDrawings folders, masks named
        ``*.mask.png``/``*_mask.png``/``mask.png`` left out) or a list of pictures, folders
        or bundled names.
    motions : sequence of str
        BVH files or bundled clips' names.
    suffix : str
        The outputs' suffix (``.mp4``, ``.webm``, ``.gif``; ``""`` for PNG folders); each is
        named ``PICTURE_MOTION`` + suffix.
    options : mapping, optional
        ``animate``'s options for every job (``{"size": "160x120"}``).

    Returns
    -------
    list of Job
        Picture-major: a picture's clips follow each other.

    Raises
    ------
    InputError
        An empty folder or list, a missing folder, or a bad option.
    """
    if isinstance(pictures, str | os.PathLike) and Path(pictures).is_dir():
        folder = Path(pictures)
        names = _pictures_in(folder)
        if not names:
            raise InputError(
                f"{folder}: no pictures ({', '.join(PICTURE_SUFFIXES)}) or character folders"
            )
    elif isinstance(pictures, str | os.PathLike):
        raise InputError(f"--pictures {os.fspath(pictures)}: no such folder")
    else:
        names = [str(p) for p in pictures]
    motions = [str(m) for m in motions if str(m).strip()]
    if not names or not motions:
        raise InputError("a cross product needs at least one picture and one clip")
    stems = [_stem(n) for n in names]
    if len(set(stems)) < len(stems):
        raise InputError(f"pictures with the same name would share outputs: {', '.join(names)}")
    records = [
        {
            "picture": name,
            "motion": motion,
            "output": f"{stem}_{_stem(motion)}{suffix}",
            **dict(options or {}),
        }
        for name, stem in zip(names, stems, strict=True)
        for motion in motions
    ]
    return jobs_from_records(records, source="--pictures/--motions")
