"""Why the default root motion scores below the fidelity table's kept-travel rows: each case
run both ways (``--root-motion keep`` and the default, which follows these clips) and scored
on all frames and on the frames where the kept truth shows the whole figure (issue 17).

With the travel kept, the truth figure of these cases walks or jumps to the picture's
border: in the frames where it is cut, only the part left inside is scored, and frames where
it has left are skipped (NaN). The default keeps the whole figure in every frame and is
scored on all of it.

Usage::

    python benches/bench_follow_keep.py [--cases "walk_cmu131_01 45" "jump_fair 90" ...]

Prints one line per case: the mean IoU after frame 0 of ASAP both ways, the frames where
the kept truth is whole (none of its pixels on the picture's border, not empty), and the
means over those frames. About 20 s a case on 2 cores.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

#: The cases docs/fidelity.md lists as below the kept-travel rows (and the zombie walk at
#: 45°, above them).
CASES = (
    "walk_cmu131_01 45",
    "jump_fair 0",
    "jump_fair 45",
    "jump_fair 90",
    "zombie_walk_fair 90",
    "zombie_walk_fair 45",
)


def whole(silhouettes: np.ndarray) -> np.ndarray:
    """(N,) bool: frames whose silhouette is not empty and touches no border."""
    s = silhouettes
    border = s[:, 0].any(1) | s[:, -1].any(1) | s[:, :, 0].any(1) | s[:, :, -1].any(1)
    return s.reshape(len(s), -1).any(1) & ~border


def main(argv: list[str] | None = None) -> None:
    from charanim.fidelity.case import Case
    from charanim.fidelity.runner import load_clip, run_case
    from charanim.fidelity.scene import View, make_scene

    parser = argparse.ArgumentParser(prog="bench_follow_keep", description=__doc__.split("\n")[0])
    parser.add_argument("--cases", nargs="+", default=list(CASES), help='"CLIP YAW" each')
    args = parser.parse_args([] if argv is None else argv)
    print("| clip | yaw | kept | default | whole frames | kept, whole | default, whole |")
    print("|---|---|---|---|---|---|---|")
    for spec in args.cases:
        clip, yaw = spec.split()
        motion = load_clip(clip)
        iou, shown = {}, None
        for rm in ("keep", "default"):
            case = Case(clip, View(yaw_deg=float(yaw)), in_place=False, root_motion=rm)
            iou[rm] = np.asarray(run_case(case, deformers=("asap",)).iou["asap"], float)
            if rm == "keep":
                scene = make_scene(motion, case.frames(motion), case.view, in_place=False)
                shown = whole(scene.silhouettes)
                shown[0] = False
        k, d = iou["keep"], iou["default"]
        print(
            f"| {clip} | {float(yaw):g}° | {np.nanmean(k[1:]):.3f} | {np.nanmean(d[1:]):.3f} | "
            f"{int(shown.sum())} of {len(k) - 1} | {k[shown].mean():.3f} | {d[shown].mean():.3f} |"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
