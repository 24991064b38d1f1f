"""The work of a batch, shared by every engine: which pictures to prepare, the keys of the
jobs' inputs, and the two kinds of task (prepare a picture, animate one job with it).

A picture is prepared once, with the clip (and ``up_axis``, ``mapping``) of its first job,
and every job of that picture is animated from that character: with another clip the
animation moves the clip onto the character's start pose (``animate``'s ``align``), as
``charanim animate CHARACTER/`` does with a saved character. A saved character folder is
not prepared at all.

The tasks never raise for a job's own failure: they return a record with its error, so
that one bad picture or clip never stops the others.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from charanim.batch.jobs import Job
from charanim.batch.state import files_hash, text_hash
from charanim.errors import CharanimError, InputError

__all__ = [
    "BATCH_DIR",
    "PictureSpec",
    "Plan",
    "animate_job",
    "job_key",
    "plan_pictures",
    "prepare_picture",
]

#: The batch's own files inside its folder: the prepared characters and the previews.
BATCH_DIR: Final[str] = ".batch"
PREVIEW_FRAMES: Final[int] = 5
PREVIEW_HEIGHT: Final[int] = 96


@dataclass(frozen=True)
class PictureSpec:
    """One picture of a batch and how it is prepared.

    Attributes
    ----------
    picture, joints, mask : str or None
        As a job names them (``joints``/``mask`` None: the defaults beside the picture).
    motion, up_axis, mapping : str or None
        The clip it is prepared with (its first job's).
    saved : bool
        A saved character folder: loaded, not prepared.
    key : str
        SHA-256 over its files and the preparation clip; names its cached character.
    error : str or None
        Why it cannot be prepared (a missing picture or joints file), found while planning.
    """

    picture: str
    joints: str | None
    mask: str | None
    motion: str
    up_axis: str | None
    mapping: str | None
    saved: bool = False
    key: str = ""
    error: str | None = None


@dataclass
class Plan:
    """The pictures of a batch and the jobs to run, with their inputs' keys."""

    pictures: dict[str, PictureSpec] = field(default_factory=dict)
    #: output -> (job, picture key, job key), for the jobs to run, in order.
    todo: dict[str, tuple[Job, str, str]] = field(default_factory=dict)

    def jobs_of(self, picture_key: str) -> list[tuple[Job, str]]:
        """The jobs to run with a picture, with their keys."""
        return [(j, k) for j, p, k in self.todo.values() if p == picture_key]


def _picture_files(picture: str, joints: str | None, mask: str | None) -> tuple[bool, dict]:
    """Whether ``picture`` is a saved character, and the files that make it."""
    from charanim import data
    from charanim.adimport import AD_FILES, is_ad_folder
    from charanim.character import is_character_folder
    from charanim.inputs import joints_path, picture_path

    path = Path(picture)
    files: dict[str, Path] = {}
    if path.is_dir() and is_character_folder(path):
        if joints or mask:
            raise InputError(f"{picture} is a prepared character: joints and mask do not apply")
        files = {f"character/{p.name}": p for p in sorted(path.iterdir()) if p.is_file()}
        return True, files
    if path.is_dir():
        if not is_ad_folder(path):
            raise InputError(
                f"{picture} is a folder but neither a saved character (manifest.json) nor an "
                "AnimatedDrawings folder (texture.png, mask.png, char_cfg.yaml)"
            )
        files = {f"ad/{name}": path / name for name in AD_FILES}
    else:
        pic = picture_path(picture)
        if not pic.is_file():
            raise InputError(f"no character or picture at {picture}")
        files["picture"] = pic
        files["joints"] = joints_path(picture, joints)
        if mask is None and picture in data.characters() and not path.exists():
            guess = data.character_dir(picture) / "mask.png"
            if guess.is_file():
                files["mask"] = guess
    if joints:
        files["joints"] = Path(joints)
    if mask:
        files["mask"] = Path(mask)
    for name, p in files.items():
        if not p.is_file():
            raise InputError(f"{picture}: no {name.split('/')[-1]} file at {p}")
    return False, files


def _motion_files(motion: str, mapping: str | None) -> dict[str, Path]:
    from charanim.inputs import motion_path

    files = {"motion": motion_path(motion)}
    if mapping:
        files["mapping"] = Path(mapping)
    for name, p in files.items():
        if not p.is_file():
            raise InputError(f"no {name} file at {p}")
    return files


def plan_pictures(jobs: list[Job]) -> tuple[dict[str, PictureSpec], dict[str, str]]:
    """The pictures of ``jobs``, each once, and which one each job uses.

    Returns
    -------
    pictures : dict of str to PictureSpec
        By key.
    picture_of : dict of str to str
        Output name -> picture key.
    """
    groups: dict[tuple[str, str | None, str | None], list[Job]] = {}
    for job in jobs:
        groups.setdefault((job.picture, job.option("joints"), job.option("mask")), []).append(job)
    pictures: dict[str, PictureSpec] = {}
    picture_of: dict[str, str] = {}
    for name, group in groups.items():
        picture, joints, mask = name
        try:
            saved, files = _picture_files(picture, joints, mask)
        except (CharanimError, OSError) as exc:
            saved, files, error = False, {}, str(exc)
        else:
            error = None
        # Prepared with the first of its jobs' clips that can be found.
        first = group[0]
        if error is None and not saved:
            for job in group:
                try:
                    clip = _motion_files(job.motion, job.option("mapping"))
                except (CharanimError, OSError) as exc:
                    error = error or str(exc)
                    continue
                first, error = job, None
                files.update(clip)
                break
        up_axis, mapping = first.option("up_axis"), first.option("mapping")
        if error is None:
            setting = "saved" if saved else f"up_axis={up_axis}"
            key = text_hash(files_hash(files) + setting)[:24]
        else:
            key = text_hash(repr(name))[:24]
        spec = PictureSpec(picture, joints, mask, first.motion, up_axis, mapping, saved, key, error)
        pictures[key] = spec
        for job in group:
            picture_of[job.output] = key
    return pictures, picture_of


def job_key(job: Job, picture: PictureSpec) -> str:
    """The key of a job's inputs: its picture's, its clip's bytes, its options and output."""
    try:
        motion = files_hash(_motion_files(job.motion, job.option("mapping")))
    except (CharanimError, OSError) as exc:
        motion = f"error: {exc}"
    return text_hash("\n".join([picture.key, motion, job.output, *job.options]))[:24]


def _motion_args(spec: PictureSpec) -> argparse.Namespace:
    return argparse.Namespace(motion=spec.motion, up_axis=spec.up_axis, mapping=spec.mapping)


def prepare_picture(spec: PictureSpec) -> Any:
    """Prepare (or load, for a saved character) one picture of a batch.

    Returns
    -------
    Character

    Raises
    ------
    CharanimError
        Whatever preparing it raises (a bad picture, joints or clip).
    """
    from charanim.commands.animate import _character, _load_motion

    if spec.error is not None:
        raise InputError(spec.error)
    if spec.saved:
        from charanim.character import load_character

        return load_character(spec.picture)
    motion = _load_motion(_motion_args(spec))
    # The batch keeps its prepared characters under OUT/.batch: not in the user's cache too.
    args = argparse.Namespace(
        character=spec.picture, joints=spec.joints, mask=spec.mask, no_cache=True, quiet=True
    )
    return _character(args, motion)


class _Collect(logging.Handler):
    """Keeps the warnings charanim logs during a job, for its manifest entry."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


def failure(exc: BaseException) -> str:
    """A job's error as the manifest and the report show it."""
    if isinstance(exc, CharanimError):
        return str(exc)
    tail = traceback.format_exception(type(exc), exc, exc.__traceback__)[-3:]
    return f"internal error: {type(exc).__name__}: {exc}\n{''.join(tail)}"


def run_recorded(fn: Callable[[], Any]) -> tuple[Any, dict[str, Any]]:
    """Run ``fn``, returning its value (None on failure) and a record of state, seconds,
    error and warnings."""
    handler = _Collect()
    logger = logging.getLogger("charanim")
    logger.addHandler(handler)
    t0 = time.perf_counter()
    try:
        value, state, error = fn(), "done", None
    except Exception as exc:  # a job's failure is recorded, never raised
        value, state, error = None, "failed", failure(exc)
    finally:
        logger.removeHandler(handler)
    record = {
        "state": state,
        "seconds": round(time.perf_counter() - t0, 3),
        "error": error,
        "warnings": handler.messages,
        "pid": os.getpid(),
    }
    return value, record


def animate_job(character: Any, job: Job, out: str | os.PathLike[str]) -> dict[str, Any]:
    """Animate one job with its prepared character, written atomically under ``out``.

    Returns
    -------
    dict
        ``state`` (``done``/``failed``), ``seconds``, ``error``, ``warnings``, ``pid``,
        ``bytes`` (of the output) and ``preview`` (its strip's name under ``out``, or None).
    """
    from charanim.commands.animate import _run

    final = Path(out) / job.output

    def work() -> None:
        final.parent.mkdir(parents=True, exist_ok=True)
        # The writer renames its temporary into place, replacing a previous output.
        _run(job.args(final), lambda args, motion: character)

    _, record = run_recorded(work)
    record["bytes"] = _size(final) if record["state"] == "done" else None
    record["preview"] = None
    if record["state"] == "done":
        try:
            record["preview"] = write_preview(final, Path(out))
        except Exception as exc:  # a missing preview is no failure of the job
            record["warnings"].append(f"no preview: {exc}")
    return record


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.iterdir() if p.is_file())
    return path.stat().st_size


