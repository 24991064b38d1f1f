"""Batches: many pictures x many clips, each picture prepared once, resumable, on a local
process pool or a Ray cluster.

::

    import charanim

    result = charanim.batch("jobs.csv", "out/")            # or a list of Job / dicts
    result = charanim.batch(jobs, "out/", engine="ray", address="auto")
    print(result.summary())

The batch folder holds the outputs under the jobs' names, ``batch.json`` (each job's
state, its inputs' key, its seconds and error: :mod:`charanim.batch.state`), ``index.html``
(a contact sheet: :mod:`charanim.batch.report`) and ``.batch/`` (the prepared characters
and the previews). Running a batch again skips the jobs done with the same inputs and the
jobs that failed with the same inputs (unless ``retry_failed``); a job whose picture, clip
or options changed runs again.

The module is callable: ``charanim.batch(...)`` is :func:`batch`.
"""

from __future__ import annotations

import os
import sys
import time
import types
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from charanim._fs import sweep_partials
from charanim.batch.jobs import Job, cross_product, jobs_from_records, read_jobs
from charanim.batch.state import Manifest
from charanim.batch.work import BATCH_DIR, Plan, job_key, plan_pictures
from charanim.errors import InputError

__all__ = ["ENGINES", "BatchResult", "Job", "batch", "cross_product", "read_jobs"]

#: The engines a batch runs on.
ENGINES: Final[tuple[str, ...]] = ("local", "ray")


@dataclass
class BatchResult:
    """What a batch did.

    Attributes
    ----------
    out : Path
        The batch folder.
    done, failed : list of str
        Outputs done and failed in this run.
    skipped : list of str
        Outputs already done with the same inputs (not run again).
    skipped_failed : list of str
        Outputs that failed before with the same inputs and were not retried.
    seconds : float
        Wall time of the run.
    report : Path or None
        ``index.html``.
    """

    out: Path
    done: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    skipped_failed: list[str] = field(default_factory=list)
    seconds: float = 0.0
    report: Path | None = None

    @property
    def n_jobs(self) -> int:
        """Every job of the batch."""
        return len(self.done) + len(self.failed) + len(self.skipped) + len(self.skipped_failed)

    @property
    def ok(self) -> bool:
        """Whether every job is done (now or before)."""
        return not self.failed and not self.skipped_failed

    def summary(self) -> str:
        """One line: counts, time and the report's path."""
        parts = [f"{len(self.done)} done"]
        if self.skipped:
            parts.append(f"{len(self.skipped)} already done")
        n_failed = len(self.failed) + len(self.skipped_failed)
        if n_failed:
            again = f" ({len(self.skipped_failed)} not retried)" if self.skipped_failed else ""
            parts.append(f"{n_failed} failed{again}")
        rate = ""
        if self.done and self.seconds > 0:
            rate = f", {60 * len(self.done) / self.seconds:.1f} jobs/min"
        where = f" -> {self.report}" if self.report else ""
        return f"batch: {self.n_jobs} jobs: {', '.join(parts)} in {self.seconds:.1f} s{rate}{where}"


def _as_jobs(jobs: Any) -> list[Job]:
    if isinstance(jobs, str | os.PathLike):
        return read_jobs(jobs)
    if isinstance(jobs, Iterable):
        items = list(jobs)
        if items and all(isinstance(j, Job) for j in items):
            return items
        if all(isinstance(j, Mapping) for j in items):
            return jobs_from_records(items)
    raise InputError(
        "jobs must be a jobs file (.csv, .yaml, .json), a list of Job or a list of mappings "
        f"with picture, motion and output, got {type(jobs).__name__}"
    )


def plan(jobs: list[Job], manifest: Manifest, *, retry_failed: bool) -> tuple[Plan, dict]:
    """The pictures and the jobs still to run; also ``{output: ("done"|"failed", key)}``
    for the jobs finished before."""
    pictures, picture_of = plan_pictures(jobs)
    todo: dict[str, tuple[Job, str, str]] = {}
    finished: dict[str, tuple[str, str]] = {}
    for job in jobs:
        pkey = picture_of[job.output]
        key = job_key(job, pictures[pkey])
        state = manifest.finished(job.output, key, retry_failed=retry_failed)
        if state is None:
            todo[job.output] = (job, pkey, key)
        else:
            finished[job.output] = (state, key)
    return Plan(pictures, todo), finished


