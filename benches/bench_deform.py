"""Per-frame cost of charanim.Deformer (ARAP and ASAP, paper §6–§7) against the scipy
reference of tests/deform/reference.py, measured in the same run on the same meshes.

The fair baseline is the *prefactored* reference (SuperLU ``factorized`` once, then per
frame the same assembly-free back-substitutions and vectorised numpy fits); the naive
figure re-solves the normal equations with ``spsolve`` every frame. Goals: a 5k-vertex
ASAP frame in at most 1 ms on one core, and at least 20x the prefactored scipy ARAP frame.

Usage: ``python benches/bench_deform.py`` (or ``python benches/run.py deform``).
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

from charanim import Deformer

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _grid(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same sheared n x n grid and 24 spread handles as the criterion bench."""
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    v = np.stack([i.ravel() + 0.3 * j.ravel() / n, j.ravel()], axis=1).astype(float)
    ii, jj = (x.ravel() for x in np.meshgrid(np.arange(n - 1), np.arange(n - 1)))
    a, b = ii + jj * n, ii + 1 + jj * n
    c, d = a + n, b + n
    even = ((ii + jj) % 2 == 0)[:, None]
    t = np.concatenate(
        [
            np.where(even, np.stack([a, b, d], 1), np.stack([a, b, c], 1)),
            np.where(even, np.stack([a, d, c], 1), np.stack([b, d, c], 1)),
        ]
    )
    k = np.arange(24)
    h = (k % 6) * (n - 1) // 5 + (k // 6) * (n - 1) // 3 * n
    return v, t.astype(np.int64), h.astype(np.int64)


def _best(fn, repeat: int) -> float:
    """Best-of-`repeat` wall time of one call, in milliseconds."""
    fn()  # warm up
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def main() -> None:
    reference = _load("deform_reference", ROOT / "tests" / "deform" / "reference.py")
    rng = np.random.default_rng(0)
    print(
        f"{'mesh':>10} {'pre ms':>8} {'ARAP ms':>8} {'ASAP ms':>8} {'many/fr':>8} "
        f"{'scipy pre':>9} {'scipy ARAP':>10} {'naive':>8} {'x pre':>7} {'x naive':>8}"
    )
    for n in (32, 71, 142):
        v, t, h = _grid(n)
        q = v[h] + rng.normal(size=(len(h), 2))
        targets = v[t] * [1.1, 0.9]
        t0 = time.perf_counter()
        d = Deformer(v, t, h)
        pre = 1e3 * (time.perf_counter() - t0)
        arap = _best(lambda d=d, q=q: d.solve(q), 30)
        asap = _best(lambda d=d, q=q, tg=targets: d.solve(q, tg), 30)
        frames = np.repeat(q[None], 20, axis=0)
        many = _best(lambda d=d, f=frames: d.solve_many(f), 3) / len(frames)
        t0 = time.perf_counter()
        ref = reference.ScipyDeformer(v, t, h)
        ref_pre = 1e3 * (time.perf_counter() - t0)
        ref_arap = _best(lambda r=ref, q=q: r.solve(q), 5)
        if n <= 71:
            naive_ref = reference.ScipyDeformer(v, t, h, prefactor=False)
            naive = _best(lambda r=naive_ref, q=q: r.solve(q), 2)
            naive_s, ratio_naive = f"{naive:8.2f}", f"{naive / arap:7.0f}x"
        else:
            naive_s, ratio_naive = f"{'-':>8}", f"{'-':>8}"
        err = np.abs(d.solve(q) - ref.solve(q)).max()
        assert err < 1e-8 * n, f"binding and reference disagree by {err}"
        print(
            f"{len(v):>10} {pre:8.1f} {arap:8.3f} {asap:8.3f} {many:8.3f} "
            f"{ref_pre:9.1f} {ref_arap:10.2f} {naive_s} {ref_arap / arap:6.0f}x {ratio_naive}"
        )
    print("pre: precompute; x pre / x naive: scipy ARAP frame time / binding ARAP frame time")


if __name__ == "__main__":
    main()
