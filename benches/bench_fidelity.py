"""The fidelity benchmark's full grid: every clip of ``../shared/data/motions`` from the
front, 45°, the side and the back, plus pitch, field-of-view and joint-noise variations on two
clips, each put through ``charanim fit``, ``prepare`` and ``animate --deformer asap|arap``
and compared frame by frame with the exact silhouettes (:mod:`charanim.fidelity`).

Usage::

    python benches/bench_fidelity.py [--out target/fidelity] [--docs] [--clips A B ...]
        [--from-json RESULTS.json] [--keep] [--root] [--yaws 0 45 ...] [--main]

Prints the summary table; ``--docs`` also rewrites the generated table of
``docs/fidelity.md`` and the figures ``docs/images/fidelity_*``. ``--from-json`` rebuilds the
report from an earlier run's results without running the pipeline. ``--root``, ``--yaws``
and ``--main`` run a subset (root-motion cases only, some yaws, no variations). About 3 s a
case on 2 cores (68 cases).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> None:
    from charanim.fidelity.report import load_results, write_docs, write_results
    from charanim.fidelity.report import summary_table as summary
    from charanim.fidelity.runner import GRID_CLIPS, grid, run_grid
    from charanim.fidelity.scene import View

    parser = argparse.ArgumentParser(prog="bench_fidelity", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(ROOT / "target" / "fidelity"), help="results folder")
    parser.add_argument("--docs", action="store_true", help="rewrite docs/fidelity.md's table")
    parser.add_argument("--clips", nargs="+", default=list(GRID_CLIPS), help="clips of the grid")
    parser.add_argument("--from-json", help="report an earlier run's results.json")
    parser.add_argument("--keep", action="store_true", help="keep every case's files in --out")
    parser.add_argument("--backend", default="auto", choices=["auto", "gpu", "cpu"])
    parser.add_argument("--root", action="store_true", help="only the root-motion cases")
    parser.add_argument("--yaws", nargs="+", type=float, help="only these yaws (degrees)")
    parser.add_argument(
        "--main", action="store_true", help="no pitch, field-of-view or noise variations"
    )
    args = parser.parse_args([] if argv is None else argv)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.from_json:
        results = load_results(args.from_json)
    else:
        cases = grid(args.clips)
        if args.root:
            cases = [c for c in cases if not c.in_place]
        if args.yaws:
            cases = [c for c in cases if c.view.yaw_deg in args.yaws]
        if args.main:
            default = View()
            cases = [
                c
                for c in cases
                if c.noise == 0
                and (c.view.pitch_deg, c.view.fov_deg) == (default.pitch_deg, default.fov_deg)
            ]
        done: list = []

        def save(result) -> None:
            done.append(result)
            write_results(out / "results.json", done)

        start = time.perf_counter()
        results = run_grid(
            cases,
            progress=sys.stderr.isatty(),
            keep=out / "cases" if args.keep else None,
            on_result=save,
            backend=args.backend,
        )
        took = time.perf_counter() - start
        print(f"{len(results)} cases in {took:.0f} s ({took / max(len(results), 1):.1f} s a case)")
    print(summary(results))
    if args.docs:
        written = write_docs(results, ROOT / "docs")
        print("written: " + ", ".join(str(p.relative_to(ROOT)) for p in written))
    print(json.dumps({"results": str(out / "results.json")}))


if __name__ == "__main__":
    main(sys.argv[1:])
