"""Benchmark of ``charanim prepare`` from a cold process against the code before its speed-up.

The product path: ``charanim prepare ad_char1 --motion zombie_walk_fair -o DIR`` (the bundled
child's drawing with its mask, the 779-frame zombie walk), each run a fresh Python process,
so imports count as they do for a user. The earlier code is this checkout's ``python/``
tree copied, with the files of the speed-up (:data:`SPEEDUP_FILES`) as they were at
``--baseline`` (the last commit before it), so the figure isolates those files from
everything else that changed since, the compiled ``_core`` included; ``--worktree`` instead
compares with a whole ``git worktree`` of ``--baseline`` (given this checkout's ``_core``).
The two are run in turn, ``--runs`` times each, and the medians are reported with their
ratio. The characters both write are compared too: the same PNGs and mesh, to the byte,
and the same manifest but for its timings (``preparation.seconds``).

Run as ``python benches/bench_prepare_cli.py [--runs N] [--baseline REV] [--worktree]
[--picture NAME] [--motion CLIP]``; :func:`main` returns the rows of the table for a driver.
Wall-clock and CPU (user + system of the child process) are both printed: on a shared
machine the wall clock also counts time the process waited for a core.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The last commit before the preparation speed-up (snake, outline geometry, matting).
BASELINE = "6486242"
#: The files the speed-up changed, relative to the repository's root.
SPEEDUP_FILES = (
    "python/charanim/shapes/snap.py",
    "python/charanim/shapes/fit.py",
    "python/charanim/matting.py",
    "python/charanim/completion.py",
    "python/charanim/textures.py",
    "python/charanim/camera/lm.py",
    "python/charanim/prepare.py",
)


def _worktree(rev: str, where: Path) -> Path:
    """A detached worktree of ``rev`` at ``where`` with this checkout's compiled core."""
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", "--force", str(where), rev],
        check=True,
        capture_output=True,
    )
    for core in (ROOT / "python" / "charanim").glob("_core*.so"):
        os.symlink(core, where / "python" / "charanim" / core.name)
    return where / "python"


def _reverted(rev: str, where: Path) -> Path:
    """This checkout's ``python/`` tree at ``where``, the speed-up's files as of ``rev``."""
    shutil.copytree(ROOT / "python", where / "python", symlinks=True)
    for name in SPEEDUP_FILES:
        old = subprocess.run(
            ["git", "-C", str(ROOT), "show", f"{rev}:{name}"], check=True, capture_output=True
        ).stdout
        (where / name).write_bytes(old)
    return where / "python"


def _run(python_path: Path, picture: str, motion: str, out: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one cold ``charanim prepare`` (the output folder replaced)."""
    shutil.rmtree(out, ignore_errors=True)
    env = {**os.environ, "PYTHONPATH": str(python_path)}
    cmd = [sys.executable, "-m", "charanim.cli", "prepare", picture, "--motion", motion]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([*cmd, "-o", str(out)], check=True, env=env, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def same_character(a: Path, b: Path) -> list[str]:
    """What differs between two saved characters (timings apart); empty when nothing."""
    diffs = []
    names = sorted({p.name for p in a.iterdir()} | {p.name for p in b.iterdir()})
    for name in names:
        fa, fb = a / name, b / name
        if not (fa.exists() and fb.exists()):
            diffs.append(f"{name}: only in one")
        elif name == "manifest.json":
            ma, mb = json.loads(fa.read_text()), json.loads(fb.read_text())
            for m in (ma, mb):
                m.get("preparation", {}).pop("seconds", None)
            if ma != mb:
                diffs.append(name)
        elif fa.read_bytes() != fb.read_bytes():
            diffs.append(name)
    return diffs


def main(argv: Sequence[str] = ()) -> list[dict[str, object]]:
    """Run the benchmark, print a table and return its rows (``argv``: command-line options;
    a driver calling ``main()`` gets the defaults)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="cold runs of each (median)")
    ap.add_argument("--baseline", default=BASELINE, help="the revision to compare with")
    ap.add_argument(
        "--worktree", action="store_true", help="compare with the whole baseline revision"
    )
    ap.add_argument("--picture", default="ad_char1", help="a bundled character or a picture")
    ap.add_argument("--motion", default="zombie_walk_fair", help="a bundled clip or a BVH file")
    args = ap.parse_args(list(argv))

    with tempfile.TemporaryDirectory(prefix="bench_prepare_") as tmp:
        base = Path(tmp) / "baseline"
        try:
            make = _worktree if args.worktree else _reverted
            paths = {"baseline": make(args.baseline, base), "current": ROOT / "python"}
            outs = {k: Path(tmp) / f"out_{k}" for k in paths}
            times: dict[str, list[tuple[float, float]]] = {k: [] for k in paths}
            for _ in range(args.runs):
                for k, path in paths.items():
                    times[k].append(_run(path, args.picture, args.motion, outs[k]))
            diffs = same_character(outs["baseline"], outs["current"])
        finally:
            if args.worktree:
                subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                    capture_output=True,
                )

    rows: list[dict[str, object]] = []
    for k, ts in times.items():
        rows.append(
            {
                "code": k,
                "wall_s": statistics.median(t[0] for t in ts),
                "cpu_s": statistics.median(t[1] for t in ts),
            }
        )
    what = "revision" if args.worktree else "speed-up's files at"
    print(
        f"charanim prepare {args.picture} --motion {args.motion}: cold process, median of "
        f"{args.runs} run(s) each, baseline = the {what} {args.baseline}"
    )
    print(f"{'code':<10} {'wall s':>8} {'cpu s':>8}")
    for r in rows:
        print(f"{r['code']:<10} {r['wall_s']:8.3f} {r['cpu_s']:8.3f}")
    b, c = rows
    print(
        f"current / baseline: wall {c['wall_s'] / b['wall_s']:.2f}x, "
        f"cpu {c['cpu_s'] / b['cpu_s']:.2f}x"
    )
    print("outputs: " + ("identical" if not diffs else "DIFFER in " + ", ".join(diffs)))
    rows.append({"code": "outputs identical", "value": not diffs})
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
