"""Every picture of a folder, prepared, saved and animated.

    python examples/every_picture.py drawings/ --motion dab_fair -o out/

Each picture needs its joints beside it (``NAME.joints.json``, placed with
``charanim edit NAME.png``); an AnimatedDrawings folder inside works too. A picture that
cannot be prepared is reported and skipped; the others go on.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import charanim

SUFFIXES = (".png", ".jpg", ".jpeg", ".webp")


def main(argv: list[str] | None = None) -> dict[str, str]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder")
    p.add_argument("-o", "--out", default="out")
    p.add_argument("--motion", default="dab_fair")
    p.add_argument("--frames", default=None)
    p.add_argument("--format", default="gif", choices=["gif", "mp4", "webm"])
    p.add_argument("--backend", default="auto")
    args = p.parse_args(argv)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    folder = Path(args.folder)
    inputs = sorted(
        q
        for q in folder.iterdir()
        if (q.suffix.lower() in SUFFIXES and not q.name.endswith(".mask.png")) or q.is_dir()
    )
    results: dict[str, str] = {}
    for item in inputs:
        try:
            character = charanim.prepare(item, motion=args.motion)
        except charanim.CharanimError as exc:
            results[item.name] = f"skipped: {exc}"
            print(f"{item.name}: skipped: {exc}", file=sys.stderr)
            continue
        character.save(out / item.stem, overwrite=True)
        anim = character.animate(args.motion, frames=args.frames, backend=args.backend)
        results[item.name] = str(anim.save(out / f"{item.stem}.{args.format}").path)
        print(f"{item.name}: {anim} -> {results[item.name]}")
    return results


if __name__ == "__main__":
    main()
