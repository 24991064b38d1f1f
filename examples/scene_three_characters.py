"""Three bundled drawings in one scene, each with its own clip, place, size and start.

    python examples/scene_three_characters.py -o scene.mp4
    python examples/scene_three_characters.py --background park.jpg -o scene.mp4

The background is a picture (or a colour); without one a sky and a lawn are painted. The
character lower in the frame is nearer, and is drawn on top when they overlap.
"""

from __future__ import annotations

import argparse

import numpy as np

import charanim

SIZE = (960, 540)


def sky_and_lawn(width: int, height: int) -> np.ndarray:
    """(H, W, 3) uint8: a blue gradient above a green lawn (horizon at 55 %)."""
    t = np.linspace(0.0, 1.0, height)[:, None, None]
    sky = (1 - t) * np.array([120, 170, 230]) + t * np.array([215, 230, 245])
    lawn = (1 - t) * np.array([120, 175, 90]) + t * np.array([70, 135, 55])
    picture = np.where(t < 0.55, sky, lawn)
    return np.broadcast_to(picture, (height, width, 3)).round().astype(np.uint8)


def main(argv: list[str] | None = None) -> charanim.SceneAnimation:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--out", default="scene.mp4")
    p.add_argument("--background", help="a picture or a colour (default: sky and lawn)")
    p.add_argument("--duration", type=float, default=4.0, help="seconds")
    p.add_argument("--scale", type=float, default=1.0, help="scene size against 960x540")
    p.add_argument(
        "--cast",
        nargs=3,
        default=["ad_char1", "ad_char2", "ad_char4"],
        metavar="CHARACTER",
        help="three characters: bundled names, pictures or saved character folders",
    )
    p.add_argument("--backend", default="auto")
    args = p.parse_args(argv)

    w, h = round(SIZE[0] * args.scale), round(SIZE[1] * args.scale)
    background = sky_and_lawn(w, h) if args.background is None else args.background
    scene = charanim.Scene(background=background, size=(w, h))
    s = args.scale
    back, right, front = args.cast
    # The first jumps at the back, the second waves a second later, the third walks in front.
    scene.add(back, "jumping_jacks_cmu14", at=(0.25 * w, 0.72 * h), scale=0.45 * s)
    scene.add(right, "wave_hello_fair", at=(0.75 * w, 0.8 * h), scale=0.6 * s, start=1.0)
    scene.add(front, "walk_cmu131_01", at=(0.4 * w, 0.95 * h), scale=0.5 * s, keep_heading=True)
    anim = scene.animate(duration=args.duration, backend=args.backend)
    print(f"{anim} -> {anim.save(args.out).path}")
    return anim


if __name__ == "__main__":
    main()
