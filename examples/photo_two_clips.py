"""A photo, prepared once, animated with two clips.

    python examples/photo_two_clips.py                     # the bundled street photo
    python examples/photo_two_clips.py me.jpg -o out/      # joints in me.joints.json

Preparing (camera, shape, textures: seconds) happens once; each clip then only deforms
and draws. The prepared character is saved too, so a later script can
``charanim.Character.load`` it instead of preparing again.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import charanim
from charanim import data

CLIPS = ("walk_cmu131_01", "wave_hello_fair")


def main(argv: list[str] | None = None) -> list[Path]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "photo", nargs="?", default=str(data.character_picture("photo_street_man_usgov"))
    )
    p.add_argument("-o", "--out", default="out", help="output folder (default out/)")
    p.add_argument("--frames", default="0:480", help="clip frames of each clip")
    p.add_argument("--size", default=None, help="output size, e.g. 0.5")
    p.add_argument("--backend", default="auto")
    args = p.parse_args(argv)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    person = charanim.prepare(args.photo, motion=CLIPS[0])  # joints found beside the photo
    person.save(out / "person", overwrite=True)
    written = []
    for clip in CLIPS:
        anim = person.animate(
            clip, frames=args.frames, size=args.size, in_place=True, backend=args.backend
        )
        written.append(anim.save(out / f"{clip}.mp4").path)
        print(f"{anim} -> {written[-1]}")
    return written


if __name__ == "__main__":
    main()
