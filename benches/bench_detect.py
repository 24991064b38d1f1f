"""Benchmark of :func:`charanim.detect`: accuracy against hand joints and masks, and time.

Pictures (every one we have with joints placed or corrected by hand):

* the two bundled photos (``photo_skier_coco785``, ``photo_street_man_usgov``; their bundled
  joints are hand-placed) and the same two mirrored left-right (the truth mirrored with them,
  left and right names exchanged), which checks that no side is taken for the other;
* the four AnimatedDrawings drawings with the hand-corrected joints of
  ``tests/detect/truth/`` (``ad_char3`` from ``tests/detect/data/``);
* scikit-image's ``astronaut`` (public domain), cut by the border at the chest: its visible
  joints, placed by hand, scored in shoulder widths (it has no torso length).

Per picture: the path the chooser took, PCK@0.1 and PCK@0.2 of the torso length (truth's
mid-shoulders to mid-hips), the median error in torso lengths, left/right swaps (pairs of
limb joints nearer each other's truth than their own), mask IoU (``mask >= 0.5``) against the
hand mask where there is one (the skier's COCO polygon from ``/work/shared/data``, the
drawings' ``mask.png``) and milliseconds per picture (median of ``--runs`` after a warm-up).
Then the photo path's ablations on the photos (MediaPipe's single letterboxed detector pass
instead of the added windows; no heatmap refinement), the time of one ~1-megapixel picture
(the skier upscaled to 1229x816; with its detector passes side by side and one after the
other), and with ``--grabcut`` prepare's GrabCut silhouette
against the same hand mask, to compare with the detected mask that now seeds it.

Run as ``python benches/bench_detect.py [--runs N] [--threads T] [--grabcut]``; :func:`main`
returns the rows. ``--cores`` instead times only the 1-MP picture with each way of using the
cores (:func:`thread_variants`).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

import charanim
from charanim import data
from charanim.detect import blazepose, model_files, photo
from charanim.image import read_image, read_mask
from charanim.joints import Joints2D, read_joints
from charanim.skeleton import JOINTS, mirror_name

ROOT = Path(__file__).resolve().parents[1]
TRUTH = ROOT / "tests" / "detect" / "truth"
COCO = Path("/work/shared/data/characters/photo_skier_coco785/test_coco.json")
PAIRS = [(n, mirror_name(n)) for n in JOINTS if n.startswith("l_")]


def coco_mask(width: int, height: int) -> np.ndarray | None:
    """The skier's COCO segmentation polygon, rasterised; None when the file is absent."""
    if not COCO.is_file():
        return None
    doc = json.loads(COCO.read_text())
    ann = next(a for a in doc["annotations"] if a["image_id"] == 785)
    out = np.zeros((height, width), np.uint8)
    for poly in ann["segmentation"]:
        pts = np.round(np.asarray(poly, np.float64).reshape(-1, 2)).astype(np.int32)
        cv2.fillPoly(out, [pts], 1)
    return out.astype(bool)


def cases() -> list[tuple[str, np.ndarray, Joints2D, np.ndarray | None]]:
    """``(name, rgb (H, W, 3) uint8, truth joints, hand mask (H, W) bool or None)``."""
    out = []
    for name in ("photo_skier_coco785", "photo_street_man_usgov"):
        rgb = read_image(data.character_picture(name))[..., :3].copy()
        truth = read_joints(data.character_joints(name))
        h, w = rgb.shape[:2]
        mask = coco_mask(w, h) if "skier" in name else None
        out.append((name, rgb, truth, mask))
        flipped = {mirror_name(n): (w - 1 - x, y) for n, (x, y) in truth.joints.items()}
        out.append(
            (
                f"{name} (mirrored)",
                np.ascontiguousarray(rgb[:, ::-1]),
                Joints2D(w, h, flipped),
                None if mask is None else mask[:, ::-1],
            )
        )
    for name in ("ad_char1", "ad_char2", "ad_char3", "ad_char4"):
        folder = (
            ROOT / "tests" / "detect" / "data" / name
            if name == "ad_char3"
            else data.character_dir(name)
        )
        rgb = read_image(folder / "texture.png")[..., :3].copy()
        truth = read_joints(TRUTH / f"{name}.joints.json")
        h, w = rgb.shape[:2]
        out.append((name, rgb, truth, read_mask(folder / "mask.png", size=(w, h)) > 0))
    return out


