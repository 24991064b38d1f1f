"""Benchmark of the camera and start-pose fit (paper §5) against a per-frame scipy loop.

Fits a picture's joints against every frame of a 500-frame clip (the first 500 frames of
``walk_cmu131_01.bvh``) and compares the batched LM of :func:`charanim.camera.fit_camera` with
a loop of ``scipy.optimize.least_squares(method="lm")`` over the frames (same residual, same
analytic Jacobian, the fit's yaw-0 start for every frame), measured in the same run. The fit
also starts every frame from its pose's affine camera, so "1 yaw start" is two starts a frame.
Also timed: the fit without the focal prior (the paper's free ``f``).

Run as ``python benches/bench_camera.py [--runs N] [--scipy-runs N] [--frames N]``;
:func:`main` returns the rows of the table for a driver. Wall-clock and CPU times are both
printed: on a shared machine the wall clock also counts time the process waited for a core.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from charanim.camera import fit_camera, project
from charanim.camera.fit import start_parameters
from charanim.camera.model import base_focal, principal_point, residuals_and_jacobian, rotation

CLIP = Path(__file__).resolve().parents[1] / "python/charanim/data/motions/walk_cmu131_01.bvh"
WIDTH, HEIGHT = 640, 480
N_FRAMES = 500


def load_clip(n_frames: int = N_FRAMES) -> np.ndarray:
    """(F, 16, 3) joint positions of the bundled walk."""
    from charanim.motion import load_motion

    return load_motion(CLIP).positions[:n_frames]


def make_picture(clip: np.ndarray, frame: int, seed: int = 0) -> np.ndarray:
    """2D joints (16, 2): ``clip[frame]`` seen by a 3/4 camera, with 2 % pixel noise."""
    rng = np.random.default_rng(seed)
    pose = clip[frame]
    centre = 0.5 * (pose.min(0) + pose.max(0))
    h = np.ptp(pose[:, 1])
    yaw, pitch, fov = np.radians(35.0), np.radians(10.0), 40.0
    delta = WIDTH / (2 * np.tan(np.radians(fov) / 2))
    dist = delta * h / (0.6 * HEIGHT)
    eye = centre + dist * np.array(
        [np.sin(yaw) * np.cos(pitch), np.sin(pitch), np.cos(yaw) * np.cos(pitch)]
    )
    fwd = (centre - eye) / np.linalg.norm(centre - eye)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    R = np.stack([right, np.cross(fwd, right), fwd])
    K = np.array([[delta, 0, (WIDTH - 1) / 2], [0, delta, (HEIGHT - 1) / 2], [0, 0, 1]])
    x = project(K @ np.hstack([R, -(R @ eye)[:, None]]), pose)
    return x + rng.normal(size=x.shape) * 0.02 * np.ptp(x[:, 1])


def scipy_loop(obs: np.ndarray, clip: np.ndarray) -> tuple[int, float, float]:
    """One ``least_squares(method="lm")`` per frame from the fit's yaw-0 start, with the same
    residual and analytic Jacobian written for one problem; returns the best frame, its RMS
    and the mean number of residual evaluations per frame."""
    delta0 = base_focal(WIDTH)
    px, py = principal_point(WIDTH, HEIGHT)
    p0, _, _, _ = start_parameters(obs, clip, delta0, (px, py), 1)
    best = (np.inf, -1)
    nfev = 0
    for f in range(len(clip)):
        X = clip[f]

        def res(p, X=X):
            Xc = (X - p[4:]) @ rotation(p[1], p[2], p[3]).T
            return ((p[0] * delta0) * Xc[:, :2] / Xc[:, 2:] + (px, py) - obs).T.ravel()

        def jac(p, X=X):
            r = residuals_and_jacobian(p[None], X[None], obs, delta0, (px, py), True)
            return r[1][0].reshape(7, -1).T

        sol = least_squares(res, p0[f], jac=jac, method="lm")
        nfev += sol.nfev
        best = min(best, (float(np.sum(sol.fun**2)), f))
    return best[1], float(np.sqrt(best[0] / len(obs))), nfev / len(clip)


def _time(fn: Callable[[], object], runs: int) -> tuple[float, float, object]:
    """Median wall-clock and CPU seconds of ``runs`` calls, and the last result."""
    wall, cpu, out = [], [], None
    for _ in range(runs):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - t)
    return statistics.median(wall), statistics.median(cpu), out


def main(argv: Sequence[str] = ()) -> list[dict[str, object]]:
    """Run the benchmark, print a table and return its rows (``argv``: command-line options;
    a driver calling ``main()`` gets the defaults)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="runs of each batched fit (median)")
    ap.add_argument("--scipy-runs", type=int, default=1, help="runs of the scipy loop (median)")
    ap.add_argument("--frames", type=int, default=N_FRAMES, help="frames of the clip")
    args = ap.parse_args(list(argv))

    clip = load_clip(args.frames)
    obs = make_picture(clip, frame=len(clip) // 2)
    size = (WIDTH, HEIGHT)

    def ours(**kw):
        fit = fit_camera(obs, clip, size, **kw)
        return fit.start_frame, fit.rms_px, float("nan")

    cases: list[tuple[str, Callable[[], object]]] = [
        ("scipy least_squares loop, 1 start", lambda: scipy_loop(obs, clip)),
        ("fit_camera, 1 yaw start + affine", lambda: ours(yaw_starts=1, check_swap=False)),
        ("fit_camera, 8 yaw starts", lambda: ours(check_swap=False)),
        ("fit_camera, 8 yaw starts, no focal prior", lambda: ours(check_swap=False, focal_prior=0)),
        ("fit_camera, 8 yaw starts + swap check", lambda: ours()),
    ]
    ours()  # warm-up
    rows = []
    for name, fn in cases:
        wall, cpu, (frame, rms, nfev) = _time(
            fn, args.scipy_runs if name.startswith("scipy") else args.runs
        )
        rows.append(
            {"case": name, "ms": 1000 * wall, "cpu_ms": 1000 * cpu, "frame": frame, "rms_px": rms}
        )
        if not np.isnan(nfev):
            rows[-1]["nfev_per_frame"] = nfev
    ref = rows[0]["ms"]
    print(f"camera fit, {len(clip)} frames x 16 joints ({CLIP.name}), median times")
    print(f"{'case':<42} {'wall ms':>9} {'cpu ms':>9} {'x scipy':>8} {'frame':>6} {'rms px':>7}")
    for r in rows:
        r["speedup"] = ref / r["ms"]
        print(
            f"{r['case']:<42} {r['ms']:9.1f} {r['cpu_ms']:9.1f} {r['speedup']:8.1f} "
            f"{r['frame']:6d} {r['rms_px']:7.2f}"
        )
    nfev = rows[0].get("nfev_per_frame")
    if nfev is not None:
        print(f"(scipy: {nfev:.0f} residual evaluations per frame on average)")
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
