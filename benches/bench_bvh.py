"""BVH reading, forward kinematics and load_motion: time and peak memory.

The baseline, measured in the same run, is ``numpy.loadtxt`` of the same MOTION block
(the C parser numpy ships); figures are reported against it. Set ``CHARANIM_BENCH_BVH_MB``
to change the size of the generated file (default 100).
"""

from __future__ import annotations

import io
import os
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

import charanim
from charanim.motion import load_motion, read_bvh

MOTIONS = Path(charanim.__file__).parent / "data" / "motions"


def _best(fn, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _peak(fn) -> int:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _big_file(folder: Path, megabytes: float) -> tuple[Path, int]:
    src = (MOTIONS / "dance_rokoko_jesse.bvh").read_bytes()
    hierarchy = src[: src.index(b"MOTION")]
    rng = np.random.default_rng(0)
    text = io.StringIO()
    np.savetxt(text, rng.uniform(-180.0, 180.0, size=(2000, 183)), fmt="%.6f")
    block = text.getvalue().encode()
    reps = max(1, round(megabytes * 1e6 / len(block)))
    path = folder / "big.bvh"
    with path.open("wb") as f:
        f.write(hierarchy + b"MOTION\nFrames: %d\nFrame Time: 0.01\n" % (2000 * reps))
        for _ in range(reps):
            f.write(block)
    return path, len(hierarchy) + len(b"MOTION\nFrames: %d\nFrame Time: 0.01\n" % (2000 * reps))


def main() -> None:
    megabytes = float(os.environ.get("CHARANIM_BENCH_BVH_MB", "100"))
    print(f"{'clip':<24} {'read_bvh':>10} {'FK':>10} {'load_motion':>12}")
    for path in sorted(MOTIONS.glob("*.bvh")):
        bvh = read_bvh(path)
        t_read = _best(lambda p=path: read_bvh(p))
        t_fk = _best(bvh.forward_kinematics)
        t_load = _best(lambda p=path: load_motion(p))
        ms = (t_read * 1e3, t_fk * 1e3, t_load * 1e3)
        print(f"{path.stem:<24} {ms[0]:>8.1f}ms {ms[1]:>8.1f}ms {ms[2]:>10.1f}ms")

    with tempfile.TemporaryDirectory() as d:
        path, header = _big_file(Path(d), megabytes)
        size = path.stat().st_size
        t_ours = _best(lambda: read_bvh(path), repeat=2)
        peak_ours = _peak(lambda: read_bvh(path))

        def baseline() -> np.ndarray:
            with path.open("rb") as f:
                f.seek(header)
                return np.loadtxt(f, dtype=np.float64)

        t_base = _best(baseline, repeat=2)
        peak_base = _peak(baseline)
    print()
    print(f"generated file: {size / 1e6:.1f} MB")
    print(
        f"read_bvh:         {t_ours:6.2f} s  {size / 1e6 / t_ours:6.1f} MB/s  "
        f"peak {peak_ours / 1e6:7.1f} MB = {peak_ours / size:.2f}x the file"
    )
    print(
        f"np.loadtxt (base): {t_base:5.2f} s  {size / 1e6 / t_base:6.1f} MB/s  "
        f"peak {peak_base / 1e6:7.1f} MB = {peak_base / size:.2f}x the file"
    )
    print(
        f"read_bvh vs baseline: {t_base / t_ours:.2f}x as fast, "
        f"{peak_ours / peak_base:.2f}x the peak"
    )


if __name__ == "__main__":
    main()
