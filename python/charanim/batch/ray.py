"""The Ray engine: the same jobs as Ray tasks, on this machine or a cluster.

One preparation task per picture returns its :class:`~charanim.character.Character`, which
stays in Ray's object store; each animation task takes that object (Ray resolves it in the
worker, its arrays read zero-copy from the store, never re-read from disk) and writes its
output under the batch folder, which must therefore be a path every node sees (a shared
file system). A task whose worker dies (a killed process, a lost node) is run again, up to
:data:`MAX_RETRIES` times; as every output is written to a temporary and renamed into
place, a retried job still leaves exactly one output. Errors of a job itself are not
retried: they come back as the job's record.

Ray is an optional dependency: ``pip install "charanim[ray]"``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

from charanim.batch.jobs import Job
from charanim.batch.work import PictureSpec, Plan, animate_job, failure, prepare_picture
from charanim.errors import InputError

__all__ = ["MAX_RETRIES", "require_ray", "run_ray"]

#: Retries of a task whose worker process died.
MAX_RETRIES: Final[int] = 3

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


def _animate_task(character: Any, job: Job, out: str) -> dict[str, Any]:
    if isinstance(character, str):
        return {"state": "failed", "seconds": 0.0, "error": character, "warnings": []}
    return animate_job(character, job, out)


def run_ray(
    plan: Plan,
    out: Path,
    report: Report,
    *,
    address: str | None = None,
    threads: int | None = None,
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
    """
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
        folder = os.fspath(out.absolute())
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
                report(output, record)
    finally:
        if started:
            ray.shutdown()