def batch(
    jobs: Any,
    out: str | os.PathLike[str],
    *,
    engine: str = "local",
    retry_failed: bool = False,
    workers: int | None = None,
    threads: int | None = None,
    address: str | None = None,
    ray_outputs: str = "shared",
    progress: bool | None = None,
    report: bool = True,
) -> BatchResult:
    """Run a batch of animations into the folder ``out``.

    Parameters
    ----------
    jobs : path-like, list of Job, or list of mappings
        A jobs file (:func:`~charanim.batch.jobs.read_jobs`), jobs
        (:func:`~charanim.batch.jobs.cross_product`), or mappings with ``picture``,
        ``motion``, ``output`` and any of ``animate``'s options.
    out : path-like
        The batch folder (created if missing).
    engine : {"local", "ray"}
        ``"local"``: a process pool on this machine (:mod:`charanim.batch.local`);
        ``"ray"``: Ray tasks (:mod:`charanim.batch.ray`, needs ``pip install charanim[ray]``).
    retry_failed : bool
        Run again the jobs that failed before with the same inputs.
    workers, threads : int, optional
        The local pool's processes and cores per process (default: from the machine,
        :func:`charanim.batch.local.pool_shape`); for Ray, ``threads`` is each task's CPUs.
    address : str, optional
        The Ray cluster to join (``"auto"``, ``"ray://head:10001"``); default a local Ray
        unless one is already initialised.
    ray_outputs : {"shared", "driver"}
        With Ray: ``"shared"``, the tasks write the outputs under ``out``, a path every
        node sees; ``"driver"``, the tasks return the outputs' bytes and this process
        writes them (a cluster without a shared file system).
    progress : bool, optional
        A progress bar over the jobs on stderr (default: when stderr is a terminal).
    report : bool
        Write ``index.html`` at the end.

    Returns
    -------
    BatchResult

    Raises
    ------
    InputError
        Bad jobs (an unknown option, two jobs with one output, ...), an unknown engine, an
        ``out`` that is a file or holds another kind of ``batch.json``, or Ray missing.
        A job's own failure (a bad picture, a clip that cannot be read) is not raised: it
        is recorded and reported, and the other jobs go on.
    """
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    for name, value in (("workers", workers), ("threads", threads)):
        if value is not None and (
            isinstance(value, bool) or not isinstance(value, int) or value < 1
        ):
            raise InputError(f"{name} must be a positive integer, got {value!r}")
    t0 = time.perf_counter()
    job_list = _as_jobs(jobs)
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{folder}: the batch folder is a file")
    if engine == "ray":
        from charanim.batch.ray import OUTPUTS, require_ray

        if ray_outputs not in OUTPUTS:
            raise InputError(
                f"ray_outputs must be one of {', '.join(OUTPUTS)}, got {ray_outputs!r}"
            )
        require_ray()
    folder.mkdir(parents=True, exist_ok=True)
    (folder / BATCH_DIR).mkdir(exist_ok=True)
    manifest = Manifest(folder)
    work, finished = plan(job_list, manifest, retry_failed=retry_failed)
    result = BatchResult(out=folder)
    for output, (state, _key) in finished.items():
        (result.skipped if state == "done" else result.skipped_failed).append(output)

    for output, (job, pkey, key) in work.todo.items():
        sweep_partials(folder / output)  # what a killed earlier batch left
        manifest.update(
            output, **job.to_json(), key=key, character=pkey, state="pending", error=None
        )
    manifest.save()

    from tqdm import tqdm

    show = sys.stderr.isatty() if progress is None else bool(progress)
    bar = tqdm(
        total=len(job_list),
        initial=len(finished),
        unit="job",
        desc="batch",
        file=sys.stderr,
        disable=not show,
        dynamic_ncols=True,
    )
    n_failed = len(result.skipped_failed)
    bar.set_postfix(done=len(result.skipped), failed=n_failed, refresh=False)

    def record(output: str, rec: dict[str, Any]) -> None:
        nonlocal n_failed
        keys = ("state", "seconds", "error", "warnings", "bytes", "pid")
        entry = {k: rec.get(k) for k in keys}
        entry["preview"] = rec.get("preview")
        entry["engine"] = engine
        manifest.update(output, **entry)
        manifest.save()
        if rec.get("state") == "done":
            result.done.append(output)
        else:
            result.failed.append(output)
            n_failed += 1
        bar.set_postfix(done=len(result.done) + len(result.skipped), failed=n_failed, refresh=False)
        bar.update(1)

    try:
        if work.todo:
            if engine == "local":
                from charanim.batch.local import run_local

                run_local(work, folder, record, workers=workers, threads=threads)
            else:
                from charanim.batch.ray import run_ray

                run_ray(work, folder, record, address=address, threads=threads, outputs=ray_outputs)
        for output in work.todo:
            # Every task has ended: what a killed writer left (a retried Ray task's first
            # try) is no one's any more.
            sweep_partials(folder / output, writers_ended=True)
        for output in work.todo:  # a job an engine lost is no job done
            if output not in result.done and output not in result.failed:
                record(output, {"state": "failed", "seconds": 0.0, "error": "not run"})
    finally:
        bar.close()
        result.seconds = time.perf_counter() - t0
        if report:
            from charanim.batch.report import write_report

            result.report = write_report(folder, manifest, [j.output for j in job_list])
    return result


class _CallableModule(types.ModuleType):
    """Lets ``charanim.batch(...)`` call :func:`batch` while ``charanim.batch.jobs`` etc.
    stay importable."""

    def __call__(self, *args: Any, **kwargs: Any) -> BatchResult:
        return batch(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
