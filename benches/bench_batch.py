"""Benchmark of ``charanim batch``: jobs per minute for the bundled characters x clips,
sequential ``charanim animate`` calls vs the local engine vs Ray, in one run.

Every job animates one bundled character with one bundled clip, at most ``--seconds`` of
it (10 by default; a clip shorter than that is taken whole, so the table also gives the
seconds of video made), 480 pixels high at the picture's aspect, as an MP4 (x264's
default preset). The three ways, each into a fresh folder:

* ``sequential``: one ``python -m charanim animate PICTURE --motion CLIP ...`` process per
  job, one after the other: what a user's shell loop does today (each call imports
  charanim and prepares the picture again);
* ``local``: ``charanim.batch(jobs, out)`` on the local process pool (its default shape,
  or each ``--shapes WORKERSxTHREADS``), preparation included;
* ``ray``: ``charanim.batch(jobs, out, engine="ray")`` on a local ``ray.init()``; the
  start of Ray is timed apart (a cluster is started once for many batches).

Run as ``nice python benches/bench_batch.py [--characters a,b] [--clips a,b] [--seconds S]
[--height H] [--modes sequential,local,ray] [--shapes 1x2,2x1]``. Wall-clock and CPU
(user + system of this process and all its descendants, Ray's daemons and workers
included) are printed; on a shared machine the
wall clock also counts time spent waiting for a core. :func:`main` returns the rows.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def _live_children_cpu() -> float:
    """CPU seconds of this process's live descendants (Ray's daemons and workers, which are
    not reaped by us and so not in ``RUSAGE_CHILDREN``), with their own reaped children."""
    tick = os.sysconf("SC_CLK_TCK")
    parent, cpu = {}, {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        pid = int(entry.name)
        parent[pid] = int(fields[1])
        cpu[pid] = sum(int(v) for v in fields[11:15]) / tick  # utime stime cutime cstime
    me, total = os.getpid(), 0.0
    for pid in cpu:
        p = parent.get(pid)
        while p not in (None, 0, 1, me):
            p = parent.get(p)
        if p == me and pid != me:
            total += cpu[pid]
    return total


def _cpu() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    live = _live_children_cpu() if Path("/proc/self/stat").exists() else 0.0
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime + live


def jobs_for(
    characters: Sequence[str],
    clips: Sequence[str],
    seconds: float,
    height: int,
    in_place: bool = False,
):
    """The benchmark's jobs as records, and the seconds of video they make."""
    from charanim import data
    from charanim.image import image_size
    from charanim.inputs import motion_path
    from charanim.motion import load_motion

    records, video = [], 0.0
    for char in characters:
        w, h = image_size(data.character_picture(char))
        width = 2 * round(w * height / h / 2)  # even, for yuv420p
        for clip in clips:
            m = load_motion(motion_path(clip))
            n = min(m.n_frames, round(seconds * m.fps))
            video += n / m.fps
            records.append(
                {
                    "picture": char,
                    "motion": clip,
                    "output": f"{char}_{clip}.mp4",
                    "frames": f"0:{n}",
                    "size": f"{width}x{height}",
                    **({"in_place": True} if in_place else {}),
                }
            )
    return records, video


def _sequential(records: list[dict[str, Any]], out: Path) -> list[str]:
    failed = []
    for r in records:
        cmd = [sys.executable, "-m", "charanim", "animate", r["picture"], "--motion"]
        # --no-cache: each call prepares its picture, as a loop over pictures and clips
        # (every pair a new key) does; the batch prepares each picture once.
        cmd += [r["motion"], "--frames", r["frames"], "--size", r["size"], "-q", "--no-cache"]
        cmd += ["--in-place"] if r.get("in_place") else []
        done = subprocess.run([*cmd, "-o", str(out / r["output"])], capture_output=True)
        if done.returncode != 0:
            failed.append(f"{r['output']}: {done.stderr.strip()[-200:]}")
    return failed


