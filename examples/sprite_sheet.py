"""A walk cycle as a sprite sheet for a game engine: transparent PNG cells, a JSON atlas of
the cells, and the animated mesh as a ``charanim.rig/1`` file.

    python examples/sprite_sheet.py -o sprites/ --columns 8

The atlas lists every cell's rectangle in the sheet and the frame rate, which is what
Phaser, Godot or Unity's sprite importers ask for. The character walks in place, keeping
the heading of its drawing, so the cells loop.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import charanim


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("character", nargs="?", default="ad_char4", help="picture, folder or name")
    p.add_argument("-o", "--out", default="sprites")
    p.add_argument("--motion", default="walk_cmu131_01")
    p.add_argument("--frames", default="0:128:4", help="clip frames (one cycle of the walk)")
    p.add_argument("--columns", type=int, default=8)
    p.add_argument("--size", default="0.5", help="cell size against the picture")
    p.add_argument("--backend", default="auto")
    args = p.parse_args(argv)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    hero = charanim.load_or_prepare(args.character, args.motion)
    anim = hero.animate(
        args.motion,
        frames=args.frames,
        fps="clip",
        size=float(args.size),
        in_place=True,
        keep_heading=True,
        transparent=True,
        backend=args.backend,
    )
    sheet = anim.save(out / "walk.png", sprite_sheet=(args.columns, None))
    w, h = anim.size
    atlas = {
        "image": sheet.path.name,
        "fps": anim.fps,
        "frames": [
            {"x": (k % args.columns) * w, "y": (k // args.columns) * h, "w": w, "h": h}
            for k in range(len(anim))
        ],
    }
    (out / "walk.atlas.json").write_text(json.dumps(atlas, indent=1))
    rig = anim.rig(out / "walk.rig.json")
    print(f"{len(anim)} cells of {w}x{h} -> {sheet.path}, atlas, rig ({rig.n_vertices} vertices)")
    return atlas


if __name__ == "__main__":
    main()
