"""The fidelity benchmark's full grid: every clip of ``../shared/data/motions`` from the
front, 45°, the side and the back, plus pitch, field-of-view and joint-noise variations on two
clips, each put through ``charanim fit``, ``prepare`` and ``animate --deformer asap|arap``
and compared frame by frame with the exact silhouettes (:mod:`charanim.fidelity`).

Usage::

    python benches/bench_fidelity.py [--out target/fidelity] [--docs] [--clips A B ...]
        [--from-json RESULTS.json] [--keep] [--parts] [--yaws 0 45 ...]
        [--limb-layers auto|none|all]

Prints the summary table; ``--docs`` also rewrites the generated table of
``docs/fidelity.md`` and the figures ``docs/images/fidelity_*``. ``--from-json`` rebuilds the
report from an earlier run's results without running the pipeline. About 3 s a case on 2
cores (68 cases).

``--parts`` runs the part-label subset instead (:func:`charanim.fidelity.runner.part_cases`:
the arm-raising clips from the front, the picture's arms hanging against the trunk, the
layered front template and the paper's one layer) and prints the part accuracy next to the
IoU (:func:`charanim.fidelity.report.parts_table`); results go to ``parts.json``. About 15 s
a case (6 cases).

``--yaws`` keeps the grid's cases seen from those yaws only (e.g. ``--yaws 0``: the front
views, the posed arms included); ``--limb-layers`` prepares every case with that
``prepare --limb-layers`` (``none``: the paper's one-layer front template).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> None:
    from charanim.fidelity.report import load_results, parts_table, write_docs, write_results
    from charanim.fidelity.report import summary_table as summary
    from charanim.fidelity.runner import GRID_CLIPS, grid, part_cases, run_grid

    parser = argparse.ArgumentParser(prog="bench_fidelity", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(ROOT / "target" / "fidelity"), help="results folder")
    parser.add_argument("--docs", action="store_true", help="rewrite docs/fidelity.md's table")
    parser.add_argument("--clips", nargs="+", default=list(GRID_CLIPS), help="clips of the grid")
    parser.add_argument("--from-json", help="report an earlier run's results.json")
    parser.add_argument("--keep", action="store_true", help="keep every case's files in --out")
    parser.add_argument("--backend", default="auto", choices=["auto", "gpu", "cpu"])
    parser.add_argument("--parts", action="store_true", help="run the part-label subset")
    parser.add_argument("--yaws", nargs="+", type=float, help="only the cases of these yaws")
    parser.add_argument("--limb-layers", choices=["auto", "none", "all"], help="for every case")
    args = parser.parse_args([] if argv is None else argv)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = "parts.json" if args.parts else "results.json"
    if args.from_json:
        results = load_results(args.from_json)
    else:
        cases = part_cases() if args.parts else grid(args.clips)
        if args.yaws is not None:
            cases = [c for c in cases if c.view.yaw_deg in args.yaws]
        if args.limb_layers is not None:
            cases = [replace(c, limb_layers=args.limb_layers) for c in cases]
        done: list = []

        def save(result) -> None:
            done.append(result)
            write_results(out / name, done)

        start = time.perf_counter()
        results = run_grid(
            cases,
            progress=sys.stderr.isatty(),
            keep=out / "cases" if args.keep else None,
            on_result=save,
            backend=args.backend,
            parts=args.parts,
        )
        took = time.perf_counter() - start
        print(f"{len(results)} cases in {took:.0f} s ({took / max(len(results), 1):.1f} s a case)")
    if args.parts or any(r.parts for r in results):
        print(parts_table(results))
        print(json.dumps({"results": str(out / name)}))
        return
    print(summary(results))
    if args.docs:
        written = write_docs(results, ROOT / "docs")
        print("written: " + ", ".join(str(p.relative_to(ROOT)) for p in written))
    print(json.dumps({"results": str(out / name)}))


if __name__ == "__main__":
    main(sys.argv[1:])
