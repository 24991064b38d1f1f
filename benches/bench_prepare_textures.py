"""Time of the texture preparation of paper §6 on a ~1-megapixel photo: Poisson matting in
the band, foreground colours, image completion (each built-in method on a person-sized
hole) and cut_layers end to end. ``python benches/bench_prepare_textures.py`` or
``benches/run.py prepare_textures``.

The photos are ``photo_street_man_usgov`` and ``photo_skier_coco785`` scaled to ~1 MP;
the character's mask is the convex hull of its joints grown by 4 % of the picture height
(a rough person-shaped mask), split into two layers (upper and lower half) for cut_layers.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from charanim import data
from charanim.completion import complete
from charanim.image import read_image
from charanim.matting import estimate_foreground, poisson_matte, trimap_from_mask
from charanim.textures import cut_layers, default_band_px

NAMES = ("photo_street_man_usgov", "photo_skier_coco785")


def scene(name: str, megapixels: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    pic = read_image(data.character_picture(name))
    h, w = pic.shape[:2]
    s = float(np.sqrt(megapixels * 1e6 / (h * w)))
    pic = cv2.resize(pic, (round(w * s), round(h * s)), interpolation=cv2.INTER_CUBIC)
    doc = json.loads(data.character_joints(name).read_text())
    pts = np.array(list(doc["joints"].values()), float)[:, :2] * s
    mask = np.zeros(pic.shape[:2], np.uint8)
    cv2.fillConvexPoly(mask, cv2.convexHull(np.round(pts).astype(np.int32)), 1)
    k = 2 * round(0.04 * pic.shape[0]) + 1
    mask = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))) > 0
    return pic, mask


def timed(fn: Callable[[], Any], repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return float(best)


def main() -> None:
    for name in NAMES:
        bench(name)


def bench(name: str) -> None:
    pic, mask = scene(name)
    h, w = mask.shape
    band = default_band_px(h, w)
    tri = trimap_from_mask(mask, band)
    print(
        f"{name}: {w}x{h} = {w * h / 1e6:.2f} MP, mask {mask.mean():.1%} of the picture, "
        f"band {band:g} px ({(tri == 128).sum()} unknown pixels); best of 3, seconds"
    )
    alpha = poisson_matte(pic, tri)
    rows = [
        ("trimap_from_mask", timed(lambda: trimap_from_mask(mask, band))),
        ("poisson_matte (3 solves)", timed(lambda: poisson_matte(pic, tri))),
        ("poisson_matte (1 solve)", timed(lambda: poisson_matte(pic, tri, iterations=1))),
        ("estimate_foreground", timed(lambda: estimate_foreground(pic, alpha))),
    ]
    for method in ("auto", "telea", "ns", "multiscale"):
        rows.append(
            (f"complete method={method}", timed(lambda m=method: complete(pic, mask, method=m)))
        )
    upper = mask.copy()
    ys = np.nonzero(mask.any(axis=1))[0]
    upper[(ys.min() + ys.max()) // 2 :] = False
    layers = [upper, mask & ~upper]
    rows.append(("cut_layers (2 layers)", timed(lambda: cut_layers(pic, layers, mask), repeat=1)))
    for name, t in rows:
        print(f"  {name:28s} {t:7.3f}")


if __name__ == "__main__":
    main()