# --------------------------------------------------------------------------------------
# previews


def _pick(n: int, k: int = PREVIEW_FRAMES) -> list[int]:
    if n <= k:
        return list(range(n))
    return [round(i * (n - 1) / (k - 1)) for i in range(k)]


def _video_thumbs(path: Path) -> list[Any]:
    import av

    with av.open(os.fspath(path)) as container:
        stream = container.streams.video[0]
        n = stream.frames
        if n <= 0:  # WebM does not say: count first
            n = sum(1 for _ in container.decode(video=0))
            container.seek(0)
        want = set(_pick(n))
        thumbs = []
        for k, frame in enumerate(container.decode(video=0)):
            if k in want:
                w = max(1, round(frame.width * PREVIEW_HEIGHT / frame.height))
                thumbs.append(frame.reformat(width=w, height=PREVIEW_HEIGHT).to_image())
        return thumbs


def _still_thumbs(path: Path) -> list[Any]:
    from PIL import Image, ImageSequence

    if path.is_dir():
        names = sorted(path.glob("frame_*.png"))
        return [Image.open(names[k]).convert("RGBA") for k in _pick(len(names))]
    with Image.open(path) as im:
        if path.suffix.lower() == ".gif":
            frames = [f.convert("RGBA") for f in ImageSequence.Iterator(im)]
            return [frames[k] for k in _pick(len(frames))]
        sheet = im.convert("RGBA")
        sheet.thumbnail((PREVIEW_HEIGHT * PREVIEW_FRAMES, PREVIEW_HEIGHT * 2))
        return [sheet]


