"""Frames shown: with default flags, does every bundled character stay in view on every
clip, and whole? (issue 17; ``charanim.animate.framing``, ``charanim.animate.view``.)

For every bundled character x clip (each character prepared for each clip, as ``charanim
animate CHARACTER --motion CLIP`` does), 16 frames sampled evenly over the whole clip are
drawn without background; a frame is *shown* when at least half of frame 0's opaque area is
inside the output, and *whole* when no more of the figure lies on the output's border than
in frame 0 (3 pixels allowed): no hand, foot or head cut off. Shown is also measured with
the travel kept and the picture's frame (``--root-motion keep --framing picture``, the
default before issue 17), where a refusal (the clip walks to the camera) shows no frame;
whole also with the picture's frame (``--framing picture``, the default before the fitted
view).

Usage::

    python benches/bench_framing.py [--chars A B ...] [--clips X Y ...] [--motions DIR]
        [--samples 16] [--size 0.5]

``--motions DIR`` adds every ``*.bvh`` in DIR to the clips (clips from other sources).
Prints one row per pair and the totals.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

from charanim import data
from charanim.animate import animate
from charanim.errors import InputError
from charanim.motion import load_motion


def prepare(character: str, motion):
    """The character as ``charanim animate CHARACTER --motion CLIP`` prepares it."""
    from charanim.commands.animate import _character

    ns = argparse.Namespace(character=character, joints=None, mask=None, quiet=True)
    return _character(ns, motion)


def shown(anim, samples: int) -> tuple[int, int]:
    """(frames shown, frames sampled) of a transparent animation."""
    idx = np.unique(np.linspace(0, anim.n_frames - 1, samples).round().astype(int))
    area = np.array([int((anim.frame(int(i))[..., 3] >= 128).sum()) for i in idx])
    return int((area >= 0.5 * area[0]).sum()), len(idx)


def whole(anim, samples: int) -> tuple[int, int]:
    """(frames whole, frames sampled) of a transparent animation."""
    idx = np.unique(np.linspace(0, anim.n_frames - 1, samples).round().astype(int))
    edge = []
    for i in idx:
        a = anim.frame(int(i))[..., 3] >= 128
        edge.append(int(a[0].sum() + a[-1].sum() + a[:, 0].sum() + a[:, -1].sum()))
    return int(sum(e <= edge[0] + 3 for e in edge)), len(idx)


def clip_paths(names: list[str], folder: str | None) -> list[Path]:
    paths = [data.motion_path(n) for n in names]
    if folder:
        paths += sorted(Path(folder).glob("*.bvh"))
    return paths


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_framing", description=__doc__.split("\n")[0])
    p.add_argument("--chars", nargs="+", default=data.characters())
    p.add_argument("--clips", nargs="+", default=data.motions())
    p.add_argument("--motions", help="a folder of more BVH clips")
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--size", type=float, default=0.5, help="output scale (speed only)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    totals = {k: [0, 0] for k in ("shown", "shown, keep", "whole", "whole, picture")}

    def add(key: str, nm: tuple[int, int]) -> str:
        totals[key][0] += nm[0]
        totals[key][1] += nm[1]
        return f"{nm[0]}/{nm[1]}"

    print(
        f"{'character':24} {'clip':28} {'mode':7} {'shown':>6} {'keep':>8} {'whole':>6} "
        f"{'picture':>8}  s"
    )
    for path in clip_paths(args.clips, args.motions):
        motion = load_motion(path)
        for char in args.chars:
            t0 = time.perf_counter()
            try:
                c = prepare(char, motion)
            except InputError as e:
                print(f"{char:24} {motion.name:28} prepare refused: {e}")
                continue
            kw = dict(transparent=True, backend="cpu", size=args.size)
            anim = animate(c, motion, **kw)
            now = shown(anim, args.samples)
            cells = [add("shown", now)]
            try:
                before = animate(c, motion, root_motion="keep", framing="picture", **kw)
                cells.append(add("shown, keep", shown(before, args.samples)))
            except InputError:  # the clip walks to the camera: no frame shown
                add("shown, keep", (0, now[1]))
                cells.append("refused")
            cells.append(add("whole", whole(anim, args.samples)))
            plain = animate(c, motion, framing="picture", **kw)
            cells.append(add("whole, picture", whole(plain, args.samples)))
            took = time.perf_counter() - t0
            print(
                f"{char:24} {motion.name:28} {anim.root_motion:7} {cells[0]:>6} {cells[1]:>8} "
                f"{cells[2]:>6} {cells[3]:>8}  {took:.0f}"
            )
            sys.stdout.flush()
    for name, (n, m) in totals.items():
        print(f"frames {name}: {n}/{m} = {100 * n / max(m, 1):.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
