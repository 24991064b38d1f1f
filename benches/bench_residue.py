"""The figure's residue on the completed background (issue 18): the bundled photos (the
skier, the street man) prepared without a mask (GrabCut), and the share of the figure's
pixels - by a hand-drawn outline, ``tests/data/figure_outlines.json`` - that the completed
``background.png`` kept unchanged (:func:`charanim.fidelity.metrics.background_residue`),
with the background's hole grown by the segmentation's uncertainty
(:data:`charanim.shapes.silhouette.GRABCUT_UNCERTAINTY`) and without (0: as before).

Usage::

    python benches/bench_residue.py [--strip docs/images/residue.png]

Prints one JSON line per photo and setting. About 30 s a photo on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUTLINES = ROOT / "tests" / "data" / "figure_outlines.json"
NAMES = ("photo_skier_coco785", "photo_street_man_usgov")


def figure(name: str, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: the hand-drawn outline of bundled photo ``name``."""
    from charanim.fidelity.metrics import outline_mask

    doc = json.loads(OUTLINES.read_text())
    return outline_mask(doc[name]["polygons"], shape)


def residue(name: str, uncertainty: float | None) -> tuple[float, np.ndarray, np.ndarray]:
    """Prepare photo ``name`` (GrabCut; ``uncertainty`` overrides the share of the figure's
    height the hole grows by) and measure: (share, residue mask, background RGB)."""
    import charanim.shapes.silhouette as silhouette
    from charanim import data
    from charanim.fidelity.metrics import background_residue
    from charanim.image import read_image
    from charanim.motion import load_motion
    from charanim.prepare import prepare_character

    pic = read_image(data.character_picture(name))[..., :3]
    keep = silhouette.GRABCUT_UNCERTAINTY
    if uncertainty is not None:
        silhouette.GRABCUT_UNCERTAINTY = uncertainty
    try:
        motion = load_motion(data.motion_path("walk_cmu131_01"))
        c = prepare_character(pic, data.character_joints(name), motion, progress=False)
    finally:
        silhouette.GRABCUT_UNCERTAINTY = keep
    bg = np.asarray(c.background)[..., :3]
    share, res = background_residue(pic, bg, figure(name, pic.shape[:2]))
    return share, res, bg


def main(argv: list[str] | None = None) -> None:
    from charanim.image import read_image

    parser = argparse.ArgumentParser(prog="bench_residue", description=__doc__.split("\n")[0])
    parser.add_argument("--strip", help="write a PNG: picture, before, after (residue magenta)")
    args = parser.parse_args([] if argv is None else argv)
    rows = []
    for name in NAMES:
        from charanim import data

        pic = read_image(data.character_picture(name))[..., :3]
        fig = figure(name, pic.shape[:2])
        ys, xs = np.nonzero(fig)
        pad = 20
        box = (
            slice(max(0, ys.min() - pad), ys.max() + pad),
            slice(max(0, xs.min() - pad), xs.max() + pad),
        )
        tiles = [pic[box]]
        for label, u in (("before", 0.0), ("after", None)):
            share, res, bg = residue(name, u)
            print(
                json.dumps(
                    {
                        "photo": name,
                        "setting": label,
                        "residue": round(share, 5),
                        "residue_px": int(res.sum()),
                        "figure_px": int(fig.sum()),
                    }
                )
            )
            vis = bg.copy()
            vis[res] = (255, 0, 255)
            tiles.append(vis[box])
        h = 300
        rows.append(
            np.hstack([cv2.resize(t, (round(t.shape[1] * h / t.shape[0]), h)) for t in tiles])
        )
    if args.strip:
        w = max(r.shape[1] for r in rows)
        rows = [np.pad(r, ((0, 0), (0, w - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
        cv2.imwrite(args.strip, cv2.cvtColor(np.vstack(rows), cv2.COLOR_RGB2BGR))
        print(json.dumps({"strip": args.strip}))


if __name__ == "__main__":
    main(sys.argv[1:])
