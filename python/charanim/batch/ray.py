"""The Ray engine: the same jobs as Ray tasks, on this machine or a cluster.

One preparation task per picture returns its :class:`~charanim.character.Character`, which
stays in Ray's object store; each animation task takes that object (Ray resolves it in the
worker, its arrays read zero-copy from the store, never re-read from disk) and animates
its job. Where its output goes is ``outputs``:

* ``"shared"`` (the default): the task writes it under the batch folder, which must then
  be a path every node sees (a shared file system, or a single machine);
* ``"driver"``: the task writes it to a temporary folder of its own node and returns its
  bytes (and its preview's) through the object store; the driver writes them under the
  batch folder, atomically as well. For a cluster without a shared file system; the
  driver's disk and network then carry every output.

A task whose worker dies (a killed process, a lost node) is run again, up to
:data:`MAX_RETRIES` times; as every output is written to a temporary and renamed into
place, a retried job still leaves exactly one output. Errors of a job itself are not
retried: they come back as the job's record.

Ray is an optional dependency: ``pip install "charanim[ray]"``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

from charanim.batch.jobs import Job
from charanim.batch.work import PictureSpec, Plan, animate_job, failure, prepare_picture
from charanim.errors import InputError

__all__ = ["MAX_RETRIES", "OUTPUTS", "require_ray", "run_ray"]

#: Retries of a task whose worker process died.
MAX_RETRIES: Final[int] = 3
#: Where the outputs are written: by the tasks under a shared folder, or by the driver.
OUTPUTS: Final[tuple[str, ...]] = ("shared", "driver")

INSTALL_HINT: Final[str] = (
    '--engine ray needs Ray, which is not installed: pip install "charanim[ray]" '
    '(or pip install "ray>=2.60"); --engine local needs nothing more'
)

Report = Callable[[str, dict[str, Any]], None]


def require_ray() -> Any:
    """The ``ray`` module, or an InputError that says how to install it."""
    try:
        import ray
    except ImportError:
        raise InputError(INSTALL_HINT) from None
    return ray


def _prepare_task(spec: PictureSpec) -> Any:
    """A prepared character, or the text of why it could not be prepared."""
    try:
        return prepare_picture(spec)
    except Exception as exc:  # handed to the picture's jobs, which report it
        return f"preparing {spec.picture}: {failure(exc)}"


def _animate_task(character: Any, job: Job, out: str | None) -> dict[str, Any]:
    """Animate one job; with ``out`` None, into a temporary folder whose files come back in
    the record (``files``: see :func:`_pack`)."""
    if isinstance(character, str):
        return {"state": "failed", "seconds": 0.0, "error": character, "warnings": []}
    if out is not None:
        return animate_job(character, job, out)
    tmp = Path(tempfile.mkdtemp(prefix="charanim-batch-"))
    try:
        record = animate_job(character, job, tmp)
        if record["state"] == "done":
            record["files"] = _pack(tmp, job.output, record.get("preview"))
        return record
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _pack(folder: Path, output: str, preview: str | None) -> dict[str, Any]:
    """A job's output and preview as bytes: ``{"output": bytes or {frame name: bytes},
    "preview": bytes or None}``."""
    final = folder / output
    if final.is_dir():
        data: Any = {p.name: p.read_bytes() for p in sorted(final.iterdir()) if p.is_file()}
    else:
        data = final.read_bytes()
    return {"output": data, "preview": (folder / preview).read_bytes() if preview else None}


def _unpack(out: Path, output: str, record: dict[str, Any]) -> dict[str, Any]:
    """Write a returned output (and its preview) under ``out``, each through a temporary
    renamed into place; the record without its bytes."""
    from charanim._fs import swap_in_folder
    from charanim.batch.state import atomic_write_bytes
    from charanim.writers.temp import _remove_frame_folder

    files = record.pop("files")
    final = out / output
    final.parent.mkdir(parents=True, exist_ok=True)
    data = files["output"]
    if isinstance(data, dict):  # a PNG folder: filled beside, then swapped in
        tmp = final.with_name(f".{final.name}.partial-{os.getpid()}")
        _remove_frame_folder(tmp)
        tmp.mkdir()
        for name, blob in data.items():
            (tmp / Path(name).name).write_bytes(blob)
        if final.is_dir():
            swap_in_folder(tmp, final, _remove_frame_folder)
        else:
            os.rename(tmp, final)
        record["bytes"] = sum(len(b) for b in data.values())
    else:
        tmp = final.with_name(f".{final.stem}.partial-{os.getpid()}{final.suffix}")
        try:
            tmp.write_bytes(data)
            os.replace(tmp, final)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        record["bytes"] = len(data)
    if files["preview"] is not None and record.get("preview"):
        (out / record["preview"]).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(out / record["preview"], files["preview"])
    return record


def run_ray(
    plan: Plan,
    out: Path,
    report: Report,
    *,
    address: str | None = None,
    threads: int | None = None,
    outputs: str = "shared",
) -> None:
    """Run the plan's jobs as Ray tasks, calling ``report(output, record)`` in this thread
    as each finishes.

    Parameters
    ----------
    plan : Plan
    out : Path
        The batch folder, a path the workers see too.
    report : callable
    address : str, optional
        Passed to ``ray.init``; ignored when Ray is already initialised (the caller's
        session is used as it is, and left running).
    threads : int, optional
        CPUs each task reserves (default 1).
    outputs : {"shared", "driver"}
        Who writes the outputs (see the module's text).
    """
    if outputs not in OUTPUTS:
        raise InputError(f"ray outputs must be one of {', '.join(OUTPUTS)}, got {outputs!r}")
    ray = require_ray()
    started = False
    if not ray.is_initialized():
        options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address is not None:
            options["address"] = address
        ray.init(**options)
        started = True
    try:
        cpus = 1 if threads is None else int(threads)
        prepare = ray.remote(num_cpus=cpus, max_retries=MAX_RETRIES)(_prepare_task)
        animate = ray.remote(num_cpus=cpus, max_retries=MAX_RETRIES)(_animate_task)
        folder = os.fspath(out.absolute()) if outputs == "shared" else None
        refs: dict[Any, str] = {}
        for key, spec in plan.pictures.items():
            jobs = plan.jobs_of(key)
            if not jobs:
                continue
            if spec.error is not None:
                for job, _ in jobs:
                    error = f"preparing {spec.picture}: {spec.error}"
                    report(job.output, {"state": "failed", "seconds": 0.0, "error": error})
                continue
            character = prepare.remote(spec)
            for job, _ in jobs:
                refs[animate.remote(character, job, folder)] = job.output
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                output = refs[ref]
                try:
                    record = ray.get(ref)
                except Exception as exc:  # the task died more than MAX_RETRIES times
                    record = {"state": "failed", "seconds": 0.0, "error": f"ray: {exc}"}
                if "files" in record:
                    try:
                        record = _unpack(out, output, record)
                    except OSError as exc:
                        error = f"writing {out / output}: {exc}"
                        record = {**record, "state": "failed", "error": error, "preview": None}
                        record.pop("files", None)
                report(output, record)
    finally:
        if started:
            ray.shutdown()
