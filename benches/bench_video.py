"""Encoder-alone floor: time per frame to write a clip at 720p and 1080p as MP4 (H.264),
WebM (VP9, opaque and with alpha), GIF and a PNG folder, from frames made beforehand.
The animation pipeline's per-frame time is compared against this. "cpu ms" is the
process's CPU time per frame (all encoder threads), steadier than wall time on a busy box.
``python benches/bench_video.py [--frames N]`` or ``benches/run.py video``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from charanim.video import write_video

SIZES = [(1280, 720), (1920, 1080)]
OUTPUTS = [
    ("clip.mp4", False),
    ("clip.webm", False),
    ("alpha.webm", True),
    ("clip.gif", False),
    ("frames", False),
    ("alpha_frames", True),
]


def frames(w: int, h: int, n: int) -> list[np.ndarray]:
    """A smooth gradient background (a stand-in for the picture) and a textured figure
    a third of the frame high moving across it; transparent outside the figure's alpha
    for the transparent outputs (the encoder gets the same RGBA either way)."""
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:h, 0:w]
    bg = np.stack([80 + 100 * x / w, 90 + 60 * y / h, 140 - 60 * x / w], -1).astype(np.uint8)
    fh, fw = h // 3, w // 6
    fy, fx = np.mgrid[0:fh, 0:fw]
    figure = rng.integers(0, 40, (fh, fw, 3)) + np.stack(
        [200 * fy / fh, 120 + 0 * fx, 80 + 0 * fx], -1
    )
    figure = figure.clip(0, 255).astype(np.uint8)
    inside = ((fx - fw / 2) / (fw / 2)) ** 2 + ((fy - fh / 2) / (fh / 2)) ** 2 <= 1
    out = []
    for i in range(n):
        f = np.zeros((h, w, 4), np.uint8)
        f[..., :3] = bg
        f[..., 3] = 0
        x0 = (i * w // (2 * n)) + w // 8
        y0 = h // 3 + int(h / 20 * np.sin(i / 3))
        cell = f[y0 : y0 + fh, x0 : x0 + fw]
        cell[inside, :3] = figure[inside]
        cell[inside, 3] = 255
        out.append(f)
    return out


def opaque(clip: list[np.ndarray]) -> list[np.ndarray]:
    res = []
    for f in clip:
        g = f.copy()
        g[..., 3] = 255
        res.append(g)
    return res


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=24, help="frames per clip (default 24)")
    args = parser.parse_args(argv)
    head = f"{'size':>10} {'output':>13} {'codec':>6} {'ms/frame':>9} {'cpu ms':>7} {'MB':>7}"
    print(f"{head}  (cores: {os.cpu_count()})")
    for w, h in SIZES:
        alpha_clip = frames(w, h, args.frames)
        opaque_clip = opaque(alpha_clip)
        for name, transparent in OUTPUTS:
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / name
                clip = alpha_clip if transparent else opaque_clip
                start, cpu = time.perf_counter(), time.process_time()
                report = write_video(path, iter(clip), fps=24, transparent=transparent)
                elapsed = time.perf_counter() - start
                cpu = time.process_time() - cpu
                files = [path] if path.is_file() else list(path.iterdir())
                mb = sum(p.stat().st_size for p in files) / 1e6
            ms, cpu_ms = (1000 * t / report.n_frames for t in (elapsed, cpu))
            print(
                f"{w:>5}x{h:<4} {name:>13} {report.codec:>6} {ms:>9.1f} {cpu_ms:>7.1f} {mb:>7.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
