"""Plain against twisted projection (issue 17, "Facing"): what the picture can show.

The fidelity grid cannot score twisted perspective (its truth is the plain projection), so
this measures what a front drawing gets wrong when limbs move in depth, with default flags
otherwise, on every front-template bundled character x bundled clip, each character
prepared with the clip it is animated with (as ``charanim animate NAME --motion CLIP``):

- ``head``: share of frames in which a projected forearm (elbow to wrist) crosses the head
  disc (centre the
  projected head joint, radius |head - neck| of the start pose's projection: eye level
  to the base of the neck);
- ``trunk``: share of frames in which a projected wrist lies inside the trunk quadrilateral
  (shoulders and hips);
- ``arm``: 10th percentile over frames and arms of the arm's projected length (shoulder to
  elbow plus elbow to wrist) over its start length -- how far it foreshortens;
- ``legx``: share of frames in which the projected ankles are in the other left-right order
  than the hips (legs crossed);
- ``fold`` / ``fold_frames`` / ``unmended``: triangles the deformer turned over before the
  untangler (summed over frames), frames with any, frames with a fold left after it.

Run: ``python3 benches/bench_twist.py [--clips a,b] [--characters c,d] [--no-folds]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import charanim
import charanim.animate.twist as twist_module
from charanim import data
from charanim.animate import animate
from charanim.data import motion_path
from charanim.motion import load_motion
from charanim.skeleton import INDEX

HEAD_RADIUS = 1.0


def _project(c, X):
    K, R, C = (np.asarray(v, float) for v in (c.K, c.R, c.C))
    h = (np.asarray(X) - C) @ R.T @ K.T
    return h[..., :2] / h[..., 2:3]


def _segment_distance(p, a, b):
    """Distance of points ``p`` from segments ``a``-``b``, (..., 2) each."""
    ab = b - a
    t = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(a + t[..., None] * ab - p, axis=-1)


def _inside(points, polygon):
    """(F, P) whether each of (F, P, 2) points lies in the (F, N, 2) polygon (even-odd)."""
    a, b = polygon[:, None], np.roll(polygon, -1, axis=1)[:, None]  # (F, 1, N, 2)
    p = points[:, :, None]  # (F, P, 1, 2)
    straddle = (a[..., 1] > p[..., 1]) != (b[..., 1] > p[..., 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        cut = a[..., 0] + (p[..., 1] - a[..., 1]) * (b[..., 0] - a[..., 0]) / (
            b[..., 1] - a[..., 1]
        )
    return ((straddle & (p[..., 0] < cut)).sum(axis=-1) % 2) == 1


def measure(c, anim, folds: bool) -> dict[str, float]:
    x = _project(c, anim.poses)  # (F, J, 2)
    x_o = _project(c, c.start_pose)
    r = HEAD_RADIUS * np.linalg.norm(x_o[INDEX["head"]] - x_o[INDEX["neck"]])
    wrists = x[:, [INDEX["l_wrist"], INDEX["r_wrist"]]]
    elbows = x[:, [INDEX["l_elbow"], INDEX["r_elbow"]]]
    head = _segment_distance(x[:, INDEX["head"]][:, None], elbows, wrists) < r
    quad = x[:, [INDEX[j] for j in ("l_shoulder", "r_shoulder", "r_hip", "l_hip")]]
    trunk = _inside(wrists, quad)
    arm = []
    for s in "lr":
        seg = [INDEX[f"{s}_shoulder"], INDEX[f"{s}_elbow"], INDEX[f"{s}_wrist"]]
        length = np.linalg.norm(np.diff(x[:, seg], axis=1), axis=-1).sum(axis=1)
        arm.append(length / np.linalg.norm(np.diff(x_o[seg], axis=0), axis=-1).sum())
    hips = np.sign(x[:, INDEX["l_hip"], 0] - x[:, INDEX["r_hip"], 0])
    ankles = np.sign(x[:, INDEX["l_ankle"], 0] - x[:, INDEX["r_ankle"], 0])
    out = {
        "head": float(head.any(axis=1).mean()),
        "trunk": float(trunk.any(axis=1).mean()),
        "arm": float(np.percentile(np.concatenate(arm), 10)),
        "legx": float((hips * ankles < 0).mean()),
    }
    if folds:
        anim.meshes()
        stats = np.array(list(anim.fold_stats.values()))
        out["fold"] = float(stats[:, 0].sum())
        out["fold_frames"] = float((stats[:, 0] > 0).mean())
        out["unmended"] = float((stats[:, 1] > 0).mean())
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--clips", default=",".join(data.motions()))
    ap.add_argument("--characters", default=",".join(data.characters()))
    ap.add_argument("--no-folds", action="store_true")
    ap.add_argument("--groups", default=",".join(twist_module.TWIST_GROUPS))
    args = ap.parse_args()
    twist_module.TWIST_GROUPS = tuple(args.groups.split(","))
    clips = {n: load_motion(motion_path(n)) for n in args.clips.split(",")}
    totals: dict[str, dict[str, list[float]]] = {"plain": {}, "twisted": {}}
    for name in args.characters.split(","):
        for clip_name, clip in clips.items():
            t0 = time.perf_counter()
            c = charanim.prepare(name, motion=clip)
            if c.template != "front":
                print(f"{name} prepared with {clip_name}: {c.template} template, skipped")
                continue
            print(f"{name} prepared with {clip_name} in {time.perf_counter() - t0:.1f} s")
            row = []
            for projection in ("plain", "twisted"):
                anim = animate(c, clip, projection=projection)
                m = measure(c, anim, not args.no_folds)
                for k, v in m.items():
                    totals[projection].setdefault(k, []).append(v)
                row.append(" ".join(f"{k}={v:.3g}" for k, v in m.items()))
            print(f"  {clip_name:22s} plain: {row[0]}\n  {'':22s} twist: {row[1]}")
    for projection, t in totals.items():
        print(f"mean {projection:8s} " + " ".join(f"{k}={np.mean(v):.3g}" for k, v in t.items()))


if __name__ == "__main__":
    main()
