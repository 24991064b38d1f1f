"""Benchmark of preparing a character (paper §5-§6) against loading a saved one.

The picture is the bundled skier photo (640x425, ``photo_skier_coco785``) upscaled by
1.92 to 1229x816 (~1.0 megapixel, bicubic), its joints scaled with it; there is no mask, so
the silhouette comes from GrabCut. ``--picture street`` uses the street photo at its own
size instead (1116x600, 0.67 MP). Each preparation step (:data:`charanim.prepare.STEPS`)
is timed, then the character is saved and :func:`charanim.character.load_character`, the
only thing re-animating needs, is timed for comparison.

Run as ``python benches/bench_prepare.py [--picture skier|street] [--runs N]``;
:func:`main` returns the rows of the table for a driver. Wall-clock and CPU times are both
printed: on a shared machine the wall clock also counts time the process waited for a core.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from charanim import data
from charanim.character import load_character, save_character
from charanim.image import read_image
from charanim.joints import Joints2D, read_joints
from charanim.motion import load_motion
from charanim.prepare import STEPS, prepare_character

CLIP = "walk_cmu131_01"
SCALE = 1.92


def picture(which: str) -> tuple[np.ndarray, Joints2D, str]:
    """The benchmark picture as ``(rgba (H, W, 4) uint8, joints, description)``."""
    if which == "street":
        name = "photo_street_man_usgov"
        img = read_image(data.character_picture(name))
        joints = read_joints(data.character_joints(name))
        return img, joints, f"street photo {img.shape[1]}x{img.shape[0]}"
    name = "photo_skier_coco785"
    img = read_image(data.character_picture(name))
    joints = read_joints(data.character_joints(name))
    h, w = img.shape[:2]
    W, H = round(w * SCALE), round(h * SCALE)
    big = cv2.resize(img, (W, H), interpolation=cv2.INTER_CUBIC)
    sx, sy = W / w, H / h
    # Pixel centres sit at integers: pixel i spans [i - 0.5, i + 0.5].
    scaled = {
        k: ((x + 0.5) * sx - 0.5, (y + 0.5) * sy - 0.5) for k, (x, y) in joints.joints.items()
    }
    return big, Joints2D(W, H, scaled, joints.inactive), f"skier photo upscaled to {W}x{H}"


def main(argv: Sequence[str] | None = None) -> list[dict[str, object]]:
    """Run the benchmark; print the table and return its rows (seconds)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--picture", choices=["skier", "street"], default="skier")
    ap.add_argument("--runs", type=int, default=1, help="preparations to time (median)")
    ap.add_argument("--load-runs", type=int, default=5, help="loads to time (median)")
    args = ap.parse_args(argv)

    img, joints, what = picture(args.picture)
    motion = load_motion(data.motion_path(CLIP))
    mp = img.shape[0] * img.shape[1] / 1e6
    timings: dict[str, list[float]] = {}
    wall, cpu = [], []
    character = None
    for _ in range(args.runs):
        t0, c0 = time.perf_counter(), time.process_time()
        character = prepare_character(img, joints, motion, progress=False)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        for step, t in character.timings.items():
            timings.setdefault(step, []).append(t)
    assert character is not None

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "character"
        t0 = time.perf_counter()
        save_character(character, folder)
        save_s = time.perf_counter() - t0
        loads, load_cpu = [], []
        for _ in range(args.load_runs):
            t0, c0 = time.perf_counter(), time.process_time()
            load_character(folder)
            loads.append(time.perf_counter() - t0)
            load_cpu.append(time.process_time() - c0)

    rows: list[dict[str, object]] = [
        {"step": s, "wall_s": statistics.median(timings[s])} for s in STEPS if s in timings
    ]
    rows.append(
        {
            "step": "prepare (total)",
            "wall_s": statistics.median(wall),
            "cpu_s": statistics.median(cpu),
        }
    )
    rows.append({"step": "save_character", "wall_s": save_s})
    rows.append(
        {
            "step": "load_character",
            "wall_s": statistics.median(loads),
            "cpu_s": statistics.median(load_cpu),
        }
    )
    print(
        f"prepare: {what} ({mp:.2f} MP), clip {CLIP} ({motion.n_frames} frames), "
        f"template {character.template}, {character.n_layers} layer(s), "
        f"{len(character.rest_vertices)} vertices; median of {args.runs} run(s), "
        f"load median of {args.load_runs}"
    )
    print(f"{'step':<18} {'wall s':>9} {'cpu s':>9}")
    for r in rows:
        cpu_text = f"{r['cpu_s']:9.3f}" if "cpu_s" in r else f"{'':>9}"
        print(f"{r['step']:<18} {r['wall_s']:9.3f} {cpu_text}")
    total = statistics.median(wall)
    print(
        f"loading is {total / statistics.median(loads):.0f}x faster than preparing "
        f"({statistics.median(loads) * 1e3:.0f} ms vs {total:.1f} s)"
    )
    return rows


if __name__ == "__main__":
    main()
