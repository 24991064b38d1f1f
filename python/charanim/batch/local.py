"""The local engine: a pool of worker processes on this machine.

The pool has ``workers`` processes of ``threads`` cores each: on Linux every worker is
pinned to its own ``threads`` cores (``sched_setaffinity``), so that the threads a job
starts by itself -- the renderer's bands (one per core, at most 4), FFmpeg's encoder
threads, OpenCV's -- are sized to the worker's share and not to the whole machine (64
workers each starting 64 encoder threads would only add switching). :func:`pool_shape`
chooses the shape from the cores and the jobs (see ``docs/batch.md`` for the
measurements behind it).

Pictures are prepared first, each once, by the pool; a prepared character is saved under
``OUT/.batch/characters/KEY/`` (so a rerun does not prepare it again) and each worker
loads it once and keeps it for the picture's other jobs.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Final

from charanim.batch.jobs import Job
from charanim.batch.work import BATCH_DIR, PictureSpec, Plan, animate_job, run_recorded

__all__ = [
    "MAX_ATTEMPTS",
    "MAX_THREADS_PER_WORKER",
    "MEMORY_PER_WORKER",
    "pool_shape",
    "run_local",
]

#: Memory a worker may need (a 4k photo being prepared; a 480p job needs ~0.3 GB): the pool
#: has no more workers than the machine's memory holds at this much each.
MEMORY_PER_WORKER: Final[int] = 1 << 30
#: Most cores a worker is given (the renderer draws a frame with at most 4 threads).
MAX_THREADS_PER_WORKER: Final[int] = 4
#: How many times a job is tried when its worker process dies under it.
MAX_ATTEMPTS: Final[int] = 2

Report = Callable[[str, dict[str, Any]], None]


def _cores() -> list[int]:
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def _memory() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def pool_shape(
    cores: int, n_jobs: int | None = None, *, workers: int | None = None, threads: int | None = None
) -> tuple[int, int]:
    """The pool's ``(workers, threads)`` for ``n_jobs`` jobs on ``cores`` cores.

    One core per worker when there are at least as many jobs as cores: a job costs the
    same CPU pinned to one core as spread over two (measured, ``docs/batch.md``), and
    single-core workers leave no core idle while a job waits on its own stages. With fewer
    jobs than cores, each worker gets ``cores // n_jobs`` cores (at most 4, the renderer's
    most threads) so that the job's stages run side by side. Never more workers than the
    memory holds at :data:`MEMORY_PER_WORKER` each, nor than the jobs.

    Parameters
    ----------
    cores : int
        The cores this process may use.
    n_jobs : int, optional
        The jobs to run (default: many).
    workers, threads : int, optional
        Either or both fixed by the user; the other follows.
    """
    cores = max(1, int(cores))
    jobs = max(1, int(n_jobs)) if n_jobs is not None else cores
    if threads is None:
        share = cores // workers if workers is not None else cores // min(jobs, cores)
        threads = min(MAX_THREADS_PER_WORKER, max(1, share))
    threads = max(1, int(threads))
    if workers is None:
        workers = max(1, min(cores // threads, jobs))
        memory = _memory()
        if memory is not None:
            workers = max(1, min(workers, memory // MEMORY_PER_WORKER))
    return max(1, int(workers)), threads


# --------------------------------------------------------------------------------------
# in the workers

_characters: dict[str, Any] = {}


def _init_worker(slots: Any, threads: int) -> None:
    """Pin this worker to its cores and size the libraries' thread pools to them."""
    try:
        cores = slots.get_nowait()
    except Exception:  # a replacement worker: no slot left, keep the process's cores
        cores = None
    if cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, cores)
    try:
        import cv2

        cv2.setNumThreads(int(threads))
    except ImportError:  # pragma: no cover - opencv is a dependency
        pass


def _prepare(spec: PictureSpec, folder: str) -> dict[str, Any]:
    from charanim.batch.work import prepare_picture
    from charanim.character import save_character

    def work() -> str:
        character = prepare_picture(spec)
        save_character(character, folder, overwrite=True)
        _characters[folder] = character
        return folder

    _, record = run_recorded(work)
    return record


def _animate(folder: str, job: Job, out: str) -> dict[str, Any]:
    from charanim.character import load_character

    character = _characters.get(folder)
    if character is None:
        try:
            character = load_character(folder)
        except Exception as exc:
            from charanim.batch.work import failure

            return {"state": "failed", "seconds": 0.0, "error": failure(exc), "warnings": []}
        if len(_characters) >= 4:  # a worker keeps the characters it is likely to reuse
            _characters.pop(next(iter(_characters)))
        _characters[folder] = character
    return animate_job(character, job, out)