def write_preview(final: Path, out: Path) -> str:
    """A strip of a few frames of the output, ``PREVIEW_HEIGHT`` pixels high, as a PNG under
    ``out/.batch/previews``; returns its name relative to ``out``."""
    from PIL import Image

    from charanim.batch.state import atomic_write_bytes

    suffix = final.suffix.lower()
    thumbs = _video_thumbs(final) if suffix in (".mp4", ".webm") else _still_thumbs(final)
    if not thumbs:
        raise InputError(f"{final}: no frames to preview")
    thumbs = [t if t.height == PREVIEW_HEIGHT or suffix == ".png" else _scaled(t) for t in thumbs]
    strip = Image.new("RGBA", (sum(t.width for t in thumbs), max(t.height for t in thumbs)))
    x = 0
    for t in thumbs:
        strip.paste(t, (x, 0))
        x += t.width
    rel = Path(BATCH_DIR) / "previews" / (final.relative_to(out).as_posix().replace("/", "__"))
    target = out / rel.with_name(rel.name + ".png")
    target.parent.mkdir(parents=True, exist_ok=True)
    import io

    buf = io.BytesIO()
    strip.save(buf, format="PNG", optimize=False)
    atomic_write_bytes(target, buf.getvalue())
    return target.relative_to(out).as_posix()


def _scaled(image: Any) -> Any:
    w = max(1, round(image.width * PREVIEW_HEIGHT / image.height))
    return image.resize((w, PREVIEW_HEIGHT))
