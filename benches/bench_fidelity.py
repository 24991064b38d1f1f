"""The fidelity benchmark's full grid: every clip of ``../shared/data/motions`` from the
front, 45°, the side and the back, plus pitch, field-of-view and joint-noise variations on two
clips, each put through ``charanim fit``, ``prepare`` and ``animate --deformer asap|arap``
and compared frame by frame with the exact silhouettes (:mod:`charanim.fidelity`).

Usage::

    python benches/bench_fidelity.py [--out target/fidelity] [--docs] [--clips A B ...]
        [--from-json RESULTS.json] [--keep] [--root] [--main] [--parts] [--yaws 0 45 ...]
        [--limb-layers auto|none|all] [--feet on|off ...] [--facing]

Prints the summary table; ``--docs`` also rewrites the generated table of
``docs/fidelity.md`` and the figures ``docs/images/fidelity_*``. ``--from-json`` rebuilds the
report from an earlier run's results without running the pipeline. ``--root`` and ``--main``
run a subset (root-motion cases only, no variations). About 3 s a case on 2 cores.

``--parts`` runs the part-label subset instead (with ``--keep --docs`` it also draws
``docs/images/fidelity_parts_*_front.png``) (:func:`charanim.fidelity.runner.part_cases`:
the arm-raising clips from the front, the picture's arms hanging against the trunk, the
layered front template and the paper's one layer) and prints the part accuracy next to the
IoU (:func:`charanim.fidelity.report.parts_table`); results go to ``parts.json``. About 15 s
a case (6 cases).

``--yaws`` keeps the grid's cases seen from those yaws only (e.g. ``--yaws 0``: the front
views, the posed arms included); ``--limb-layers`` prepares every case with that
``prepare --limb-layers`` (``none``: the paper's one-layer front template). ``--feet on off``
runs every case with ``animate --feet`` and with ``--no-feet`` (labels ending in ``feet`` /
``no-feet``). ``--facing`` runs every case with ``animate --keep-heading`` against the clip
with its heading removed the same way (the facing default's truth; labels ending in
``facing``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def parts_strips(results, cases: Path) -> list[str]:
    """Write ``docs/images/fidelity_parts_<clip>_front.png`` for every clip of the
    part-label results run with ``--keep`` (:func:`charanim.fidelity.report.parts_strip`)."""
    import cv2

    from charanim.fidelity.report import parts_strip
    from charanim.fidelity.runner import load_clip
    from charanim.fidelity.scene import make_scene

    written = []
    for r in results:
        c = r.case
        single = cases / (c.label.replace(" ", "_") + "_layers=none")
        if c.limb_layers != "auto" or r.error or not single.is_dir():
            continue
        m = load_clip(c.clip)
        scene = make_scene(m, c.frames(m), c.view, picture_pose=c.picture_pose)
        sheet = parts_strip(cases / c.label.replace(" ", "_"), single, scene)
        path = ROOT / "docs" / "images" / f"fidelity_parts_{c.clip.split('_')[0]}_front.png"
        cv2.imwrite(str(path), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
        written.append(str(path.relative_to(ROOT)))
    return written


def main(argv: list[str] | None = None) -> None:
    from charanim.fidelity.report import load_results, parts_table, write_docs, write_results
    from charanim.fidelity.report import summary_table as summary
    from charanim.fidelity.runner import GRID_CLIPS, grid, part_cases, run_grid
    from charanim.fidelity.scene import View

    parser = argparse.ArgumentParser(prog="bench_fidelity", description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(ROOT / "target" / "fidelity"), help="results folder")
    parser.add_argument("--docs", action="store_true", help="rewrite docs/fidelity.md's table")
    parser.add_argument("--clips", nargs="+", default=list(GRID_CLIPS), help="clips of the grid")
    parser.add_argument("--from-json", help="report an earlier run's results.json")
    parser.add_argument("--keep", action="store_true", help="keep every case's files in --out")
    parser.add_argument("--backend", default="auto", choices=["auto", "gpu", "cpu"])
    parser.add_argument("--root", action="store_true", help="only the root-motion cases")
    parser.add_argument(
        "--main", action="store_true", help="no pitch, field-of-view or noise variations"
    )
    parser.add_argument("--parts", action="store_true", help="run the part-label subset")
    parser.add_argument("--yaws", nargs="+", type=float, help="only the cases of these yaws")
    parser.add_argument("--limb-layers", choices=["auto", "none", "all"], help="for every case")
    parser.add_argument(
        "--feet", nargs="+", choices=["on", "off"], help="run every case with these --feet"
    )
    parser.add_argument(
        "--facing", action="store_true", help="--keep-heading, against the clip facing one way"
    )
    args = parser.parse_args([] if argv is None else argv)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = "parts.json" if args.parts else "results.json"
    if args.from_json:
        out, name = Path(args.from_json).parent, Path(args.from_json).name
    if args.from_json:
        results = load_results(args.from_json)
    else:
        cases = part_cases() if args.parts else grid(args.clips)
        if args.root:
            cases = [c for c in cases if not c.in_place]
        if args.yaws is not None:
            cases = [c for c in cases if c.view.yaw_deg in args.yaws]
        if args.main:
            default = View()
            cases = [
                c
                for c in cases
                if c.noise == 0
                and (c.view.pitch_deg, c.view.fov_deg) == (default.pitch_deg, default.fov_deg)
            ]
        if args.limb_layers is not None:
            cases = [replace(c, limb_layers=args.limb_layers) for c in cases]
        if args.facing:
            cases = [replace(c, keep_heading=True) for c in cases]
        if args.feet is not None:
            cases = [replace(c, feet=f == "on") for c in cases for f in args.feet]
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
        if args.docs and args.keep:
            print("written: " + ", ".join(parts_strips(results, out / "cases")))
        print(json.dumps({"results": str(out / name)}))
        return
    print(summary(results))
    if args.docs:
        written = write_docs(results, ROOT / "docs")
        print("written: " + ", ".join(str(p.relative_to(ROOT)) for p in written))
    print(json.dumps({"results": str(out / name)}))


if __name__ == "__main__":
    main(sys.argv[1:])