def scores(found: Joints2D, truth: Joints2D) -> dict[str, float]:
    """PCK@0.1, PCK@0.2, median error (torso lengths) and left/right swaps."""
    t = truth.joints
    torso = float(
        np.hypot(
            *np.subtract(
                np.add(t["l_shoulder"], t["r_shoulder"]) / 2, np.add(t["l_hip"], t["r_hip"]) / 2
            )
        )
    )
    a, b = found.to_array(JOINTS), truth.to_array(JOINTS)
    err = np.linalg.norm(a - b, axis=1) / torso
    err = np.where(np.isnan(err), np.inf, err)
    f = found.joints

    def d(p: str, q: str) -> float:
        return float(np.hypot(*np.subtract(f[p], t[q]))) if p in f and q in t else np.inf

    swaps = sum(d(lj, rj) + d(rj, lj) < d(lj, lj) + d(rj, rj) for lj, rj in PAIRS)
    return {
        "err": err,
        "pck01": float((err < 0.1).mean()),
        "pck02": float((err < 0.2).mean()),
        "median": float(np.median(err)),
        "swaps": int(swaps),
    }


CPU_MS: list[float] = []  # the CPU time of each _time() call, in the same order


def _time(fn, runs: int) -> float:  # type: ignore[no-untyped-def]
    """Median wall-clock milliseconds of ``fn()``; its median CPU milliseconds (this process,
    all threads) go to :data:`CPU_MS`: on a shared machine the wall clock also counts the
    time spent waiting for a core."""
    fn()  # warm-up: the interpreters are loaded and cached once per process
    ts, cs = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    CPU_MS.append(statistics.median(cs) * 1e3)
    return statistics.median(ts) * 1e3


def _beside_models(rgb: np.ndarray, runs: int) -> float:
    """Median CPU milliseconds of ``charanim.detect(rgb)`` less the time inside the two
    models' ``invoke`` (each call timed): what the code around the models costs. Measured
    on one core (``available_cores`` 1: the passes one after the other, one LiteRT thread),
    so that the process's CPU time inside ``invoke`` is the models' alone."""
    from ai_edge_litert.interpreter import Interpreter

    inside = [0.0]
    invoke = Interpreter.invoke  # every interpreter's
    cores = model_files.available_cores

    def timed(self) -> None:  # type: ignore[no-untyped-def]
        c0 = time.process_time()
        invoke(self)
        inside[0] += time.process_time() - c0

    Interpreter.invoke = timed  # type: ignore[method-assign]
    model_files.available_cores = lambda: 1  # type: ignore[assignment]
    try:
        charanim.detect(rgb)
        out = []
        for _ in range(max(runs, 5)):
            inside[0] = 0.0
            c0 = time.process_time()
            charanim.detect(rgb)
            out.append(time.process_time() - c0 - inside[0])
    finally:
        Interpreter.invoke = invoke  # type: ignore[method-assign]
        model_files.available_cores = cores  # type: ignore[assignment]
    return statistics.median(out) * 1e3


