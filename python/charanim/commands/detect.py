"""``charanim detect``: find the joints and the silhouette of the person in a picture.

::

    charanim detect PICTURE [-o OUT.joints.json] [--mask-out MASK.png] [--overlay OUT.png]
        [--person N] [--box X0,Y0,X1,Y1] [--source auto|photo|drawing] [--json] [--overwrite]

The joints go to ``NAME.joints.json`` beside the picture unless ``-o`` says otherwise (for a
bundled character, to the current folder), where ``fit``, ``prepare``, ``animate`` and
``edit`` find them. An existing file is replaced only with ``--overwrite``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from charanim.errors import InputError

__all__ = ["add_parser", "cmd_detect", "parse_box"]


def parse_box(text: str) -> tuple[float, float, float, float]:
    """``X0,Y0,X1,Y1`` (pixels) for ``--box``."""
    parts = [p.strip() for p in text.split(",")]
    try:
        if len(parts) != 4:
            raise ValueError
        values = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"--box {text!r} is not X0,Y0,X1,Y1 (e.g. 80,170,370,460)") from None
    if not all(np.isfinite(values)):
        raise InputError(f"--box {text!r}: the numbers must be finite")
    return values[0], values[1], values[2], values[3]


def _fmt_box(b: Any) -> str:
    return f"({b[0]:.0f},{b[1]:.0f})-({b[2]:.0f},{b[3]:.0f})"


def cmd_detect(args: argparse.Namespace) -> int:
    """Run ``charanim detect``."""
    from charanim.detect import detect
    from charanim.detect.resolve import detected_joints_path
    from charanim.image import write_png
    from charanim.inputs import picture_path
    from charanim.joints import draw_joints, write_joints

    box = parse_box(args.box) if args.box is not None else None
    if args.person is not None and args.person < 0:
        raise InputError(f"--person must be 0 or more, got {args.person}")
    picture = picture_path(args.picture)
    out = Path(args.output) if args.output else detected_joints_path(args.picture, picture)
    if out.exists() and out.is_dir():
        raise InputError(f"-o {out}: is a folder, not a joints file")
    if out.exists() and not args.overwrite:
        raise InputError(f"{out} exists: pass --overwrite to replace it, or -o elsewhere")
    d = detect(picture, person=args.person, box=box, source=args.source)
    write_joints(out, d.joints, overwrite=args.overwrite)
    if args.mask_out:
        write_png(args.mask_out, np.repeat((d.mask * 255 + 0.5).astype(np.uint8)[..., None], 3, 2))
    if args.overlay:
        from charanim.image import read_image

        rgb = read_image(picture)[..., :3]
        tint = rgb.astype(np.float32)
        tint[..., 1] += 60.0 * d.mask  # the silhouette, tinted green
        write_png(args.overlay, draw_joints(np.clip(tint, 0, 255).astype(np.uint8), d.joints))
    if args.json:
        doc = {
            "picture": str(picture),
            "joints_file": str(out),
            "source": d.source,
            "reason": d.reason,
            "score": round(d.score, 4),
            "box": [round(v, 1) for v in d.box],
            "people": [[round(v, 1) for v in b] for b in d.people],
            "person": d.person,
            "joints": {n: list(xy) for n, xy in d.joints.joints.items()},
            "inactive": sorted(d.joints.inactive),
            "confidence": d.joints.confidence,
            "warnings": list(d.warnings),
        }
        json.dump(doc, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(f"{d.source} path: {d.reason}")
        print(f"person: score {d.score:.2f}, box {_fmt_box(d.box)}")
        if d.joints.inactive:
            print(f"inactive: {', '.join(sorted(d.joints.inactive))}")
        print(f"joints written to {out} (correct them with `charanim edit {args.picture}`)")
        if args.mask_out:
            print(f"mask written to {args.mask_out}")
        if args.overlay:
            print(f"overlay written to {args.overlay}")
    for line in d.warnings:
        print(f"charanim: warning: {line}", file=sys.stderr)
    return 0


def add_parser(sub: Any) -> None:
    """Add the ``detect`` subcommand to ``charanim``'s subparsers."""
    p = sub.add_parser(
        "detect",
        help="find the joints and the silhouette of the person in a picture by itself",
        description="Find the person's 16 joints (with a confidence each) and soft silhouette: "
        "MediaPipe's BlazePose for photos, the figure's shape for drawings (chosen by itself; "
        "--source forces one). Joints go to a charanim.joints/1 file that fit, prepare, "
        "animate and edit find.",
    )
    p.add_argument("picture", help="the picture (or a bundled character's name)")
    p.add_argument(
        "-o",
        "--output",
        metavar="OUT.joints.json",
        help="where to write the joints (default: NAME.joints.json beside the picture)",
    )
    p.add_argument("--mask-out", metavar="MASK.png", help="write the soft silhouette as a PNG")
    p.add_argument("--overlay", metavar="OUT.png", help="draw the joints and the silhouette")
    p.add_argument(
        "--person", type=int, metavar="N", help="which person (0 = the most prominent, default)"
    )
    p.add_argument("--box", metavar="X0,Y0,X1,Y1", help="look for the person in this box")
    p.add_argument(
        "--source",
        choices=["auto", "photo", "drawing"],
        default="auto",
        help="photo (BlazePose) or drawing path (default: auto, chosen from the picture)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--overwrite", action="store_true", help="replace an existing joints file")
    p.set_defaults(run=cmd_detect)
