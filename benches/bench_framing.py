"""Frames shown: with default flags, does every bundled character stay in view on every
clip? (issue 17; ``charanim.animate.framing``.)

For every bundled character x clip (each character prepared for each clip, as ``charanim
animate CHARACTER --motion CLIP`` does), 16 frames sampled evenly over the whole clip are
drawn without background; a frame is *shown* when at least half of frame 0's opaque area is
inside the output. The same is measured with the travel kept (``--root-motion keep``, the
default before), where a refusal (the clip walks to the camera) shows no frame.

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
    totals = {"default": [0, 0], "keep": [0, 0]}
    print(f"{'character':24} {'clip':28} {'mode':7} {'shown':>7} {'keep (before)':>14}  s")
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
            n, m = shown(anim, args.samples)
            totals["default"][0] += n
            totals["default"][1] += m
            try:
                k, mk = shown(animate(c, motion, root_motion="keep", **kw), args.samples)
                keep = f"{k}/{mk}"
            except InputError:
                k, mk, keep = 0, m, "refused"
            totals["keep"][0] += k
            totals["keep"][1] += mk
            took = time.perf_counter() - t0
            print(
                f"{char:24} {motion.name:28} {anim.root_motion:7} {n:>3}/{m:<3} {keep:>14}  "
                f"{took:.0f}"
            )
            sys.stdout.flush()
    for name, (n, m) in totals.items():
        print(f"frames shown, {name}: {n}/{m} = {100 * n / max(m, 1):.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