def main(argv: Sequence[str] = ()) -> list[dict[str, object]]:
    """Run the benchmark, print a table and return its rows."""
    from charanim import batch, data
    from charanim.batch.local import _cores, pool_shape

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--characters", default=",".join(data.characters()))
    ap.add_argument("--clips", default=",".join(data.motions()))
    ap.add_argument("--seconds", type=float, default=10.0, help="most seconds of each clip")
    ap.add_argument("--height", type=int, default=480, help="output height (pixels)")
    ap.add_argument("--modes", default="sequential,local,ray")
    ap.add_argument(
        "--in-place",
        action="store_true",
        help="every job --in-place (a batch prepares a picture with its first clip, whose "
        "camera a walk of another clip may come too near)",
    )
    ap.add_argument(
        "--shapes", default="", help="local pool shapes WORKERSxTHREADS to time (default: one)"
    )
    args = ap.parse_args(list(argv))
    characters = [c for c in args.characters.split(",") if c]
    clips = [c for c in args.clips.split(",") if c]
    records, video = jobs_for(characters, clips, args.seconds, args.height, args.in_place)
    modes = [m for m in args.modes.split(",") if m]
    default = pool_shape(len(_cores()))
    shapes = [tuple(int(v) for v in s.split("x")) for s in args.shapes.split(",") if s] or [default]
    cores = len(_cores())
    print(
        f"{len(records)} jobs ({len(characters)} characters x {len(clips)} clips, "
        f"{video:.0f} s of video at {args.height}p), {cores} cores, default local pool "
        f"{default[0]} workers x {default[1]} cores"
    )

    rows: list[dict[str, object]] = []
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        runs: list[tuple[str, Any]] = []
        for mode in modes:
            if mode == "local":
                runs += [(f"local {w}x{t}", ("local", w, t)) for w, t in shapes]
            else:
                runs.append((mode, (mode, None, None)))
        for name, (mode, w, t) in runs:
            out = Path(tmp) / name.replace(" ", "_")
            out.mkdir()
            extra = ""
            if mode == "ray":
                import ray

                t0 = time.perf_counter()
                ray.init(include_dashboard=False, log_to_driver=False)
                extra = f"ray.init {time.perf_counter() - t0:.1f} s apart"
            cpu0, t0 = _cpu(), time.perf_counter()
            if mode == "sequential":
                failed = _sequential(records, out)
            else:
                result = batch(records, out, engine=mode, workers=w, threads=t, progress=False)
                failed = result.failed
                import json

                entries = json.loads((out / "batch.json").read_text())["jobs"].values()
                secs = [e["seconds"] for e in entries if e.get("state") == "done"]
                if secs:  # each job's own time in its worker (animation, not preparation)
                    job_s = f"job {sum(secs) / len(secs):.1f} s mean in a worker"
                    extra = f"{extra}; {job_s}" if extra else job_s
            wall, cpu = time.perf_counter() - t0, _cpu() - cpu0
            if mode == "ray":
                ray.shutdown()
            rows.append(
                {
                    "mode": name,
                    "jobs": len(records) - len(failed),
                    "wall_s": wall,
                    "cpu_s": cpu,
                    "jobs_per_min": 60 * (len(records) - len(failed)) / wall,
                    "video_s_per_min": 60 * video / wall,
                    "note": extra,
                }
            )
            if failed:
                print(f"{name}: {len(failed)} failed: {failed[:3]}")
            shutil.rmtree(out, ignore_errors=True)

    base = next((r for r in rows if r["mode"] == "sequential"), rows[0])
    print(
        f"{'mode':<14} {'jobs':>4} {'wall s':>8} {'CPU s':>8} {'jobs/min':>9} "
        f"{'video s/min':>12} {'vs ' + str(base['mode']):>16}"
    )
    for r in rows:
        ratio = float(r["jobs_per_min"]) / float(base["jobs_per_min"])  # type: ignore[arg-type]
        print(
            f"{r['mode']:<14} {r['jobs']:>4} {r['wall_s']:>8.1f} {r['cpu_s']:>8.1f} "
            f"{r['jobs_per_min']:>9.2f} {r['video_s_per_min']:>12.1f} {ratio:>15.2f}x"
            + (f"  ({r['note']})" if r["note"] else "")
        )
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
    os._exit(0)  # Ray's threads may outlive the run
