"""Per-frame render time: a ~2k-triangle mesh with a 512² texture at 720p and 1080p,
wgpu (on a GPU, or Mesa's lavapipe where there is none) and the fast CPU rasteriser
against the reference one, measured in the same run. ``python benches/bench_render.py`` or
``benches/run.py render``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from charanim.errors import NumericalError
from charanim.render import Renderer

SIZES = [(1280, 720), (1920, 1080)]


def scene(w: int, h: int, n: int = 32) -> tuple[np.ndarray, list[tuple[Any, ...]]]:
    """A 512² texture on an ``n x n`` grid (2 n² triangles) over most of the frame."""
    rng = np.random.default_rng(0)
    tex = rng.integers(0, 256, (512, 512, 4), dtype=np.uint8)
    tex[..., 3] = np.maximum(tex[..., 3], 128)
    s, t = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    x = 0.2 * w + s * 0.6 * w + 0.03 * h * np.sin(6 * t)
    y = 0.05 * h + t * 0.9 * h
    pos = np.stack([x, y], -1).reshape(-1, 2)
    uv = np.stack([s * 512 - 0.5, t * 512 - 0.5], -1).reshape(-1, 2)
    a = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
    tris = np.concatenate(
        [np.stack([a, a + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + n + 1], 1)]
    )
    depth = np.sin(np.arange(len(tris)) * 0.1)
    return tex, [(pos, uv, tris, depth)]


def per_frame(r: Renderer, layers: list[tuple[Any, ...]], seconds: float = 2.0) -> float:
    r.render(layers)  # warm up
    n, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds or n < 3:
        r.render(layers)
        n += 1
    return elapsed / n


def main() -> None:
    print(f"{'size':>10} {'triangles':>9} {'backend':>8} {'ms/frame':>9} {'vs ref':>7}  device")
    for w, h in SIZES:
        tex, layers = scene(w, h)
        times: dict[str, float] = {}
        infos: dict[str, str] = {}
        for backend in ("reference", "cpu", "gpu"):
            try:
                r = Renderer(w, h, [tex], background=(30, 30, 30), backend=backend)
            except NumericalError as exc:
                print(f"{w}x{h}: no {backend} backend: {exc}")
                continue
            times[backend] = per_frame(r, layers)
            infos[backend] = r.adapter_info
        for backend, t in times.items():
            ratio = times["reference"] / t
            print(
                f"{w}x{h:<5} {len(layers[0][2]):>9} {backend:>8} {t * 1e3:>9.2f} "
                f"{ratio:>6.2f}x  {infos[backend]}"
            )


if __name__ == "__main__":
    main()