# --------------------------------------------------------------------------------------
# in the driver


def run_local(
    plan: Plan,
    out: Path,
    report: Report,
    *,
    workers: int | None = None,
    threads: int | None = None,
) -> None:
    """Run the plan's jobs on a local process pool, calling ``report(output, record)`` in
    this thread as each finishes (see :func:`charanim.batch.work.animate_job`)."""
    from charanim.character import is_character_folder

    cores = _cores()
    n_workers, n_threads = pool_shape(len(cores), len(plan.todo), workers=workers, threads=threads)
    cache = out / BATCH_DIR / "characters"
    cache.mkdir(parents=True, exist_ok=True)

    pending: dict[str, tuple[Job, str]] = {o: (j, p) for o, (j, p, _) in plan.todo.items()}
    folders: dict[str, str] = {}  # picture key -> its character folder, once ready
    attempts: dict[str, int] = dict.fromkeys(pending, 0)
    for key, spec in plan.pictures.items():
        if spec.saved and spec.error is None:
            folders[key] = spec.picture
        elif spec.error is None and is_character_folder(cache / key):
            folders[key] = os.fspath(cache / key)

    def fail_picture(key: str, error: str) -> None:
        for output, (_job, pkey) in list(pending.items()):
            if pkey == key:
                del pending[output]
                report(output, {"state": "failed", "seconds": 0.0, "error": error})

    for key, spec in plan.pictures.items():
        if spec.error is not None:
            fail_picture(key, f"preparing {spec.picture}: {spec.error}")

    while pending:
        broken = _run_pool(
            plan, out, report, pending, folders, attempts, fail_picture, cores, n_workers, n_threads
        )
        if not broken:
            break
        for key, spec in plan.pictures.items():
            if key not in folders and attempts.get(f"prep:{key}", 0) >= MAX_ATTEMPTS:
                fail_picture(key, f"preparing {spec.picture}: its worker process died")
        for output in [o for o, n in attempts.items() if o in pending and n >= MAX_ATTEMPTS]:
            del pending[output]
            report(
                output,
                {
                    "state": "failed",
                    "seconds": 0.0,
                    "error": f"its worker process died {MAX_ATTEMPTS} times",
                },
            )


def _run_pool(
    plan: Plan,
    out: Path,
    report: Report,
    pending: dict[str, tuple[Job, str]],
    folders: dict[str, str],
    attempts: dict[str, int],
    fail_picture: Callable[[str, str], None],
    cores: list[int],
    n_workers: int,
    n_threads: int,
) -> bool:
    """One pool's life; True when a worker died and the pool broke (jobs are left)."""
    context = multiprocessing.get_context("spawn")
    slots = context.Queue()
    if len(cores) >= n_workers * n_threads:
        for w in range(n_workers):
            slots.put(cores[w * n_threads : (w + 1) * n_threads])
    cache = out / BATCH_DIR / "characters"
    futures: dict[Future[dict[str, Any]], tuple[str, str]] = {}  # -> ("prep"|"job", name)
    submitted: set[str] = set()
    broken = False
    with ProcessPoolExecutor(
        n_workers, mp_context=context, initializer=_init_worker, initargs=(slots, n_threads)
    ) as pool:

        def submit_jobs(key: str) -> None:
            for output, (job, pkey) in pending.items():
                if pkey == key and output not in submitted:
                    submitted.add(output)
                    attempts[output] += 1
                    fut = pool.submit(_animate, folders[key], job, os.fspath(out))
                    futures[fut] = ("job", output)

        try:
            needed = {pkey for _, pkey in pending.values()}
            for key in sorted(needed, key=list(plan.pictures).index):
                if key in folders:
                    continue
                attempts[f"prep:{key}"] = attempts.get(f"prep:{key}", 0) + 1
                fut = pool.submit(_prepare, plan.pictures[key], os.fspath(cache / key))
                futures[fut] = ("prep", key)
            for key in needed:
                if key in folders:
                    submit_jobs(key)
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for fut in done:
                    kind, name = futures.pop(fut)
                    try:
                        record = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    if kind == "prep":
                        spec = plan.pictures[name]
                        if record["state"] == "done":
                            folders[name] = os.fspath(cache / name)
                            submit_jobs(name)
                        else:
                            fail_picture(name, f"preparing {spec.picture}: {record['error']}")
                    else:
                        pending.pop(name, None)
                        report(name, record)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return broken