def thread_variants(rgb: np.ndarray, runs: int) -> dict[str, tuple[float, float, float]]:
    """The photo path on ``rgb`` with the ways of using the cores, in turn (A B C D A B ...,
    so that each sees the machine's same moments): ``{variant: (min wall ms, median wall
    ms, median CPU ms)}``. On a shared machine the minimum is the figure for free cores."""
    variants = {
        "one after the other, 1 thread (before)": blazepose.BlazePose(1, workers=1),
        "side by side, 1 thread": blazepose.BlazePose(1, workers=2),
        "as shipped (side by side, alone on all cores)": blazepose.BlazePose(),
        "one after the other, 2 LiteRT threads": blazepose.BlazePose(2, workers=1),
    }
    times: dict[str, tuple[list[float], list[float]]] = {k: ([], []) for k in variants}
    for m in variants.values():
        photo.detect_photo(rgb, model=m)  # warm-up
    for _ in range(runs):
        for name, m in variants.items():
            t0, c0 = time.perf_counter(), time.process_time()
            photo.detect_photo(rgb, model=m)
            times[name][0].append((time.perf_counter() - t0) * 1e3)
            times[name][1].append((time.process_time() - c0) * 1e3)
    return {k: (min(w), statistics.median(w), statistics.median(c)) for k, (w, c) in times.items()}


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def main(argv: Sequence[str] | None = None) -> list[dict[str, object]]:
    """Run the benchmark; print the tables and return the rows."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument(
        "--threads", type=int, default=None, help="LiteRT threads per model (default: BlazePose's)"
    )
    ap.add_argument("--grabcut", action="store_true", help="also time and score GrabCut")
    ap.add_argument(
        "--cores",
        action="store_true",
        help="only time the 1-MP photo with each way of using the cores (thread_variants)",
    )
    args = ap.parse_args(argv)
    if args.cores:
        big = cv2.resize(
            read_image(data.character_picture("photo_skier_coco785"))[..., :3],
            (1229, 816),
            interpolation=cv2.INTER_CUBIC,
        )
        print("1-MP skier (1229x816): wall min / median, CPU median, ms")
        out = []
        for name, (lo, med, cpu) in thread_variants(big, args.runs).items():
            print(f"  {name:48s} {lo:6.1f} / {med:6.1f}  {cpu:6.1f}")
            out.append({"variant": name, "min_ms": lo, "ms": med, "cpu_ms": cpu})
        return out
    model = blazepose.BlazePose(args.threads)
    # detect() builds its own BlazePose; with the interpreters cached per thread count, the
    # same ones are used when the count is the default.
    rows: list[dict[str, object]] = []
    print(f"{'picture':36s} {'path':8s} PCK@0.1 PCK@0.2 median swaps mask-IoU  ms cpu-ms")
    for name, rgb, truth, mask in cases():
        d = charanim.detect(rgb)
        s = scores(d.joints, truth)
        m = None if mask is None else iou(d.mask >= 0.5, mask)
        ms = _time(lambda rgb=rgb: charanim.detect(rgb), args.runs)
        cpu = CPU_MS[-1]
        row = {"picture": name, "path": d.source, **s, "mask_iou": m, "ms": ms, "cpu_ms": cpu}
        rows.append(row)
        ms_text = "-" if m is None else f"{m:.3f}"
        print(
            f"{name:36s} {d.source:8s} {s['pck01']:7.3f} {s['pck02']:7.3f} {s['median']:6.3f} "
            f"{s['swaps']:5d} {ms_text:>8s} {ms:4.0f} {cpu:6.0f}"
        )
    for kind in ("photo", "drawing"):
        sel = [
            r for r in rows if str(r["picture"]).startswith("photo" if kind == "photo" else "ad")
        ]
        print(
            f"{'mean of the ' + kind + 's':36s} {'':8s} "
            f"{np.mean([r['pck01'] for r in sel]):7.3f} {np.mean([r['pck02'] for r in sel]):7.3f} "
            f"{np.median([r['median'] for r in sel]):6.3f} {sum(r['swaps'] for r in sel):5d}"
        )

    # scikit-image's astronaut (public domain), cut by the border at the chest: no torso
    # length, so the visible joints placed by hand are scored in shoulder widths instead.
    from skimage import data as skdata

    astro = skdata.astronaut()
    truth = read_joints(TRUTH / "astronaut.joints.json")
    d = charanim.detect(astro)
    t = truth.joints
    width = t["l_shoulder"][0] - t["r_shoulder"][0]
    err = np.array([np.hypot(*np.subtract(d.joints.joints[n], t[n])) for n in t]) / width
    cut = {"pelvis", "l_knee", "r_knee", "l_ankle", "r_ankle"} <= d.joints.inactive
    ms = _time(lambda: charanim.detect(astro), args.runs)
    print(
        f"{'astronaut (cut at the chest)':36s} {d.source:8s} {(err < 0.1).mean():7.3f} "
        f"{(err < 0.2).mean():7.3f} {np.median(err):6.3f}  (of {len(t)} visible joints, in "
        f"shoulder widths; legs and pelvis inactive: {cut})  {ms:.0f} ms, {CPU_MS[-1]:.0f} cpu-ms"
    )

    print("\nPCK@0.2 per joint:")
    for kind in ("photo", "ad"):
        errs = np.array([r["err"] for r in rows if str(r["picture"]).startswith(kind)])
        label = "photos  " if kind == "photo" else "drawings"
        cells = "  ".join(f"{n} {v:.2f}" for n, v in zip(JOINTS, (errs < 0.2).mean(0), strict=True))
        print(f"  {label} {cells}")

    print("\nphoto path ablations (PCK@0.2 / median error, torso lengths):")
    for name, rgb, truth, _ in cases()[:4]:
        line = f"  {name:36s}"
        for label, kw in (
            ("as shipped", {}),
            ("no windows", {"windows": False}),
            ("no heatmap", {"refine": False}),
        ):
            model.refine = kw.get("refine") is not False
            saved = photo.windows
            if kw.get("windows") is False:
                photo.windows = lambda w, h: [(0, 0, max(w, h))]  # type: ignore[assignment]
            try:
                r = photo.detect_photo(rgb, model=model)
            finally:
                photo.windows = saved  # type: ignore[assignment]
            if r is None:
                line += f"  {label}: nobody"
                continue
            found = Joints2D(rgb.shape[1], rgb.shape[0], r.joints)
            s = scores(found, truth)
            line += f"  {label}: {s['pck02']:.3f} / {s['median']:.3f}"
        print(line)
    model.refine = True

    big = cv2.resize(
        read_image(data.character_picture("photo_skier_coco785"))[..., :3],
        (1229, 816),
        interpolation=cv2.INTER_CUBIC,
    )
    ms = _time(lambda: charanim.detect(big), args.runs)
    one = _time(lambda: model.detect_people(big), args.runs)
    roi = model.detect_people(big)[0].roi
    lm = _time(lambda: model.landmarks(big, roi), args.runs)
    serial = blazepose.BlazePose(args.threads, workers=1)
    ms_serial = _time(lambda: photo.detect_photo(big, model=serial), args.runs)
    cpu, cpu_one, cpu_lm, cpu_serial = CPU_MS[-4:]
    n = len(photo.windows(1229, 816))
    beside = _beside_models(big, args.runs)
    print(
        f"\n1-megapixel picture (skier upscaled to 1229x816), LiteRT threads {args.threads}, "
        f"wall (CPU) ms: detect {ms:.0f} ({cpu:.0f}) with the detector passes side by side "
        f"on {model.workers} core(s), {ms_serial:.0f} ({cpu_serial:.0f}) one after the other; "
        f"one detector pass {one:.0f} ({cpu_one:.0f}), run {n} times, and the landmark pass "
        f"{lm:.0f} ({cpu_lm:.0f}); beside the models (crops, decoding, the mask mapped back) "
        f"{beside:.1f} CPU ms"
    )
    rows.append(
        {"picture": "1MP skier", "ms": ms, "cpu_ms": cpu, "detector_ms": one, "landmark_ms": lm}
    )
    # A square picture needs no windows: one detector pass and the landmark pass.
    square = cv2.resize(astro, (1024, 1024), interpolation=cv2.INTER_CUBIC)
    ms = _time(lambda: charanim.detect(square), args.runs)
    print(
        f"1-megapixel square picture (astronaut upscaled to 1024x1024), wall (CPU) ms: detect "
        f"{ms:.0f} ({CPU_MS[-1]:.0f}), {len(photo.windows(1024, 1024))} detector pass"
    )
    rows.append({"picture": "1MP astronaut", "ms": ms, "cpu_ms": CPU_MS[-1]})

    if args.grabcut:
        from charanim.motion import load_motion
        from charanim.prepare import prepare_character

        name, rgb, truth, mask = cases()[0]
        motion = load_motion(data.motion_path("wave_hello_fair"))
        for label, joints in (
            ("hand joints", truth),
            ("detected joints", charanim.detect(rgb).joints),
        ):
            with tempfile.TemporaryDirectory() as tmp:
                prepare_character(rgb, joints, motion, progress=False, debug_dir=tmp)
                sil = read_mask(Path(tmp) / "silhouette.png", size=(rgb.shape[1], rgb.shape[0]))
            assert mask is not None
            score = iou(sil > 0.5, mask)
            print(f"GrabCut silhouette of prepare ({label}) vs the COCO polygon: IoU {score:.3f}")
    print(f"(models: {', '.join(model_files.SHA256)})")
    return rows


if __name__ == "__main__":
    main()
