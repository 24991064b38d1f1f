"""Accuracy and speed of the drawing path of detection (``detect_drawing``).

The drawings: the bundled AnimatedDrawings characters ``ad_char1``, ``ad_char2``, ``ad_char4`` and
``tests/detect/data/ad_char3`` (AnimatedDrawings' char3, MIT), each against its hand-corrected
joints (``tests/detect/truth``) and AnimatedDrawings' ``mask.png``. Per drawing: PCK@0.1 and
PCK@0.2 of the torso length (mid-shoulders to mid-hips of the truth), the median error in torso
lengths, left/right swaps (a pair of limb joints nearer the other side's truth than its own),
the mask's IoU and the milliseconds of one call (median of ``--runs``, wall clock and CPU).
Then PCK@0.2 per joint over all drawings, and the time on ``ad_char1`` upscaled to 1 megapixel.

Run as ``python benches/bench_detect_drawing.py [--runs N] [--overlays DIR]``; with
``--overlays`` each drawing's detected joints (and the truth as green rings) are drawn into
``DIR/<name>.png``. :func:`main` returns the rows of the first table.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from charanim.detect.drawing import detect_drawing
from charanim.joints import Joints2D
from charanim.joints.draw import draw_joints
from charanim.skeleton import INDEX, JOINTS

ROOT = Path(__file__).resolve().parents[1]
CHARACTERS = ROOT / "python" / "charanim" / "data" / "characters"
TESTS = ROOT / "tests" / "detect"
DRAWINGS = {
    "ad_char1": CHARACTERS / "ad_char1",
    "ad_char2": CHARACTERS / "ad_char2",
    "ad_char4": CHARACTERS / "ad_char4",
    "ad_char3": TESTS / "data" / "ad_char3",
}
PAIRS = ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")


def _timed(rgb: np.ndarray, runs: int) -> tuple[object, float, float]:
    walls, cpus = [], []
    result = None
    for _ in range(runs):
        w0, c0 = time.perf_counter(), time.process_time()
        result = detect_drawing(rgb)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return result, 1e3 * statistics.median(walls), 1e3 * statistics.median(cpus)


def _swaps(got: np.ndarray, truth: np.ndarray) -> int:
    n = 0
    for part in PAIRS:
        lt, rt = INDEX[f"l_{part}"], INDEX[f"r_{part}"]
        own = np.linalg.norm(got[lt] - truth[lt]) + np.linalg.norm(got[rt] - truth[rt])
        other = np.linalg.norm(got[lt] - truth[rt]) + np.linalg.norm(got[rt] - truth[lt])
        n += int(other < own)
    return n


def main(argv: Sequence[str] | None = None) -> list[dict[str, object]]:
    """Run the benchmark; print the tables and return the per-drawing rows."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--overlays", type=Path, default=None)
    args = ap.parse_args(argv)

    rows: list[dict[str, object]] = []
    all_err = []
    for name, folder in DRAWINGS.items():
        rgb = np.array(Image.open(folder / "texture.png").convert("RGB"))
        hand = np.array(Image.open(folder / "mask.png")) > 0
        doc = json.loads((TESTS / "truth" / f"{name}.joints.json").read_text())
        truth = np.array([doc["joints"][n] for n in JOINTS], dtype=np.float64)
        result, wall, cpu = _timed(rgb, args.runs)
        got = np.array([result.joints[n] for n in JOINTS])
        shoulders = 0.5 * (truth[INDEX["l_shoulder"]] + truth[INDEX["r_shoulder"]])
        hips = 0.5 * (truth[INDEX["l_hip"]] + truth[INDEX["r_hip"]])
        err = np.linalg.norm(got - truth, axis=1) / np.linalg.norm(shoulders - hips)
        all_err.append(err)
        ours = result.mask > 0.5
        rows.append(
            {
                "drawing": f"{name} {rgb.shape[1]}x{rgb.shape[0]}",
                "pck01": float(np.mean(err < 0.1)),
                "pck02": float(np.mean(err < 0.2)),
                "median": float(np.median(err)),
                "swaps": _swaps(got, truth),
                "iou": float((ours & hand).sum() / (ours | hand).sum()),
                "score": result.score,
                "wall_ms": wall,
                "cpu_ms": cpu,
            }
        )
        if args.overlays is not None:
            args.overlays.mkdir(parents=True, exist_ok=True)
            vis = rgb.copy()
            vis[~ours] = (vis[~ours] * 0.55).astype(np.uint8)
            out = draw_joints(vis, Joints2D(rgb.shape[1], rgb.shape[0], result.joints))
            for x, y in truth:
                cv2.circle(out, (round(x), round(y)), 5, (0, 200, 0), 1, cv2.LINE_AA)
            Image.fromarray(out).save(args.overlays / f"{name}.png")

    print(
        f"{'drawing':<20} {'PCK@0.1':>7} {'PCK@0.2':>7} {'median':>7} {'swaps':>5} "
        f"{'IoU':>6} {'score':>5} {'wall ms':>8} {'cpu ms':>7}"
    )
    for r in rows:
        print(
            f"{r['drawing']:<20} {r['pck01']:7.2f} {r['pck02']:7.2f} {r['median']:7.3f} "
            f"{r['swaps']:5d} {r['iou']:6.3f} {r['score']:5.2f} {r['wall_ms']:8.0f} "
            f"{r['cpu_ms']:7.0f}"
        )
    e = np.stack(all_err)
    print(
        f"{'all':<20} {np.mean(e < 0.1):7.2f} {np.mean(e < 0.2):7.2f} {np.median(e):7.3f} "
        f"{sum(int(r['swaps']) for r in rows):5d}"
    )
    print()
    print("PCK@0.2 per joint over the drawings:")
    per = np.mean(e < 0.2, axis=0)
    print("  " + "  ".join(f"{n} {p:.2f}" for n, p in zip(JOINTS, per, strict=True)))

    rgb = np.array(Image.open(DRAWINGS["ad_char1"] / "texture.png").convert("RGB"))
    k = (1e6 / (rgb.shape[0] * rgb.shape[1])) ** 0.5
    big = cv2.resize(rgb, (round(rgb.shape[1] * k), round(rgb.shape[0] * k)), cv2.INTER_CUBIC)
    _, wall, cpu = _timed(big, args.runs)
    print()
    print(
        f"ad_char1 upscaled to {big.shape[1]}x{big.shape[0]} (1.0 MP): {wall:.0f} ms wall, "
        f"{cpu:.0f} ms CPU (median of {args.runs})"
    )
    return rows


if __name__ == "__main__":
    main()
