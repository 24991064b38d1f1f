"""``charanim scene FILE.yaml|json -o OUT``: several characters, each with its own clip,
place, scale and start time, on one background (:class:`charanim.scene.Scene`).

::

    charanim scene park.yaml -o park.mp4 [--fps 24] [--duration 4] [--backend cpu]

The file's format is that of :meth:`charanim.scene.Scene.from_file`.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from charanim.errors import InputError

__all__ = ["add_parser", "run"]


def run(args: argparse.Namespace) -> int:
    """Carry out ``charanim scene``; returns the exit status."""
    from charanim.commands.animate import parse_grid
    from charanim.scene import Scene

    if args.fps is not None and not args.fps > 0:
        raise InputError(f"--fps must be positive, got {args.fps:g}")
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration must be positive, got {args.duration:g}")
    sheet = parse_grid(args.sprite_sheet) if args.sprite_sheet else None
    if sheet is not None and not args.output.lower().endswith(".png"):
        raise InputError("--sprite-sheet needs an -o OUT.png")
    scene = Scene.from_file(args.file)
    anim = scene.animate(fps=args.fps, duration=args.duration, backend=args.backend)
    from tqdm import tqdm

    start = time.perf_counter()
    show = not args.quiet and sys.stderr.isatty()
    with tqdm(total=len(anim), unit="frame", file=sys.stderr, disable=not show, leave=False) as bar:
        report = anim.save(
            args.output,
            sprite_sheet=sheet,
            preset=args.preset,
            progress=lambda n: bar.update(n - bar.n),
        )
    took = time.perf_counter() - start
    if not args.quiet:
        w, h = anim.size
        print(
            f"{report.n_frames} frames, {w}x{h} at {anim.fps:g} fps, "
            f"{len(anim.animations)} character(s) -> {report.path}  "
            f"[{report.n_frames / max(took, 1e-9):.1f} frames/s]"
        )
    return 0


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``scene`` with the ``charanim`` command's subparsers."""
    from charanim.video import H264_PRESETS

    p = sub.add_parser(
        "scene",
        help="several characters, each with its own clip, on one background (a YAML/JSON file)",
        description="Animate the characters a scene file lists -- each a saved character, a "
        "picture or a bundled name, with its clip, place (at: [x, y], where it stands), scale "
        "and start time -- and lay them over the background, nearer (lower) ones on top. "
        "The output's suffix picks the format: .mp4, .webm, .gif, .png (sprite sheet) or a "
        "folder of PNG frames.",
    )
    p.add_argument("file", help="the scene: a YAML or JSON file (see charanim.scene)")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="video, GIF, sheet, folder")
    p.add_argument("--fps", type=float, help="output frame rate (default: the file's, else 30)")
    p.add_argument(
        "--duration", type=float, metavar="SECONDS", help="default: the file's, else the longest"
    )
    p.add_argument("--sprite-sheet", metavar="COLSxROWS", help="grid of an -o OUT.png sheet")
    p.add_argument("--preset", choices=H264_PRESETS, help="x264 preset of an .mp4")
    p.add_argument(
        "--backend",
        choices=["auto", "gpu", "cpu", "reference"],
        default="auto",
        help="renderer of every character (see charanim animate --help)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(run=run)
    return p
