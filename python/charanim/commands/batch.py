"""``charanim batch``: many pictures x many clips into one folder, resumable.

::

    charanim batch JOBS.csv|.yaml|.json -o OUT/ [--engine local|ray] [--retry-failed]
    charanim batch --pictures DIR|a,b,c --motions m1,m2 [--suffix .mp4] [--size 640x480] -o OUT/
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from charanim.errors import InputError

__all__ = ["add_parser", "run"]

# animate's options that --pictures/--motions may set for every job (the rest go in a file).
_CROSS_OPTIONS = ("fps", "size", "frames", "deformer", "preset", "backend")


def run(args: argparse.Namespace) -> int:
    """Carry out ``charanim batch``; exit status 0 when every job is done, 1 when some
    failed, 130 when interrupted."""
    from charanim.batch import batch
    from charanim.batch.jobs import cross_product

    if args.jobs is not None and (args.pictures or args.motions):
        raise InputError("give a jobs file or --pictures and --motions, not both")
    if args.jobs is None:
        if not (args.pictures and args.motions):
            raise InputError("give a jobs file, or --pictures DIR|a,b and --motions a,b,c")
        pictures: Any = args.pictures
        from pathlib import Path

        if not Path(pictures).is_dir():
            pictures = [p.strip() for p in pictures.split(",") if p.strip()]
        options = {k: getattr(args, k) for k in _CROSS_OPTIONS if getattr(args, k) is not None}
        jobs: Any = cross_product(
            pictures,
            [m.strip() for m in args.motions.split(",")],
            suffix=args.suffix,
            options=options,
        )
    else:
        for k in _CROSS_OPTIONS:
            if getattr(args, k) is not None:
                raise InputError(
                    f"--{k} goes with --pictures/--motions; in a jobs file it is a column"
                )
        jobs = args.jobs
    try:
        result = batch(
            jobs,
            args.output,
            engine=args.engine,
            retry_failed=args.retry_failed,
            workers=args.workers,
            threads=args.threads,
            address=args.address,
            ray_outputs=args.ray_outputs,
            progress=args.progress,
        )
    except KeyboardInterrupt:
        print(
            f"charanim: batch interrupted; the jobs finished are in {args.output}/batch.json, "
            "run the same command again to resume",
            file=sys.stderr,
        )
        return 130
    print(result.summary())
    for output in result.failed:
        print(f"  failed: {output}", file=sys.stderr)
    return 0 if result.ok else 1


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``batch`` with the ``charanim`` command's subparsers."""
    p = sub.add_parser(
        "batch",
        help="animate many pictures with many clips into one folder (resumable; a local "
        "process pool or Ray)",
        description="Run every job of a jobs file (CSV with a header row picture,motion,output "
        "plus any of animate's options as columns; or a YAML/JSON list of the same keys), or "
        "every picture with every clip. Each picture is prepared once; outputs are written "
        "atomically; OUT/batch.json records each job, so running the same command again skips "
        "what is done; OUT/index.html shows a preview of every job and the failures.",
    )
    p.add_argument("jobs", nargs="?", help="the jobs file (.csv, .yaml, .yml, .json)")
    p.add_argument("-o", "--output", required=True, metavar="OUT/", help="the batch folder")
    p.add_argument(
        "--pictures",
        metavar="DIR|a,b",
        help="a folder of pictures and character folders, or a comma list (bundled names too)",
    )
    p.add_argument("--motions", metavar="a,b,c", help="the clips for every picture (comma list)")
    p.add_argument(
        "--suffix",
        default=".mp4",
        help="the outputs' suffix with --pictures/--motions (.mp4, .webm, .gif; '' for PNG "
        "folders); each is PICTURE_MOTION.SUFFIX",
    )
    p.add_argument("--fps", help="with --pictures/--motions: animate's --fps for every job")
    p.add_argument("--size", help="with --pictures/--motions: animate's --size for every job")
    p.add_argument("--frames", help="with --pictures/--motions: animate's --frames")
    p.add_argument("--deformer", help="with --pictures/--motions: animate's --deformer")
    p.add_argument("--preset", help="with --pictures/--motions: animate's --preset")
    p.add_argument("--backend", help="with --pictures/--motions: animate's --backend")
    p.add_argument(
        "--engine",
        choices=["local", "ray"],
        default="local",
        help="local: a process pool on this machine (default); ray: Ray tasks (pip install "
        "'charanim[ray]')",
    )
    p.add_argument(
        "--address", help="with --engine ray: the cluster to join (auto, ray://HEAD:10001)"
    )
    p.add_argument(
        "--ray-outputs",
        choices=["shared", "driver"],
        default="shared",
        help="with --engine ray: shared, the tasks write under OUT/ (a path every node sees; "
        "default); driver, the tasks return the outputs and this process writes them",
    )
    p.add_argument(
        "--workers", type=_positive, help="local engine: processes (default: from the cores)"
    )
    p.add_argument(
        "--threads",
        type=_positive,
        help="cores per job (local: each process is pinned to that many; ray: CPUs per task)",
    )
    p.add_argument(
        "--retry-failed", action="store_true", help="run again the jobs that failed before"
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="a progress bar over the jobs (done, failed, ETA) on stderr (default: when "
        "stderr is a terminal)",
    )
    p.set_defaults(run=run)
    return p
